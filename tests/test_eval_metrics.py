"""Evaluation metrics on hand-computed cases: P/R/A, pose error, RANSAC failure, SIFT-on-patches FPR95."""

import json
import numpy as np
import pytest
import torch

from didymosnet.errors import UserError
from didymosnet.eval import patches as ep
from didymosnet.eval import stereo as es
from didymosnet.extractors import check_features
from didymosnet.features import geometry as geo
from didymosnet.metrics import pose_auc


def rot_z(deg):
    a = np.radians(deg)
    return np.array([[np.cos(a), -np.sin(a), 0], [np.sin(a), np.cos(a), 0], [0, 0, 1.0]])


def test_match_metrics_toy_case():
    # A has 6 keypoints; GT 0↔0, 1↔1, 2↔2, 3↔3; putative (0,0) ok, (1,2) wrong, (4,5) wrong (4 has no GT)
    m = np.array([[0, 0], [1, 2], [4, 5]])
    r = es.match_metrics(m, np.array([0, 1, 2, 3]), np.array([0, 1, 2, 3]), 6)
    assert (r["putative"], r["correct"], r["gt"]) == (3, 1, 4)
    # unmatched: 2, 3 (have GT: wrong non-matches), 5 (no GT: correct non-match)
    assert r["correct_nonmatches"] == 1
    assert r["precision"] == pytest.approx(1 / 3)
    assert r["recall"] == pytest.approx(1 / 4)
    assert r["accuracy"] == pytest.approx((1 + 1) / 6)
    assert r["correct_mask"].tolist() == [True, False, False]


def test_match_metrics_no_matches_and_no_gt():
    r = es.match_metrics(np.zeros((0, 2), int), np.array([1]), np.array([0]), 4)
    assert r["precision"] == 0.0 and r["recall"] == 0.0
    assert r["accuracy"] == pytest.approx(3 / 4)  # the 3 keypoints without GT are correct non-matches
    r = es.match_metrics(np.array([[0, 0]]), np.zeros(0, int), np.zeros(0, int), 2)
    assert np.isnan(r["recall"]) and r["precision"] == 0.0 and r["accuracy"] == pytest.approx(1 / 2)


def test_summarize_means_percent_and_auc():
    per = [
        {"putative": 10, "precision": 0.5, "recall": 0.25, "accuracy": 0.8, "gt": 4, "pose_error": 2.0},
        {"putative": 20, "precision": 0.1, "recall": float("nan"), "accuracy": 0.6, "gt": 0, "pose_error": 180.0},
    ]
    s = es.summarize(per)
    assert s["matches"] == 15 and s["precision"] == pytest.approx(30.0)
    assert s["recall"] == pytest.approx(25.0)  # the pair without GT is left out
    assert s["accuracy"] == pytest.approx(70.0)
    assert s["auc5"] == pytest.approx(100 * pose_auc([2.0, 180.0], [5.0])[0])
    # hand value: recall 0.5 reached at 2°, so AUC@5 = (0.5·2/2 + 0.5·3)/5 = 0.4
    assert s["auc5"] == pytest.approx(40.0)


def test_pose_error_known_rotation_and_translation():
    t = np.array([1.0, 0, 0])
    assert geo.pose_error(rot_z(10), t, np.eye(3), t) == pytest.approx(10.0)
    assert geo.pose_error(np.eye(3), [0, 1.0, 0], np.eye(3), t) == pytest.approx(90.0)
    assert geo.pose_error(np.eye(3), -3 * t, np.eye(3), t) == pytest.approx(0.0, abs=1e-6)  # sign-free
    assert geo.pose_error(rot_z(3), [np.cos(0.2), np.sin(0.2), 0], np.eye(3), t) == pytest.approx(np.degrees(0.2))
    assert geo.pose_error(np.eye(3), [0, 0, 0], np.eye(3), t) == geo.FAIL_DEG


def _synthetic_pair(seed=0, n=80):
    rng = np.random.default_rng(seed)
    X = rng.uniform([-1, -1, 4], [1, 1, 6], (n, 3))
    K = np.array([[300.0, 0, 128], [0, 300.0, 128], [0, 0, 1]])
    R, t = (
        rot_z(8) @ np.array([[np.cos(0.2), 0, np.sin(0.2)], [0, 1, 0], [-np.sin(0.2), 0, np.cos(0.2)]]),
        np.array([-0.6, 0.1, 0.05]),
    )
    xa = (X @ K.T)[:, :2] / X[:, 2:]
    Xb = X @ R.T + t
    xb = (Xb @ K.T)[:, :2] / Xb[:, 2:]
    return xa, xb, K, R, t


def test_relative_pose_recovered_from_exact_matches():
    xa, xb, K, R, t = _synthetic_pair()
    err = geo.relative_pose_error(xa, xb, K, K, R, t)
    assert err < 0.5
    # the ground-truth relative pose from two body→camera poses
    Rr, tr = geo.relative_pose(np.eye(3), np.zeros(3), R, t)
    assert np.allclose(Rr, R) and np.allclose(tr, t)


