"""Image reading: every supported file becomes an H×W ``uint8`` gray image.

Supported inputs
----------------
* PNG / JPEG / TIFF / BMP / PGM, 8 or 16 bit, gray, RGB or RGBA (read with OpenCV,
  colour converted with ``cv2.COLOR_BGR2GRAY``, alpha dropped).
* FITS (``.fit``, ``.fits``, ``.fts``; e.g. PDS NEAR MSI I/F products), read with
  astropy: the first HDU holding a 2-D (or 3-D: first plane) array. Rows are kept in
  file order (row 0 = first row stored; FITS viewers such as ds9 draw it at the
  bottom, so the image may look vertically flipped compared to them).
* GIF: :func:`read_gray` returns the first frame, :func:`read_frames` all frames.

Conversion to 8 bits (:func:`to_uint8`)
---------------------------------------
* ``uint8`` is returned unchanged.
* Everything else (``uint16``, other ints, floats such as I/F reflectance) gets a
  linear *percentile stretch*: the ``lo``/``hi`` percentiles (default 0.1 % and
  99.9 %) of the finite pixels map to 0 and 255, values outside are clipped, NaN/inf
  pixels become 0. A constant image maps to 0. :func:`read_gray_16` keeps 16-bit data
  unstretched.
"""

from __future__ import annotations

import glob as _glob
from contextlib import contextmanager
import struct
from pathlib import Path
from typing import Iterable

import numpy as np

from ..errors import UserError

IMAGE_EXTENSIONS = (".png", ".jpg", ".jpeg", ".tif", ".tiff", ".bmp", ".pgm", ".ppm", ".fit", ".fits", ".fts", ".gif")
FITS_EXTENSIONS = (".fit", ".fits", ".fts")
STRETCH_PERCENTILES = (0.1, 99.9)


def to_uint8(arr: np.ndarray, percentiles: tuple[float, float] = STRETCH_PERCENTILES) -> np.ndarray:
    """Convert a 2-D array to ``uint8`` (unchanged if already ``uint8``).

    Non-``uint8`` data are linearly stretched so that the given percentiles of the
    finite pixels map to 0 and 255 (clipped); NaN/inf → 0.
    """
    arr = np.asarray(arr)
    if arr.dtype == np.uint8:
        return arr
    a = arr.astype(np.float32, copy=False)
    finite = np.isfinite(a)
    if not finite.any():
        return np.zeros(a.shape, np.uint8)
    vals = a[finite]
    lo, hi = np.percentile(vals, percentiles)
    if not hi > lo:
        lo, hi = float(vals.min()), float(vals.max())
    if not hi > lo:
        return np.zeros(a.shape, np.uint8)
    out = (a - lo) * (255.0 / (hi - lo))
    out = np.where(finite, out, 0.0)
    return np.clip(out + 0.5, 0, 255).astype(np.uint8)


#: Largest image accepted (pixels of one frame): 2^28 ≈ 268 Mpx, e.g. 16384 × 16384. Bigger
#: headers are refused before any pixel is decoded (a decompression bomb, a corrupt header).
MAX_PIXELS = 1 << 28
#: Most frames read from one animated GIF/TIFF.
MAX_FRAMES = 10_000


def check_dimensions(w, h, path, frames: int = 1) -> None:
    """UserError unless a ``w`` × ``h`` image (``frames`` of them) is a sane size to decode."""
    try:
        w, h, frames = int(w), int(h), int(frames)
    except (TypeError, ValueError):
        raise UserError(f"image {path} has no valid dimensions ({w!r} × {h!r})") from None
    if w < 1 or h < 1:
        raise UserError(f"image {path} has no valid dimensions ({w} × {h})")
    if w * h > MAX_PIXELS:
        raise UserError(f"image {path} is {w} × {h} pixels, over the {MAX_PIXELS >> 20} Mpx limit")
    if frames > MAX_FRAMES or w * h * frames > 16 * MAX_PIXELS:
        raise UserError(f"image {path} has {frames} frames of {w} × {h}, too many to read")


@contextmanager
def _own_pixel_limit():
    """PIL's decompression-bomb limit lifted for the block: :func:`check_dimensions` is ours."""
    from PIL import Image

    old = Image.MAX_IMAGE_PIXELS
    Image.MAX_IMAGE_PIXELS = None
    try:
        yield
    finally:
        Image.MAX_IMAGE_PIXELS = old


def _header_size(path: Path):
    """(width, height) from the file header without decoding pixels (PIL), or None if unknown."""
    from PIL import Image

    try:
        with _own_pixel_limit(), Image.open(path) as im:
            return im.size
    except Exception:  # noqa: BLE001 - not a PIL format: OpenCV decides
        return None


def _gray(arr: np.ndarray, path: Path) -> np.ndarray:
    import cv2

    if arr.ndim == 2:
        return arr
    if arr.ndim == 3 and arr.shape[2] in (3, 4):
        code = cv2.COLOR_BGRA2GRAY if arr.shape[2] == 4 else cv2.COLOR_BGR2GRAY
        return cv2.cvtColor(arr, code)
    if arr.ndim == 3 and arr.shape[2] == 1:
        return arr[:, :, 0]
    raise UserError(f"unsupported image layout {arr.shape} in {path}")


