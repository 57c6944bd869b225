"""Our features and matches files read with hloc's own conventions (hloc/utils/io.py, hloc/match_features.py).

hloc is not on PyPI, so its few reading rules are restated here: ``names_to_pair`` joins the names
with "/" after replacing "/" inside a name by "-"; ``get_keypoints`` reads ``f[name]["keypoints"]``;
matchers read ``f[name]["descriptors"]`` as (D, N) and compare with ``einsum("dn,dm->nm")``;
``get_matches`` reads ``matches0`` / ``matching_scores0`` of the pair group and keeps ``matches0 >= 0``.
"""

import h5py
import numpy as np

from didymosnet.cli import main
from didymosnet.data import tag_frames
from didymosnet.features.match import match_mutual_nn
from didymosnet.features import h5files
from didymosnet.features.h5files import _text


def names_to_pair(name0, name1, separator="/"):  # hloc.utils.io
    return separator.join((name0.replace("/", "-"), name1.replace("/", "-")))


def get_keypoints(path, name):  # hloc.utils.io
    with h5py.File(str(path), "r", libver="latest") as hfile:
        return hfile[name]["keypoints"].__array__()


def get_matches(path, name0, name1):  # hloc.utils.io (pair stored in this order)
    with h5py.File(str(path), "r", libver="latest") as hfile:
        g = hfile[names_to_pair(name0, name1)]
        matches = g["matches0"].__array__()
        scores = g["matching_scores0"].__array__()
    idx = np.where(matches != -1)[0]
    return np.stack([idx, matches[idx]], -1), scores[idx]


def hloc_nn_mutual(d0, d1):  # hloc.matchers.nearest_neighbor on (D, N) descriptors
    sim = np.einsum("dn,dm->nm", d0, d1)
    m01 = sim.argmax(1)
    m10 = sim.argmax(0)
    mutual = m10[m01] == np.arange(len(m01))
    return np.where(mutual, m01, -1)


def test_features_and_matches_read_with_hloc_conventions(tmp_path):
    names = [p.name for p in tag_frames()[:3]]
    feats, mats = tmp_path / "feats.h5", tmp_path / "matches.h5"
    assert (
        main(
            ["extract", *map(str, tag_frames()[:3]), "--features", "sift", "--n-features", "400", "--out", str(feats), "--quiet"]
        )
        == 0
    )
    assert main(["match", str(feats), "--exhaustive", "--out", str(mats), "--quiet"]) == 0
    ours = h5files.read_features(feats)["images"]
    with h5py.File(feats, "r") as f:
        for n in names:
            d = f[n]["descriptors"].__array__()
            assert d.shape == (128, len(get_keypoints(feats, n)))  # (D, N), as hloc's matchers expect
            np.testing.assert_array_equal(d.T, ours[n]["descriptors"])
    n0, n1 = names[0], names[1]
    pairs, scores = get_matches(mats, n0, n1)
    assert len(pairs) > 50 and (scores > 0).all()
    # hloc's NN-mutual on the stored (D, N) arrays gives our mutual-NN matches
    with h5py.File(feats, "r") as f:
        m_hloc = hloc_nn_mutual(f[n0]["descriptors"][()], f[n1]["descriptors"][()])
    m_ours, _ = match_mutual_nn(ours[n0]["descriptors"], ours[n1]["descriptors"])
    ours_pairs = {tuple(int(x) for x in p) for p in m_ours}
    hloc_pairs = {(i, int(j)) for i, j in enumerate(m_hloc) if j >= 0}
    assert len(hloc_pairs & ours_pairs) >= 0.99 * len(ours_pairs)
    assert {tuple(p) for p in pairs.tolist()} <= hloc_pairs | ours_pairs


def test_old_layout_files_still_read(tmp_path):
    """A features file of the previous (N, D) layout (no descriptor_layout attribute)."""
    old = tmp_path / "old.h5"
    rng = np.random.default_rng(0)
    d = rng.normal(size=(20, 128)).astype(np.float32)
    with h5py.File(old, "w") as f:
        f.attrs.update(feature="sift", version="sift", keypoint_convention=h5files.KEYPOINT_CONVENTION)
        g = f.create_group("a.png")
        g["keypoints"] = rng.random((20, 2)).astype(np.float32) * 100
        g["descriptors"] = d
        g["scales"] = np.ones(20, np.float32)
        g["scores"] = np.ones(20, np.float32)
        g["image_size"] = np.array([100, 100])
    got = h5files.read_features(old)["images"]["a.png"]["descriptors"]
    np.testing.assert_array_equal(got, d)
    # not extended in place: refused without --overwrite, replaced with it
    assert main(["extract", str(tag_frames()[0]), "--features", "sift", "--n-features", "50", "--out", str(old), "--quiet"]) == 2
    assert (
        main(
            [
                "extract",
                str(tag_frames()[0]),
                "--features",
                "sift",
                "--n-features",
                "50",
                "--out",
                str(old),
                "--quiet",
                "--overwrite",
            ]
        )
        == 0
    )
    with h5py.File(old) as f:
        assert _text(f.attrs["descriptor_layout"]) == "D,N" and "a.png" not in f
