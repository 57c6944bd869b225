"""Outputs are never lost: replaced only with --overwrite and only once the new one is complete."""

import hashlib

import h5py
import numpy as np
import pytest

from didymosnet.cli import main
from didymosnet.data import tag_frames
from didymosnet.errors import UserError
from didymosnet.outputs import atomic_dir, atomic_output, check_output, partial_path
from didymosnet.features.h5files import _text


def _sha(p):
    return hashlib.sha256(p.read_bytes()).hexdigest()


def _cli(*args):
    return main([str(a) for a in args])


def test_atomic_output_keeps_old_file_on_failure(tmp_path):
    out = tmp_path / "x.txt"
    out.write_text("old")
    with pytest.raises(UserError, match="exists; pass --overwrite"):
        with atomic_output(out):
            pass
    with pytest.raises(RuntimeError):
        with atomic_output(out, overwrite=True) as tmp:
            tmp.write_text("half")
            raise RuntimeError("killed")
    assert out.read_text() == "old" and not partial_path(out).exists()
    with atomic_output(out, overwrite=True) as tmp:
        tmp.write_text("new")
        assert out.read_text() == "old"  # still the old one until the block completes
    assert out.read_text() == "new"


def test_atomic_dir_swaps_whole_folders(tmp_path):
    d = tmp_path / "plots"
    with atomic_dir(d) as tmp:
        (tmp / "a.png").write_bytes(b"1")
    with pytest.raises(ValueError):
        with atomic_dir(d, overwrite=True) as tmp:
            (tmp / "b.png").write_bytes(b"2")
            raise ValueError
    assert sorted(p.name for p in d.iterdir()) == ["a.png"]
    with atomic_dir(d, overwrite=True) as tmp:
        (tmp / "b.png").write_bytes(b"2")
    assert sorted(p.name for p in d.iterdir()) == ["b.png"]
    assert [p.name for p in tmp_path.iterdir()] == ["plots"]  # no temporary left behind


def test_parent_is_a_file_is_one_line(tmp_path):
    (tmp_path / "f").write_text("x")
    with pytest.raises(UserError, match="is a file, not a folder"):
        check_output(tmp_path / "f" / "out.h5", False)
    with pytest.raises(UserError, match="is a folder"):
        check_output(tmp_path, True)


def _patch_like_file(path):
    """An HDF5 file of another kind that has a `version` attribute (like a make-patches dataset)."""
    with h5py.File(path, "w") as f:
        f.attrs["version"] = 1
        f.attrs["format"] = "didymosnet-patches"
        f.create_dataset("patches", data=np.zeros((3, 32, 32), np.uint8))
    return path


def test_extract_never_replaces_a_foreign_h5_without_overwrite(tmp_path, capsys):
    out = _patch_like_file(tmp_path / "bennu.h5")
    before = _sha(out)
    assert _cli("extract", tag_frames()[0], "--features", "sift", "--n-features", "50", "--out", out) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "not a didymosnet features file" in err[0]
    assert _sha(out) == before
    # with --overwrite it is replaced, once the new file is complete
    assert (
        _cli("extract", tag_frames()[0], "--features", "sift", "--n-features", "50", "--out", out, "--overwrite", "--quiet") == 0
    )
    with h5py.File(out) as f:
        assert _text(f.attrs["feature"]) == "sift" and "tag_00.png" in f
    assert not partial_path(out).exists()


def test_extract_overwrite_interrupted_keeps_the_old_file(tmp_path, monkeypatch):
    import didymosnet.tools.extract as ex

    out = tmp_path / "f.h5"
    assert _cli("extract", *tag_frames()[:2], "--features", "sift", "--n-features", "50", "--out", out, "--quiet") == 0
    before = _sha(out)
    calls = {"n": 0}
    real = ex.extract_image

    def dies(*a, **k):
        calls["n"] += 1
        if calls["n"] == 2:
            raise KeyboardInterrupt
        return real(*a, **k)

    monkeypatch.setattr(ex, "extract_image", dies)
    assert _cli("extract", *tag_frames()[:3], "--features", "orb", "--out", out, "--overwrite", "--quiet") == 130
    assert _sha(out) == before  # the sift file is intact; the orb one was never complete


