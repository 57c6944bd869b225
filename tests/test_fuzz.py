"""Loader fuzz (seeded, about a minute): every loader meets mutated files in a child process and
must answer with a UserError or a result — never a signal, a hang or another exception."""

from pathlib import Path

import pytest

from didymosnet.fuzzing import LOADERS, make_seeds, mutants, run_batch

N_PER_LOADER = {"dnet": 60, "weights": 40, "patch_h5": 60, "features_h5": 60, "config_yaml": 80}
N_DEFAULT = 80
DATA = Path(__file__).resolve().parent / "data"


@pytest.fixture(scope="module")
def seeds(tmp_path_factory):
    return make_seeds(tmp_path_factory.mktemp("seeds"))


@pytest.mark.parametrize("loader", LOADERS)
def test_loader_survives_mutations(loader, seeds, tmp_path):
    from didymosnet.fuzzing import _load

    _load(loader, seeds[loader])  # the seed itself is valid, so the mutants test the loader, not the seed
    paths = mutants(loader, seeds[loader], tmp_path, N_PER_LOADER.get(loader, N_DEFAULT), seed=0)
    res = run_batch(loader, paths, timeout=120)
    assert res["ok"] + res["user"] + res["foreign"] + res["crash"] + res["hang"] == len(paths)
    assert res["user"] > 0  # the mutations do reach the checks
    assert not res["findings"], res["findings"][:5]


def test_damaged_vlen_heap_is_one_line():
    """libhdf5 loops for ever reading a variable-length string attribute whose global heap is
    damaged (found by benchmarks/fuzz.py); the reader gives one UserError line in bounded time,
    an undamaged old-format file still reads, and new files hold no variable-length attributes."""
    import time

    from didymosnet.errors import UserError
    from didymosnet.features import h5files

    old = DATA / "features_vlen_old.h5"
    assert h5files.read_features(old)["feature"] == "orb"
    t = time.monotonic()
    with pytest.raises(UserError, match="damaged"):
        h5files.read_features(DATA / "features_vlen_damaged_heap.h5")
    assert time.monotonic() - t < 3 * h5files.VLEN_TIMEOUT_S


def test_new_files_have_no_vlen_text(seeds):
    import h5py

    from didymosnet.features import h5files

    with h5py.File(seeds["features_h5"]) as f:
        for k in f.attrs:
            info = h5py.check_string_dtype(f.attrs.get_id(k).dtype)
            assert info is None or info.length is not None, k
    assert h5files.read_features(seeds["features_h5"])["feature"] == "orb"
