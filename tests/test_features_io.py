import cv2
import numpy as np
import pytest
from PIL import Image

from paths import EROS_FAR, SHARED, TAG_GIF_3

from didymosnet.errors import UserError
from didymosnet.features.io import list_images, read_frames, read_gray, read_gray_16, to_uint8

EROS = EROS_FAR  # bundled (didymosnet.data)
GIF_FULL = SHARED / "data/orex_samcam_tag_sequence/ocams_tag.gif"  # optional: the 42-frame original


def test_png_8_16_rgb_rgba(tmp_path):
    g = np.tile(np.arange(256, dtype=np.uint8), (10, 1))
    cv2.imwrite(str(tmp_path / "g.png"), g)
    assert np.array_equal(read_gray(tmp_path / "g.png"), g)
    g16 = g.astype(np.uint16) * 257
    cv2.imwrite(str(tmp_path / "g16.png"), g16)
    cv2.imwrite(str(tmp_path / "g16.tif"), g16)
    for name in ("g16.png", "g16.tif"):
        out = read_gray(tmp_path / name)
        assert out.dtype == np.uint8 and out.shape == g.shape
        assert np.all(np.diff(out.astype(int), axis=1) >= 0)  # monotone stretch
        assert out.min() == 0 and out.max() == 255
        assert np.array_equal(read_gray_16(tmp_path / name), g16)
    rgb = np.dstack([g, g, g])
    cv2.imwrite(str(tmp_path / "c.jpg"), rgb, [cv2.IMWRITE_JPEG_QUALITY, 100])
    assert np.abs(read_gray(tmp_path / "c.jpg").astype(int) - g).max() <= 3
    rgba = np.dstack([g, g, g, np.full_like(g, 7)])
    cv2.imwrite(str(tmp_path / "c.png"), rgba)
    assert np.array_equal(read_gray(tmp_path / "c.png"), g)


def test_fits_eros(tmp_path):
    img = read_gray(EROS)
    assert img.dtype == np.uint8 and img.shape == (244, 537)
    assert img.min() == 0 and img.max() == 255


def test_fits_float_and_nan(tmp_path):
    from astropy.io import fits

    d = np.linspace(0, 1, 100 * 50, dtype=np.float32).reshape(50, 100)
    d[3, 4] = np.nan
    fits.PrimaryHDU(d).writeto(tmp_path / "x.fits")
    out = read_gray(tmp_path / "x.fits")
    assert out[3, 4] == 0 and out[-1, -1] == 255 and out.shape == (50, 100)


def test_to_uint8_constant_and_nan():
    assert to_uint8(np.full((4, 4), np.nan)).max() == 0
    assert to_uint8(np.full((4, 4), 5.0)).max() == 0


def test_gif_frames():
    frames = read_frames(TAG_GIF_3)  # bundled: frames 0, 20, 41 of the TAG GIF
    assert len(frames) == 3 and all(f.shape == (400, 400) and f.dtype == np.uint8 for f in frames)
    assert np.array_equal(read_gray(TAG_GIF_3), frames[0])
    assert not np.array_equal(frames[0], frames[-1])
    if GIF_FULL.is_file():  # the longer check, where ../shared is present
        full = read_frames(GIF_FULL)
        assert len(full) == 42 and all(np.array_equal(frames[k], full[i]) for k, i in enumerate((0, 20, 41)))


def test_bad_files(tmp_path):
    (tmp_path / "empty.png").write_bytes(b"")
    (tmp_path / "junk.png").write_bytes(b"not an image at all")
    (tmp_path / "junk.fits").write_bytes(b"SIMPLE  = nonsense" * 10)
    for name in ("empty.png", "junk.png", "junk.fits", "missing.png"):
        with pytest.raises(UserError, match=name):
            read_gray(tmp_path / name)


def test_list_images(tmp_path):
    for n in ("b.png", "a.png", "c.txt.bak"):
        (tmp_path / n).write_bytes(b"x")
    (tmp_path / "sub").mkdir()
    assert [p.name for p in list_images(tmp_path)] == ["a.png", "b.png"]
    assert [p.name for p in list_images(str(tmp_path / "*.png"))] == ["a.png", "b.png"]
    (tmp_path / "list.txt").write_text("# comment\nb.png\n\na.png\n")
    assert [p.name for p in list_images(tmp_path / "list.txt")] == ["b.png", "a.png"]
    assert [p.name for p in list_images([tmp_path / "b.png", tmp_path / "b.png"])] == ["b.png"]
    with pytest.raises(UserError):
        list_images(tmp_path / "nope.png")
    with pytest.raises(UserError):
        list_images(tmp_path / "sub")
    (tmp_path / "bad.txt").write_text("missing.png\n")
    with pytest.raises(UserError, match="missing.png"):
        list_images(tmp_path / "bad.txt")


def test_synthetic_animated_gif(tmp_path):
    frames = [Image.fromarray(np.full((8, 10), v, np.uint8)) for v in (10, 120, 250)]
    frames[0].save(tmp_path / "a.gif", save_all=True, append_images=frames[1:])
    out = read_frames(tmp_path / "a.gif")
    assert [f.shape for f in out] == [(8, 10)] * 3
    assert [int(f[0, 0]) for f in out] == [10, 120, 250]
