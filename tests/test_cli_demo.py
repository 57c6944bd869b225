"""`didymosnet demo` end to end (the fast CI variant; the full demo is timed by hand, see docs/cli.md)."""

from __future__ import annotations

import json

from didymosnet.cli import main
from didymosnet.tools.groundtruth import match_correct


def _cli(*argv):
    return main([str(a) for a in argv])


def test_demo_fast_end_to_end(tmp_path, capsys):
    out = tmp_path / "demo"
    assert _cli("demo", "--fast", "--out", out, "--random-weights", "--quiet") == 0
    text = capsys.readouterr().out
    assert "SIFT (OpenCV)" in text and "inliers" in text
    r = json.loads((out / "results.json").read_text())
    rows = {x["feature"]: x for x in r["rows"]}
    assert rows["sift"]["inliers"] > 50 and rows["sift"]["inliers"] <= rows["sift"]["putative"]
    assert "dog+didymosnet" in rows  # shipped weights or the labelled untrained fallback
    for f in ("demo_matches.png", "demo_tracks.png"):
        assert (out / f).stat().st_size > 20_000


def test_ground_truth_correctness_on_a_plane():
    """match_correct (colours the demo's rendered-pair matches): exact projections through a
    plane's range map are correct, 5 px off or swapped are not, points off the far frame are not."""
    import numpy as np

    from didymosnet.scenes.views import View
    from didymosnet.scenes.geometry import pixel_grid, pixel_rays, project
    from didymosnet.scenes.scene import Camera

    cam = Camera(64, 48, 60.0, 60.0, 32.0, 24.0)

    def view(R, t):
        C = -R.T @ t
        rays = pixel_rays(cam, pixel_grid(64, 48)) @ R  # body-frame rays
        rng = (10.0 - C[2]) / rays[:, 2]  # plane z_B = 10
        return View(cam, R, t, rng.reshape(48, 64), np.ones((48, 64), bool))

    R = np.eye(3)
    va, vb = view(R, np.zeros(3)), view(R, np.array([-1.0, 0.0, 0.0]))  # B's centre at x_B = +1
    gx, gy = np.meshgrid(np.arange(10.3, 60, 8), np.arange(4.7, 45, 8))  # 8 px apart; B sees them 6 px left
    kpa = np.stack([gx.ravel(), gy.ravel()], 1)
    n = len(kpa)
    X = pixel_rays(cam, kpa) * (10.0 / pixel_rays(cam, kpa)[:, 2:])
    kpb, _, _ = project(cam, vb.R, vb.t, X)
    m = np.stack([np.arange(n), np.arange(n)], 1)
    assert match_correct(kpa, kpb, m, va, vb).all()
    assert not match_correct(kpa, kpb + [5.0, 0.0], m, va, vb).any()
    assert not match_correct(kpa, kpb, np.stack([np.arange(n), np.roll(np.arange(n), 1)], 1), va, vb).any()
    far = np.array([[62.0, 10.0]])  # projects outside B (B sees x shifted left by 6 px)
    assert not match_correct(far, far, np.array([[0, 0]]), va, vb).any()
