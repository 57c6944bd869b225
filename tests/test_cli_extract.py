"""`didymosnet extract`: h5 layout round trip, resume, refusal of other feature files, bad inputs."""

from __future__ import annotations

import os
import shutil
import signal
import subprocess
import sys
import time

import cv2
import h5py
import numpy as np
import pytest

from didymosnet.cli import main
from didymosnet.data import tag_frames
from didymosnet.extractors import get_extractor
from didymosnet.features.io import read_gray
from didymosnet.features import h5files
from didymosnet.features.h5files import _text


def _cli(*argv):
    return main([str(a) for a in argv])


def test_roundtrip_layout(tmp_path, capsys):
    out = tmp_path / "f.h5"
    assert (
        _cli("extract", *tag_frames()[:2], "--features", "sift", "--n-features", "300", "--out", out, "--quiet", "--mask", "none")
        == 0
    )
    with h5py.File(out) as f:
        assert _text(f.attrs["feature"]) == "sift" and _text(f.attrs["version"]) == "sift"
        assert sorted(f) == ["tag_00.png", "tag_05.png"]  # keyed by path relative to the root
        g = f["tag_00.png"]
        kp, d = g["keypoints"][()], g["descriptors"][()].T  # stored (D, N) as hloc
        assert _text(f.attrs["descriptor_layout"]) == "D,N"
        assert kp.shape == (300, 2) and kp.dtype == np.float32
        assert d.shape == (300, 128) and d.dtype == np.float32
        assert g["scales"].shape == g["scores"].shape == (300,)
        assert list(g["image_size"][()]) == [400, 400]  # (width, height)
    # same keypoints as the library extractor on the same image (original pixels, no shift)
    ref = get_extractor("sift", n_features=300)(read_gray(tag_frames()[0]))
    np.testing.assert_allclose(kp, ref.keypoints.xy, atol=1e-4)
    np.testing.assert_allclose(d, ref.descriptors, atol=1e-6)
    feats = h5files.read_features(out)
    assert set(feats["images"]) == {"tag_00.png", "tag_05.png"}


def test_one_mask_rule_for_bundled_tag_frames(tmp_path):
    """extract, like match-images and track, masks the TAGSAM arm of the bundled TAG data by default."""
    from didymosnet.features.masks import tag_mask

    outs = {}
    for m in (None, "tag", "none"):
        outs[m] = tmp_path / f"{m}.h5"
        args = ("extract", tag_frames()[0], "--features", "sift", "--n-features", "500", "--out", outs[m], "--quiet")
        assert _cli(*args, *(("--mask", m) if m else ())) == 0
    xy = {m: h5files.read_features(p)["images"]["tag_00.png"]["keypoints"] for m, p in outs.items()}
    assert np.array_equal(xy[None], xy["tag"])
    arm = tag_mask((400, 400)) == 0
    on_arm = {m: int(arm[np.rint(v[:, 1]).astype(int), np.rint(v[:, 0]).astype(int)].sum()) for m, v in xy.items()}
    assert on_arm["tag"] == 0 and on_arm["none"] > 20


def test_binary_descriptors_uint8(tmp_path):
    out = tmp_path / "orb.h5"
    assert _cli("extract", tag_frames()[0], "--features", "orb", "--n-features", "200", "--out", out, "--quiet") == 0
    with h5py.File(out) as f:
        d = f["tag_00.png/descriptors"][()].T
    assert d.dtype == np.uint8 and d.shape[1] == 32 and len(d) > 50


def test_skip_existing_and_refuse_other_feature(tmp_path, capsys):
    out = tmp_path / "f.h5"
    frames = tag_frames()[:2]
    assert _cli("extract", *frames, "--features", "sift", "--n-features", "100", "--out", out) == 0
    assert "2 written" in capsys.readouterr().out
    assert _cli("extract", *frames, "--features", "sift", "--n-features", "100", "--out", out) == 0
    assert "0 written" in capsys.readouterr().out and True
    rc = _cli("extract", *frames, "--features", "orb", "--out", out, "--quiet")
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2 and len(err) == 1 and "holds features of sift" in err[0] and "Traceback" not in err[0]
    # --overwrite replaces the file with the new feature
    assert _cli("extract", *frames, "--features", "orb", "--out", out, "--overwrite", "--quiet") == 0
    with h5py.File(out) as f:
        assert _text(f.attrs["feature"]) == "orb" and f["tag_00.png/descriptors"].dtype == np.uint8


