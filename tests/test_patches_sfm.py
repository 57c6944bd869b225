"""The SfM patch source on real frames: tracks of pycolmap's 3-D points, the layout, bad input."""

import numpy as np
import pytest

pytest.importorskip("pycolmap")

from didymosnet.cli import main
from didymosnet.data import TAG_GIF
from didymosnet.errors import UserError
from didymosnet.patches import PatchDataset
from didymosnet.tools.sfm_patches import make_sfm_patches, resolve_conf


@pytest.fixture(scope="module")
def sfm_file(tmp_path_factory):
    out = tmp_path_factory.mktemp("sfm") / "tag_sfm.h5"
    conf = {"n_features": 1000}
    st = make_sfm_patches(str(TAG_GIF), out, conf, frames="0,3,6,9,12,15", mask="tag", body="bennu", progress=False, log=print)
    return out, st


def test_sfm_tracks_are_consistent(sfm_file):
    out, st = sfm_file
    assert st["registered"] >= 4 and st["tracks"] >= 100 and st["points_kept"] <= st["points3D"]
    ds = PatchDataset(out)
    assert len(ds) == st["patches"] and ds.n_tracks == st["tracks"]
    import h5py

    with h5py.File(out, "r") as f:
        assert f.attrs["source"] == "sfm" and f.attrs["detector"] == "sift"
        track = f["track"][:]
        a, b = f["edges/a"][:], f["edges/b"][:]
        assert np.all(track[a] == track[b])  # edges join observations of one 3-D point
        assert np.all(f["edges/residual"][:] <= 2.0 + 1e-6)  # kept observations reproject within 2 x max_error
        persp = f["edges/perspective"][:]
        assert np.all((persp >= 0) & (persp < 90))
        # every track holds 2+ observations from different frames
        img = f["image_index"][:]
        for t in np.unique(track)[:200]:
            rows = np.flatnonzero(track == t)
            assert len(rows) >= 2 and len(np.unique(img[rows])) == len(rows)
        # the static TAGSAM arm is masked: no patch centre in the arm's region of the frame
        from didymosnet.features.masks import tag_mask

        m = tag_mask((400, 400)) > 0
        xy = np.rint(f["xy"][:]).astype(int)
        assert m[xy[:, 1].clip(0, 399), xy[:, 0].clip(0, 399)].all()


def test_sfm_patches_match_better_than_chance(sfm_file):
    """Patches of one track look alike: SIFT's FPR95 on them is far below chance (95 %)."""
    from didymosnet.eval.patches import evaluate_patches

    out, _ = sfm_file
    res = evaluate_patches([out], ["sift"], n_pairs=2000, cross_body=False, log=lambda m: None)
    assert res["results"][0]["fpr95"] < 40.0


def test_sfm_bad_input(tmp_path):
    with pytest.raises(UserError, match="min_track must be at least 2"):
        resolve_conf(min_track=1)
    with pytest.raises(UserError, match="unknown SfM patch option 'views'"):
        resolve_conf(views=3)
    with pytest.raises(UserError, match="at least 3 frames"):
        make_sfm_patches(str(TAG_GIF), tmp_path / "x.h5", frames="0-1", progress=False, log=lambda *a: None)
    assert not (tmp_path / "x.h5").exists()
    assert main(["make-patches", "--sfm", str(TAG_GIF), "--out", str(tmp_path / "y.h5"), "--detector", "fast"]) == 2


def test_patch_geometry_follows_the_features_detector():
    """SfM patches are cut with the geometry of the feature's detector: 31η for every FAST-family prefix
    (``fast+``, ``fasto+``, ``orb``), 16η for the DoG ones and SIFT."""
    from didymosnet.tools.sfm_patches import _detector_of

    assert [_detector_of(f) for f in ("orb", "fast+didymosnet_pm", "fasto+didymosnet_pm")] == ["fast"] * 3
    assert [_detector_of(f) for f in ("sift", "dog+didymosnet", "dogf+didymosnet", "dog0+hynet")] == ["sift"] * 4