def test_ransac_failure_and_few_matches_give_180():
    xa, xb, K, R, t = _synthetic_pair()
    assert geo.relative_pose_error(xa[:4], xb[:4], K, K, R, t) == 180.0
    same = np.repeat(xa[:1], 30, 0)  # all matches at one point: no essential matrix
    assert geo.relative_pose_error(same, same, K, K, R, t) == 180.0
    assert geo.relative_pose_error(np.zeros((0, 2)), np.zeros((0, 2)), K, K, R, t) == 180.0


def test_unknown_feature_lists_valid_ones():
    with pytest.raises(UserError, match=r"unknown feature 'bogus'.*sift.*dog\+didymosnet.*superpoint"):
        check_features(["sift", "bogus"])
    with pytest.raises(UserError, match="unknown feature 'dog\\+nonet'"):
        check_features(["dog+nonet"])
    check_features(["sift", "orb", "dog+hynet", "fast+didymosnet_pm", "superpoint"])


def test_cli_unknown_feature_exit_2(tmp_path, capsys):
    from didymosnet.cli import main

    assert main(["eval", "stereo", str(tmp_path), "--features", "sift,nope", "--json", str(tmp_path / "o.json")]) == 2
    assert "valid: sift, orb" in capsys.readouterr().err


def test_sift_patch_size_matches_16eta_convention():
    """SIFT on a 16η patch (η = 2 patch px) ≈ SIFT at the same keypoint in the full image; a wrong
    magnification (size 4η) decorrelates it."""
    import cv2

    from didymosnet.data import tag_frames

    img = cv2.imread(str(tag_frames()[0]), cv2.IMREAD_GRAYSCALE)
    sift = cv2.SIFT_create()
    rng = np.random.default_rng(0)
    good, bad = [], []
    for _ in range(20):
        x, y = rng.integers(60, min(img.shape) - 60, 2)
        patch = img[y - 16 : y + 16, x - 16 : x + 16]  # 32 px = 16η with η = 2, centre (x - 0.5, y - 0.5)
        ref = sift.compute(img, [cv2.KeyPoint(float(x) - 0.5, float(y) - 0.5, 4.0, 0.0, 1.0, 0)])[1][0]
        ref = ref / np.linalg.norm(ref)
        d = ep.sift_describe_patches(patch[None])[0]
        good.append(float(d @ ref))
        wrong = sift.compute(img, [cv2.KeyPoint(float(x) - 0.5, float(y) - 0.5, 8.0, 0.0, 1.0, 0)])[1][0]
        bad.append(float(d @ wrong / np.linalg.norm(wrong)))
    assert np.median(good) > 0.9
    assert np.median(good) > np.median(bad) + 0.1


def test_fpr95_sift_baseline_on_tiny_patch_file(tmp_path):
    from synthpatches import make_patch_file

    from didymosnet.patches import PatchDataset

    path = make_patch_file(tmp_path / "tiny.h5", n_tracks=150, per_track=3, seed=1)
    res = ep.evaluate_patches([path], ["sift"], n_pairs=400, seed=0)
    (r,) = res["results"]
    assert r["model"] == "sift" and r["n_pos"] == 400 and r["n_neg"] == 400
    assert 0.0 <= r["fpr95"] < 60.0  # augmented views of one location: SIFT separates them well
    # same pairs with random descriptors: FPR95 near 95 %
    with PatchDataset(path) as ds:
        rnd = ep.PatchModel("random", lambda p: np.random.default_rng(0).normal(size=(len(p), 16)))
        assert ep.evaluate_dataset(ds, rnd, n_pairs=400)["fpr95"] > 80.0
    again = ep.evaluate_patches([path], ["sift"], n_pairs=400, seed=0)["results"][0]["fpr95"]
    assert again == r["fpr95"]  # fixed seed
    md = ep.format_table(res)
    assert "| sift |" in md and "MFLOPs" in md


def test_learned_model_without_weights_is_unavailable(tmp_path):
    from synthpatches import make_patch_file

    path = make_patch_file(tmp_path / "tiny.h5", n_tracks=40, per_track=2, seed=2)
    res = ep.evaluate_patches([path], ["sift", "didymosnet"], weights_dir=tmp_path, n_pairs=50)
    assert [r["model"] for r in res["results"]] == ["sift"]
    assert res["unavailable"][0]["model"] == "didymosnet" and not res["unavailable"][0]["available"]
    assert "n/a" in ep.format_table(res)