def test_refuse_other_model_version(tmp_path, capsys):
    """Two weight files of one model are different versions: never mixed in one file."""
    import torch

    from didymosnet.models import build_model
    from didymosnet.models.zoo import save_weights

    w0, w1 = tmp_path / "a.pt", tmp_path / "b.pt"
    torch.manual_seed(0)
    save_weights(build_model("didymosnet"), w0)
    torch.manual_seed(1)
    save_weights(build_model("didymosnet"), w1)
    out = tmp_path / "f.h5"
    img = tag_frames()[0]
    assert (
        _cli("extract", img, "--features", "dog+didymosnet", "--weights", w0, "--n-features", "50", "--out", out, "--quiet") == 0
    )
    rc = _cli(
        "extract", tag_frames()[1], "--features", "dog+didymosnet", "--weights", w1, "--n-features", "50", "--out", out, "--quiet"
    )
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2 and len(err) == 1 and "didymosnet:" in err[0]
    with h5py.File(out) as f:
        assert list(f) == ["tag_00.png"]


def test_bad_inputs_each_one_line_others_processed(tmp_path, capsys):
    d = tmp_path / "imgs"
    d.mkdir()
    shutil.copy(tag_frames()[0], d / "good.png")
    cv2.imwrite(str(d / "black.png"), np.zeros((120, 160), np.uint8))
    cv2.imwrite(str(d / "one.png"), np.zeros((1, 1), np.uint8))
    (d / "corrupt.png").write_bytes(b"\x89PNG\r\n\x1a\nnot really a png")
    (d / "empty.jpg").write_bytes(b"")
    (d / "broken.fit").write_bytes(b"SIMPLE  =                    T" + b" " * 50 + b"garbage")
    cv2.imwrite(str(d / "tiff16.tif"), (read_gray(tag_frames()[1]).astype(np.uint16) * 257))
    from astropy.io import fits

    iof = read_gray(tag_frames()[2]).astype(np.float32) * 1e-4  # I/F-like reflectance with NaN holes
    iof[:20, :20] = np.nan
    fits.PrimaryHDU(iof).writeto(d / "iof.fit")
    out = tmp_path / "f.h5"
    rc = _cli("extract", d, "--features", "sift", "--n-features", "200", "--out", out, "--quiet")
    err = [line for line in capsys.readouterr().err.splitlines() if line.strip()]
    assert rc == 1  # not a success: three inputs failed
    assert len(err) == 3 and all(e.startswith("didymosnet extract: skipped ") for e in err)
    assert {e.split()[3].rstrip(":") for e in err} == {"corrupt.png", "empty.jpg", "broken.fit"}
    with h5py.File(out) as f:
        assert sorted(f) == ["black.png", "good.png", "iof.fit", "one.png", "tiff16.tif"]
        assert len(f["iof.fit/keypoints"]) == 200
        for n in ("black.png", "one.png"):  # zero keypoints → empty arrays with the right shapes
            assert f[n]["keypoints"].shape == (0, 2) and f[n]["descriptors"].shape == (128, 0)
        assert list(f["one.png/image_size"][()]) == [1, 1]
        assert len(f["tiff16.tif/keypoints"]) == 200


def test_every_image_failing_writes_no_file_and_keeps_the_old_one(tmp_path, capsys):
    """Only undecodable inputs: exit 1, one line each, and no (empty) features file appears; with
    --overwrite a features file already at --out is kept as it was, not replaced by an empty one."""
    d = tmp_path / "imgs"
    d.mkdir()
    (d / "corrupt.png").write_bytes(b"\x89PNG\r\n\x1a\nnot really a png")
    (d / "empty.jpg").write_bytes(b"")
    out = tmp_path / "f.h5"
    assert _cli("extract", d, "--features", "sift", "--n-features", "50", "--out", out) == 1
    cap = capsys.readouterr()
    assert not out.exists() and not list(tmp_path.glob("f.h5*"))
    assert "not written: all 2 images failed" in cap.out
    assert cap.err.count("didymosnet extract: skipped ") == 2  # (the progress bar shares stderr)
    shutil.copy(tag_frames()[0], tmp_path / "good.png")
    assert _cli("extract", tmp_path / "good.png", "--features", "orb", "--n-features", "50", "--out", out, "--quiet") == 0
    before = out.read_bytes()
    assert _cli("extract", d, "--features", "sift", "--out", out, "--overwrite", "--quiet") == 1
    assert out.read_bytes() == before and sorted(p.name for p in tmp_path.glob("f.h5*")) == ["f.h5"]


def test_big_image_downscaled_keypoints_in_original_pixels(tmp_path):
    """An 8k×8k image is detected at --max-side and keypoints come back in original pixels."""
    cells = ((np.add.outer(np.arange(32), np.arange(32)) % 2) * 180 + 40).astype(np.uint8)
    img = np.kron(cells, np.ones((256, 256), np.uint8))  # 8192×8192 checkerboard of 256 px squares
    p = tmp_path / "big.png"
    cv2.imwrite(str(p), img, [cv2.IMWRITE_PNG_COMPRESSION, 1])
    del img
    out = tmp_path / "f.h5"
    assert _cli("extract", p, "--features", "sift", "--n-features", "200", "--out", out, "--quiet") == 0
    with h5py.File(out) as f:
        kp = f["big.png/keypoints"][()]
        assert list(f["big.png/image_size"][()]) == [8192, 8192]
    assert len(kp) > 20 and kp.max() > 4096  # spread over the full-resolution frame
    # DoG blobs sit at square centres: 256 k + 127.5 in the pixel-centre-at-0 convention
    off = kp - 127.5
    assert np.median(np.abs(off - 256 * np.round(off / 256))) < 1.0