def _fits_precheck(path: Path, max_hdus: int = 64) -> None:
    """Scan the FITS headers ourselves before astropy does: NAXIS must be an integer in 0…999
    and each NAXISn a non-negative integer (a header with NAXIS = 2³¹ − 1 makes astropy loop for
    ever). Reads only header blocks and seeks over data units."""
    size = path.stat().st_size
    with open(path, "rb") as fh:
        pos = 0
        for _ in range(max_hdus):
            if pos >= size:
                return
            fh.seek(pos)
            cards, end = {}, False
            for _block in range(1000):  # at most 36 000 header cards
                block = fh.read(2880)
                pos += 2880
                if len(block) < 2880:
                    return  # astropy reports the truncation
                for i in range(0, 2880, 80):
                    key = block[i : i + 8].decode("ascii", "replace").strip()
                    if key == "END":
                        end = True
                        break
                    if block[i + 8 : i + 10] == b"= ":
                        cards.setdefault(key, block[i + 10 : i + 80].split(b"/")[0].strip())
                if end:
                    break
            if not end:
                raise UserError(f"FITS file {path}: no END card in the header")

            def card_int(key, lo, hi):
                raw = cards.get(key)
                try:
                    v = int(raw)
                except (TypeError, ValueError):
                    raise UserError(f"FITS file {path}: {key} is missing or not an integer") from None
                if not lo <= v <= hi:
                    raise UserError(f"FITS file {path}: {key} = {v} is out of range [{lo}, {hi}]")
                return v

            naxis = card_int("NAXIS", 0, 999)
            bitpix = card_int("BITPIX", -64, 64)
            dims = [card_int(f"NAXIS{k}", 0, 2**31 - 1) for k in range(1, naxis + 1)]
            n = int(np.prod(dims, dtype=object)) if dims else 0
            if "GROUPS" in cards and dims and dims[0] == 0:
                return  # random groups: rare, leave it to astropy
            try:
                pcount = max(int(cards.get("PCOUNT", b"0")), 0)
            except ValueError:
                pcount = 0
            nbytes = abs(bitpix) // 8 * (n + pcount)
            pos += -(-nbytes // 2880) * 2880


def _read_fits(path: Path) -> np.ndarray:
    import warnings

    from ..errors import optional_import

    fits = optional_import("astropy.io.fits", f"reading the FITS file {path.name}")
    _fits_precheck(path)
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            with fits.open(path, memmap=False, lazy_load_hdus=True) as hdul:
                for hdu in hdul:
                    hd = hdu.header
                    naxis = int(hd.get("NAXIS", 0))
                    if naxis < 2:
                        continue
                    if naxis > 4:
                        raise UserError(f"FITS file {path}: NAXIS = {naxis}, expected 2 to 4")
                    dims = [hd.get(f"NAXIS{k}") for k in range(1, naxis + 1)]
                    if any(not isinstance(d, int) or isinstance(d, bool) for d in dims):
                        raise UserError(f"FITS file {path}: missing or non-integer NAXISn in the header")
                    check_dimensions(dims[0], dims[1], path, int(np.prod(dims[2:], dtype=np.int64)) if dims[2:] else 1)
                    if abs(int(hd.get("BITPIX", 8))) * int(np.prod(dims, dtype=np.int64)) // 8 > 8 * MAX_PIXELS:
                        raise UserError(f"FITS file {path}: the data would need more than {MAX_PIXELS >> 17} MB")
                    data = getattr(hdu, "data", None)
                    if data is not None and data.ndim >= 2 and data.size > 0:
                        data = np.asarray(data)
                        while data.ndim > 2:
                            data = data[0]
                        return data.astype(data.dtype.newbyteorder("="), copy=False)
    except UserError:
        raise
    except (OSError, ValueError, TypeError, KeyError, IndexError, MemoryError, EOFError) as e:
        first = (str(e).splitlines() or [type(e).__name__])[0][:160]
        raise UserError(f"cannot read FITS file {path}: {first}") from None
    raise UserError(f"no 2-D image data in FITS file {path}")


def _read_raw(path: str | Path) -> np.ndarray:
    """Read a file as a 2-D array in its native dtype (not yet stretched)."""
    import cv2

    path = Path(path)
    if not path.is_file():
        raise UserError(f"image file not found: {path}")
    if path.stat().st_size == 0:
        raise UserError(f"empty image file: {path}")
    ext = path.suffix.lower()
    if ext in FITS_EXTENSIONS:
        return _read_fits(path)
    if ext == ".gif":
        return read_frames(path, stretch=False)[0]
    size = _header_size(path)
    if size is not None:
        check_dimensions(*size, path)
    buf = np.fromfile(str(path), dtype=np.uint8)
    try:
        arr = cv2.imdecode(buf, cv2.IMREAD_UNCHANGED)
    except cv2.error as e:
        raise UserError(f"cannot decode image file {path}: {str(e).strip().splitlines()[-1][:120]}") from None
    if arr is None or arr.size == 0:
        raise UserError(f"cannot decode image file (corrupt or unsupported): {path}")
    return _gray(arr, path)


def read_gray(path: str | Path) -> np.ndarray:
    """Read an image file as H×W ``uint8`` gray (see the module docstring for the stretch)."""
    return to_uint8(_read_raw(path))


def read_gray_16(path: str | Path) -> np.ndarray:
    """Read an image as H×W ``uint16`` without losing 16-bit precision.

    ``uint8`` input is scaled by 257 (so 255 → 65535); float data (FITS) are
    percentile-stretched as in :func:`to_uint8` but to 0..65535.
    """
    arr = _read_raw(path)
    if arr.dtype == np.uint16:
        return arr
    if arr.dtype == np.uint8:
        return arr.astype(np.uint16) * np.uint16(257)
    a = arr.astype(np.float64)
    finite = np.isfinite(a)
    if not finite.any():
        return np.zeros(a.shape, np.uint16)
    lo, hi = np.percentile(a[finite], STRETCH_PERCENTILES)
    if not hi > lo:
        return np.zeros(a.shape, np.uint16)
    out = np.where(finite, (a - lo) * (65535.0 / (hi - lo)), 0.0)
    return np.clip(out + 0.5, 0, 65535).astype(np.uint16)


def read_frames(path: str | Path, stretch: bool = True) -> list[np.ndarray]:
    """All frames of an (animated) GIF/TIFF as H×W gray arrays (``uint8`` when ``stretch``).

    Palette frames are converted through PIL's ``"L"`` mode (ITU-R 601 luma); any other
    file gives a one-element list.
    """
    from PIL import Image, ImageSequence, UnidentifiedImageError

    path = Path(path)
    if path.suffix.lower() not in (".gif", ".tif", ".tiff"):
        return [read_gray(path) if stretch else _read_raw(path)]
    if not path.is_file():
        raise UserError(f"image file not found: {path}")
    frames = []
    try:
        with _own_pixel_limit(), Image.open(path) as im:
            check_dimensions(*im.size, path, getattr(im, "n_frames", 1))
            for fr in ImageSequence.Iterator(im):
                check_dimensions(*fr.size, path)  # a GIF frame can claim a canvas of its own
                if fr.mode in ("I;16", "I;16B", "I;16L", "I"):
                    a = np.asarray(fr)
                else:
                    a = np.asarray(fr.convert("L"))
                frames.append(to_uint8(a) if stretch else a.copy())
    except UserError:
        raise
    except (
        UnidentifiedImageError,
        OSError,
        ValueError,
        EOFError,
        TypeError,
        IndexError,
        KeyError,
        MemoryError,
        struct.error,
        Image.DecompressionBombError,
    ) as e:
        first = (str(e).splitlines() or [type(e).__name__])[0][:160]
        raise UserError(f"cannot read image frames from {path}: {first}") from None
    if not frames:
        raise UserError(f"no frames in {path}")
    return frames


def _is_image(p: Path) -> bool:
    return p.is_file() and p.suffix.lower() in IMAGE_EXTENSIONS


def list_images(inputs: str | Path | Iterable[str | Path]) -> list[Path]:
    """Expand inputs into a list of image paths.

    Each input may be a folder (its image files, sorted, not recursive), a glob
    pattern (sorted matches), a ``.txt`` list (one path per line, relative to the list's
    folder; blank lines and ``#`` comments skipped) or an image file. Order of the
    inputs is kept; duplicates are removed. Raises :class:`UserError` when an input
    matches nothing.
    """
    if isinstance(inputs, (str, Path)):
        inputs = [inputs]
    out: list[Path] = []
    for item in inputs:
        s = str(item)
        p = Path(s)
        if p.is_dir():
            found = sorted(q for q in p.iterdir() if _is_image(q))
            if not found:
                raise UserError(f"no image files in folder {p}")
        elif any(c in s for c in "*?["):
            found = sorted(Path(q) for q in _glob.glob(s) if _is_image(Path(q)))
            if not found:
                raise UserError(f"no image files match {s}")
        elif p.suffix.lower() == ".txt":
            if not p.is_file():
                raise UserError(f"image list not found: {p}")
            found = []
            try:
                text = p.read_bytes().decode("utf-8")
            except UnicodeDecodeError as e:
                raise UserError(f"image list {p} is not UTF-8 text (byte {e.start})") from None
            for line in text.splitlines():
                line = line.strip()
                if not line or line.startswith("#"):
                    continue
                q = Path(line)
                q = q if q.is_absolute() else p.parent / q
                if not q.is_file():
                    raise UserError(f"{p}: listed image not found: {q}")
                found.append(q)
            if not found:
                raise UserError(f"image list {p} is empty")
        else:
            if not p.is_file():
                raise UserError(f"image file not found: {p}")
            found = [p]
        out.extend(found)
    seen: set[Path] = set()
    uniq = []
    for q in out:
        if q not in seen:
            seen.add(q)
            uniq.append(q)
    return uniq
