import numpy as np
import pytest

from didymosnet.patches.pairs import perspective_matrix, select_pairs
from didymosnet.patches.storage import track_pairs
from didymosnet.patches.grouping import build_tracks, scale_check_tracks, union_find
from didymosnet.scenes.geometry import relative_rotation_deg


def _rz(deg):
    a = np.radians(deg)
    return np.array([[np.cos(a), -np.sin(a), 0], [np.sin(a), np.cos(a), 0], [0, 0, 1.0]])


def test_select_pairs():
    R = np.stack([_rz(a) for a in (0, 30, 50, 100)])
    M = perspective_matrix(R)
    assert M[0, 2] == pytest.approx(50) and M[1, 3] == pytest.approx(70)
    assert M[0, 3] == pytest.approx(relative_rotation_deg(R[0], R[3]))
    pairs, ang = select_pairs(R, 60)
    assert pairs.tolist() == [[0, 1], [0, 2], [1, 2], [2, 3]]
    assert np.allclose(ang, [30, 50, 20, 50])
    sub, _ = select_pairs(R, 60, max_pairs=2, seed=1)
    assert len(sub) == 2 and all(p in pairs.tolist() for p in sub.tolist())
    assert np.array_equal(sub, select_pairs(R, 60, max_pairs=2, seed=1)[0])


def test_union_find_and_tracks():
    lab = union_find(6, np.array([0, 2, 3]), np.array([1, 3, 4]))
    assert lab[0] == lab[1] and lab[2] == lab[3] == lab[4] and lab[5] not in lab[:5]
    # nodes: image of each keypoint; 0-1-2 chain (images 0,1,2), 3-4 conflict (both image 0 via 5)
    node_image = np.array([0, 1, 2, 0, 1, 0])
    xy = np.array([[0, 0], [1, 1], [2, 2], [5, 5], [6, 6], [9, 9]], float)
    nodes, tid, st = build_tracks(node_image, np.array([0, 1, 3, 4]), np.array([1, 2, 4, 5]), xy)
    assert sorted(nodes.tolist()) == [0, 1, 2] and st["conflict_tracks"] == 1 and st["tracks"] == 1
    # same-location copies in one image are reduced to the better connected one
    xy[5] = xy[3]
    nodes, tid, st = build_tracks(node_image, np.array([0, 1, 3, 4]), np.array([1, 2, 4, 5]), xy)
    assert st["duplicates"] == 1 and st["conflict_tracks"] == 0 and st["tracks"] == 2
    assert len(nodes) == 5


def test_scale_check():
    track = np.array([0, 0, 0, 1, 1])
    gsd = np.array([1.0, 2.0, 1.0, 1.0, 1.0])
    # patch 1 sees the surface at half the resolution: its eta must be half
    scale = np.array([4.0, 2.0, 6.0, 3.0, 3.0])
    for seed in range(5):
        keep, ref = scale_check_tracks(track, scale, gsd, 0.25, np.random.default_rng(seed))
        assert keep[3] and keep[4]
        if ref[0] in (0, 1):
            assert keep.tolist()[:3] == [True, True, False]
        else:  # reference 2 (eta 6): patches 0 and 1 are both off -> track dropped
            assert keep.tolist()[:3] == [False, False, False]


def test_track_pairs_respects_perspective():
    track = np.array([0, 0, 0, 1, 1, 2])
    view_angle = np.array([0, 50, 100, 0, 70, 0.0])
    a, b, t = track_pairs(track, lambda i, j: np.abs(view_angle[i] - view_angle[j]), 60)
    assert sorted(zip(a.tolist(), b.tolist())) == [(0, 1), (1, 2)]
    assert t.tolist() == [0, 0]


def test_no_torch_import():
    import subprocess
    import sys

    code = (
        "import sys, didymosnet.features, didymosnet.patches, didymosnet.patches.build, "
        "didymosnet.commands.make_patches; assert 'torch' not in sys.modules, 'torch imported'"
    )
    subprocess.run([sys.executable, "-c", code], check=True)


def test_evaluate_module_bad_file_one_line(tmp_path, capsys):
    from didymosnet.patches.sanity import main

    assert main([str(tmp_path / "missing.h5")]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("error:") and "missing.h5" in err and "\n" not in err