def test_damaged_new_output_is_replaced_with_overwrite(tmp_path, capsys):
    out = tmp_path / "f.h5"
    out.write_bytes(b"\x89HDF\r\n\x1a\n" + b"\0" * 88)  # a 96-byte header left by a kill
    assert _cli("extract", tag_frames()[0], "--features", "sift", "--n-features", "50", "--out", out) == 2
    assert "not a didymosnet features file" in capsys.readouterr().err
    assert (
        _cli("extract", tag_frames()[0], "--features", "sift", "--n-features", "50", "--out", out, "--overwrite", "--quiet") == 0
    )
    with h5py.File(out) as f:
        assert "tag_00.png" in f


def test_to_colmap_bad_input_keeps_the_old_database(tmp_path):
    pytest.importorskip("pycolmap")
    feats, mats, db = tmp_path / "f.h5", tmp_path / "m.h5", tmp_path / "db.db"
    assert _cli("extract", *tag_frames()[:3], "--features", "sift", "--n-features", "200", "--out", feats, "--quiet") == 0
    assert _cli("match", feats, "--exhaustive", "--out", mats, "--quiet") == 0
    assert _cli("to-colmap", feats, mats, "--database", db) == 0
    before = _sha(db)
    assert _cli("to-colmap", feats, mats, "--database", db) == 2  # exists, no --overwrite
    assert _cli("to-colmap", feats, tmp_path / "missing.h5", "--database", db, "--overwrite") == 2
    assert _cli("to-colmap", feats, feats, "--database", db, "--overwrite") == 2  # features given as matches
    assert _cli("to-colmap", feats, mats, "--database", db, "--overwrite", "--camera", tmp_path / "nope") == 2
    assert _sha(db) == before and not partial_path(db).exists()
    assert _cli("to-colmap", feats, mats, "--database", db, "--overwrite") == 0


def test_track_out_needs_overwrite(tmp_path, capsys):
    out = tmp_path / "t.h5"
    out.write_bytes(b"user data")
    frames = tag_frames()[:2]
    assert _cli("track", *frames, "--features", "orb", "--n-features", "200", "--out", out, "--quiet") == 2
    assert "exists; pass --overwrite" in capsys.readouterr().err
    assert out.read_bytes() == b"user data"
    assert _cli("track", *frames, "--features", "orb", "--n-features", "200", "--out", out, "--quiet", "--overwrite") == 0
    with h5py.File(out) as f:
        assert _text(f.attrs["feature"]) == "orb"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["t.h5"]  # no .partial left behind


def test_match_out_never_replaces_a_foreign_file(tmp_path, capsys):
    feats = tmp_path / "f.h5"
    assert _cli("extract", *tag_frames()[:2], "--features", "orb", "--n-features", "100", "--out", feats, "--quiet") == 0
    out = _patch_like_file(tmp_path / "m.h5")
    before = _sha(out)
    assert _cli("match", feats, "--exhaustive", "--out", out, "--quiet") == 2
    assert "not a didymosnet matches file" in capsys.readouterr().err and _sha(out) == before
    assert _cli("match", feats, "--exhaustive", "--out", out, "--quiet", "--overwrite") == 0
    with h5py.File(out) as f:
        assert "features_file" in f.attrs
    assert not partial_path(out).exists()


def test_render_overwrite_failure_keeps_the_old_scene(tmp_path, monkeypatch):
    import didymosnet.scenes.render as R
    from didymosnet.scenes.render import RenderConf, render_scene

    out = tmp_path / "sc"
    render_scene("bennu", out, 2, seed=0, conf=RenderConf(size=48), workers=1, progress=False)
    before = {p.name: _sha(p) for p in out.rglob("*") if p.is_file()}
    real = R._run_pool

    def dies(*a, **k):
        real(*a, **k)
        raise KeyboardInterrupt  # killed after the images were written

    monkeypatch.setattr(R, "_run_pool", dies)
    with pytest.raises(KeyboardInterrupt):
        render_scene("bennu", out, 2, seed=1, conf=RenderConf(size=48), workers=1, overwrite=True, progress=False)
    assert {p.name: _sha(p) for p in out.rglob("*") if p.is_file()} == before
    monkeypatch.setattr(R, "_run_pool", real)
    with pytest.raises(UserError, match="already holds a scene"):
        render_scene("bennu", out, 2, seed=1, conf=RenderConf(size=48), workers=1, progress=False)
    render_scene("bennu", out, 2, seed=1, conf=RenderConf(size=48), workers=1, overwrite=True, progress=False)
    assert {p.name: _sha(p) for p in out.rglob("*") if p.is_file()} != before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["sc"]  # no temporary folder left
