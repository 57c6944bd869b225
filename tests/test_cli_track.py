"""`didymosnet track`: persistent track ids, statistics, mask, figure."""

from __future__ import annotations

import json

import h5py
import numpy as np
from PIL import Image

from didymosnet.cli import main
from didymosnet.data import tag_frames
from didymosnet.features.io import read_gray
from didymosnet.tools.tracking import link_tracks, read_tracks, track_stats


def _cli(*argv):
    return main([str(a) for a in argv])


def test_link_tracks_chains_ids():
    """Synthetic features: keypoint k of frame f is keypoint k of frame f+1 (same random unit
    descriptor), except that keypoint 0 gets a new descriptor from frame 2 on (lost track)."""
    rng = np.random.default_rng(0)
    n = 40

    def unit(m):
        d = rng.normal(size=(m, 128)).astype(np.float32)
        return d / np.linalg.norm(d, axis=1, keepdims=True)

    desc, new0 = unit(n), unit(1)[0]
    xy = rng.uniform(10, 390, (n, 2)).astype(np.float32)
    feats = []
    for f in range(4):
        d = desc.copy()
        if f >= 2:
            d[0] = new0  # no longer the mutual nearest neighbour of frame 1's keypoint 0
        feats.append({"keypoints": xy + np.float32(2 * f), "descriptors": d})  # pure translation
    tr = link_tracks(["a", "b", "c", "d"], feats, ransac_px=1.0)
    assert np.array_equal(tr.track_ids[1], tr.track_ids[0])
    assert np.array_equal(tr.track_ids[3][1:], tr.track_ids[0][1:])  # persistent through all frames
    assert tr.track_ids[2][0] not in tr.track_ids[1]  # the lost one starts a new track
    s = track_stats(tr)
    assert s["max_length"] == 4 and s["n_tracks"] == n + 1  # 39 of length 4, two of length 2
    assert sorted(tr.lengths().tolist()) == [2, 2] + [4] * (n - 1)


def test_track_gif_with_mask_and_plot(tmp_path, capsys):
    ims = [Image.fromarray(read_gray(p)) for p in tag_frames()[:4]]
    gif = tmp_path / "ocams_tag_short.gif"  # name → the built-in TAG mask applies by default
    ims[0].save(gif, save_all=True, append_images=ims[1:], duration=300)
    out, plots = tmp_path / "t.h5", tmp_path / "plots"
    assert _cli("track", gif, "--features", "sift", "--n-features", "500", "--out", out, "--plot", plots, "--quiet") == 0
    text = capsys.readouterr().out
    assert "tracks (>= 2 frames)" in text and "mask: tag" in text
    tr = read_tracks(out)
    assert tr.frame_names == [f"ocams_tag_short.gif/{i:04d}" for i in range(4)]
    s = track_stats(tr)
    assert s["n_tracks"] > 100 and s["max_length"] == 4 and 2 <= s["mean_length"] <= 4
    with h5py.File(out) as f:
        assert json.loads(f.attrs["stats"])["n_tracks"] == s["n_tracks"]
        tid, fr, xy = f["observations/track_id"][()], f["observations/frame"][()], f["observations/xy"][()]
    assert len(tid) == len(fr) == len(xy) and np.all(np.diff(tid) >= 0)
    # no keypoint on the masked TAGSAM arm
    from didymosnet.features.masks import tag_mask

    m = tag_mask()
    k = np.concatenate(tr.keypoints).round().astype(int).clip(0, 399)
    assert np.all(m[k[:, 1], k[:, 0]] > 0)
    # consecutive observations of a track move consistently (RANSAC-verified, small motion)
    same = tid[1:] == tid[:-1]
    step = np.linalg.norm(xy[1:][same] - xy[:-1][same], axis=1)
    assert np.median(step) < 60
    assert (plots / "tracks.png").stat().st_size > 20_000


def test_track_needs_two_frames(tmp_path, capsys):
    assert _cli("track", tag_frames()[0], "--features", "sift", "--out", tmp_path / "t.h5") == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "at least 2 frames" in err[0]


def test_track_folder_with_corrupt_frame(tmp_path, capsys):
    import shutil

    d = tmp_path / "seq"
    d.mkdir()
    for i, p in enumerate(tag_frames()[:3]):
        shutil.copy(p, d / f"f{i}.png")
    (d / "f1b.png").write_bytes(b"garbage")
    out = tmp_path / "t.h5"
    rc = _cli("track", d, "--features", "sift", "--n-features", "300", "--mask", "none", "--out", out, "--quiet")
    err = [e for e in capsys.readouterr().err.splitlines() if e.strip()]
    assert rc == 1 and len(err) == 1 and "skipped f1b.png" in err[0]
    assert read_tracks(out).frame_names == ["f0.png", "f1.png", "f2.png"]