def test_downscale_mapping_pixel_centres():
    """Keypoints detected on a 4× downscaled image map back with the pixel-centre convention:
    x_orig = (x_small + 0.5)·4 − 0.5 (the naive x_small·4 would be 1.5 px off)."""
    from didymosnet.tools.extract import extract_image

    cells = ((np.add.outer(np.arange(10), np.arange(10)) % 2) * 180 + 40).astype(np.uint8)
    img = np.kron(cells, np.ones((64, 64), np.uint8))  # 640×640, square centres at 64 k + 31.5
    kp = extract_image(get_extractor("sift", n_features=0), img, max_side=160)["keypoints"]
    off = kp - 31.5
    err = np.abs(off - 64 * np.round(off / 64))
    assert len(kp) > 20 and np.median(err) < 0.3


def _groups(path):
    for _ in range(50):
        try:
            with h5py.File(path, "r") as f:
                return h5files.list_groups(f)
        except OSError:  # the writer has it open this instant
            time.sleep(0.05)
    raise AssertionError("file never readable")


def test_resume_after_sigkill(tmp_path):
    d = tmp_path / "imgs"
    d.mkdir()
    for i in range(24):
        shutil.copy(tag_frames()[i % 9], d / f"im_{i:02d}.png")
    out = tmp_path / "f.h5"
    cmd = [
        sys.executable,
        "-m",
        "didymosnet",
        "extract",
        str(d),
        "--features",
        "sift",
        "--n-features",
        "1500",
        "--out",
        str(out),
        "--quiet",
    ]
    env = {**os.environ, "OMP_NUM_THREADS": "1"}
    from didymosnet.outputs import partial_path

    part = partial_path(out)  # a new output is written under a temporary name, renamed when complete
    proc = subprocess.Popen(cmd, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    t0 = time.time()
    try:
        while time.time() - t0 < 90:
            if part.exists() and len(_groups(part)) >= 4:  # the newest group may not be flushed yet
                break
            if proc.poll() is not None:
                break
            time.sleep(0.02)
        proc.send_signal(signal.SIGKILL)
    finally:
        proc.wait()
    assert not out.exists()  # the incomplete output never appears under its name
    done = _groups(part)  # still a readable HDF5 file after the kill
    # groups written after the last flush are lost with SIGKILL; the file must stay readable
    assert len(done) < 24, f"kill landed after the last group ({len(done)})"
    with h5py.File(part) as f:  # every group present is complete
        for n in done:
            assert {"keypoints", "descriptors", "scales", "scores", "image_size"} <= set(f[n])
            assert len(f[n]["keypoints"]) == f[n]["descriptors"].shape[1] > 0
    from didymosnet.tools.extract import extract_features

    r = extract_features(d, out, "sift", 1500, progress=False)
    assert sorted(r.skipped) == sorted(done) and len(r.written) == 24 - len(done) and not r.failed
    assert len(_groups(out)) == 24 and not part.exists()
    with h5py.File(out) as f:  # resumed groups equal a fresh extraction (deterministic SIFT)
        a = f["im_23.png/keypoints"][()]
        assert h5files.TMP not in f
    ref = get_extractor("sift", n_features=1500)(read_gray(d / "im_23.png")).keypoints.xy
    np.testing.assert_allclose(a, ref, atol=1e-4)


def test_unknown_feature_and_missing_input_one_line(tmp_path, capsys):
    assert _cli("extract", tag_frames()[0], "--features", "nope", "--out", tmp_path / "f.h5") == 2
    assert _cli("extract", tmp_path / "missing.png", "--out", tmp_path / "f.h5") == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 2 and all(e.startswith("didymosnet extract: error: ") for e in err)


def test_damaged_h5_one_line(tmp_path, capsys):
    out = tmp_path / "f.h5"
    out.write_bytes(b"not hdf5")
    assert _cli("extract", tag_frames()[0], "--features", "sift", "--out", out, "--quiet") == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "is not a didymosnet features file" in err[0]  # never replaced without --overwrite


@pytest.mark.parametrize("gif_frames", [3])
def test_animated_gif_frames(tmp_path, gif_frames):
    from PIL import Image

    ims = [Image.fromarray(read_gray(p)) for p in tag_frames()[:gif_frames]]
    g = tmp_path / "seq.gif"
    ims[0].save(g, save_all=True, append_images=ims[1:], duration=100)
    out = tmp_path / "f.h5"
    assert _cli("extract", g, "--features", "sift", "--n-features", "100", "--out", out, "--quiet") == 0
    assert _groups(out) == [f"seq.gif/{i:04d}" for i in range(gif_frames)]