def test_dataset_body_of_merged_file_and_cross_body_skip(tmp_path):
    """A file merged from several scenes of one body stores the body once per scene; it is
    still that body, so a model trained on it is skipped there (cross-body protocol)."""
    import h5py
    from synthpatches import make_patch_file

    from didymosnet.models import build_model, save_weights
    from didymosnet.patches import PatchDataset

    path = make_patch_file(tmp_path / "bennu_x.h5", n_tracks=40, per_track=2, seed=3)
    with h5py.File(path, "a") as f:
        f.attrs["bodies"] = json.dumps(["bennu", "bennu", "bennu"])
    with PatchDataset(path) as ds:
        assert ep.dataset_body(ds) == "bennu"
    w = save_weights(build_model("didymosnet").eval(), tmp_path / "didymosnet.pt", meta={"train_body": "bennu"})
    res = ep.evaluate_patches([path], ["sift", "didymosnet"], weights_dir=w.parent, n_pairs=50)
    assert [r["model"] for r in res["results"]] == ["sift"]
    assert res["skipped"][0]["reason"] == "trained on bennu"


def test_cli_eval_patches_backend(tmp_path, capsys):
    """``--backend torch`` and ``--backend engine`` score a binary-layer net identically."""
    from synthpatches import make_patch_file

    from didymosnet.cli import main
    from didymosnet.models import build_model, save_weights

    path = make_patch_file(tmp_path / "eros_x.h5", n_tracks=60, per_track=2, seed=4)
    save_weights(build_model("didymosnet_pmp").eval(), tmp_path / "didymosnet_pmp.pt", meta={"train_body": "bennu"})
    fpr = {}
    for b in ("torch", "engine"):
        out = tmp_path / f"{b}.json"
        assert (
            main(
                [
                    "eval",
                    "patches",
                    str(path),
                    "--models",
                    "didymosnet_pmp",
                    "--weights-dir",
                    str(tmp_path),
                    "--n-pairs",
                    "60",
                    "--backend",
                    b,
                    "--json",
                    str(out),
                ]
            )
            == 0
        )
        res = json.loads(out.read_text())
        assert res["config"]["backend"] == b
        fpr[b] = res["results"][0]["fpr95"]
    assert fpr["torch"] == fpr["engine"]
    with pytest.raises(SystemExit) as e:  # argparse: usage line + one-line error, exit 2
        main(["eval", "patches", str(path), "--backend", "gpu", "--json", str(tmp_path / "x.json")])
    assert e.value.code == 2 and "invalid choice" in capsys.readouterr().err


def test_simhash_row_is_binary_and_uses_the_float_net(tmp_path):
    """The `simhash` row: sign of a fixed Gaussian projection of didymosnet's descriptors."""
    from synthpatches import make_patch_file

    from didymosnet.models import build_model, save_weights
    from didymosnet.patches import PatchDataset

    path = make_patch_file(tmp_path / "eros_x.h5", n_tracks=60, per_track=2, seed=5)
    torch.manual_seed(0)
    save_weights(build_model("didymosnet").eval(), tmp_path / "didymosnet.pt", meta={"train_body": "bennu"})
    m = ep.load_patch_model("simhash", weights_dir=tmp_path)
    base = ep.load_patch_model("didymosnet", weights_dir=tmp_path)
    with PatchDataset(path) as ds:
        p = ds[np.arange(50)]
    b = m.describe(p)
    assert m.binary and b.shape == (50, ep.SIMHASH_BITS) and set(np.unique(b)) == {-1.0, 1.0}
    assert np.array_equal(b, ep.simhash(base.describe(p)))
    assert not np.array_equal(ep.simhash(base.describe(p), seed=1), b)
    res = ep.evaluate_patches([path], ["simhash"], weights_dir=tmp_path, n_pairs=50)
    assert res["results"][0]["model"] == "simhash" and "Binary descriptors" in ep.format_table(res)
    # no didymosnet weights: the row is unavailable, never scored
    (tmp_path / "empty").mkdir()
    assert ep.evaluate_patches([path], ["simhash"], weights_dir=tmp_path / "empty", n_pairs=50)["unavailable"]
    with pytest.raises(UserError, match="not a folder"):  # a missing folder is an error, not an n/a row
        ep.evaluate_patches([path], ["simhash"], weights_dir=tmp_path / "none", n_pairs=50)


def test_training_body_of_a_mixture_of_patch_files():
    """A net trained on a list of patch files (the trainer stores its repr) is labelled by their one
    body, or ``all`` for several, never by the last file's name."""
    one = str(["/d/bennu_sift.h5", "/d/bennu_fast.h5"])
    many = str(["/d/bennu_sift.h5", "/d/eros_fast.h5", "/d/near_fast.h5"])
    assert ep._body_from_meta({"train_file": one}) == "bennu"
    assert ep._body_from_meta({"train_file": many}) == "all"
    assert ep._body_from_meta({"train_file": "/d/eros_sift.h5"}) == "eros"
    assert ep._body_from_meta({"train_body": "itokawa", "train_file": many}) == "itokawa"
