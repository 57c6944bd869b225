"""Image inputs for the pipeline: expand inputs to named images, cap the size, masks.

Names are paths relative to the image root (the folder given, or the common parent of
the files given), with ``/`` separators; frames of an animated GIF/TIFF or a video are
named ``<file name>/<frame index:04d>``.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import UserError
from ..features.io import MAX_FRAMES, list_images, read_frames, read_gray

from ..defaults import MAX_SIDE  # px; larger images are downscaled (INTER_AREA) before detection

VIDEO_EXTENSIONS = (".mp4", ".avi", ".mov", ".mkv", ".m4v")
MULTI_FRAME = (".gif", ".tif", ".tiff")


@dataclass
class ImageItem:
    """One image to process: ``name`` (key in h5 files) and a loader of the H×W uint8 image."""

    name: str
    path: Path
    frame: int | None = None  # frame index inside a multi-frame file

    def load(self) -> np.ndarray:
        if self.frame is None:
            return read_gray(self.path)
        frames = _frames(self.path)
        if not 0 <= self.frame < len(frames):  # the header counted more frames than can be decoded
            raise UserError(f"cannot read frame {self.frame} of {self.path} ({len(frames)} frames decoded)")
        return frames[self.frame]


_FRAME_CACHE: dict[Path, list[np.ndarray]] = {}


def _frames(path: Path) -> list[np.ndarray]:
    if path not in _FRAME_CACHE:
        _FRAME_CACHE.clear()
        _FRAME_CACHE[path] = read_video(path) if path.suffix.lower() in VIDEO_EXTENSIONS else read_frames(path)
    return _FRAME_CACHE[path]


def read_video(path: Path) -> list[np.ndarray]:
    """All frames of a video file (OpenCV) as H×W uint8 gray."""
    import cv2

    if not path.is_file():
        raise UserError(f"video file not found: {path}")
    os.environ.setdefault("OPENCV_FFMPEG_LOGLEVEL", "-8")  # FFmpeg's own stderr lines (AV_LOG_QUIET): ours is one
    cap = cv2.VideoCapture(str(path))
    frames = []
    while True:
        ok, fr = cap.read()
        if not ok:
            break
        frames.append(cv2.cvtColor(fr, cv2.COLOR_BGR2GRAY) if fr.ndim == 3 else fr)
    cap.release()
    if not frames:
        raise UserError(f"cannot read any video frame from {path}")
    return frames


def _n_frames(path: Path) -> int:
    if path.suffix.lower() in VIDEO_EXTENSIONS:
        return len(_frames(path))
    from PIL import Image, UnidentifiedImageError

    try:
        with Image.open(path) as im:
            return max(1, min(int(getattr(im, "n_frames", 1)), MAX_FRAMES))
    except (UnidentifiedImageError, OSError, ValueError, TypeError, IndexError, KeyError, EOFError, Image.DecompressionBombError):
        return 1  # let the reader raise its one-line error later


def quiet_opencv() -> None:
    """Silence OpenCV's own stderr logging (a corrupt PNG is reported once, as our UserError)."""
    import cv2

    try:
        cv2.utils.logging.setLogLevel(cv2.utils.logging.LOG_LEVEL_SILENT)
    except AttributeError:  # pragma: no cover - very old OpenCV
        pass


def collect_images(inputs) -> tuple[list[ImageItem], Path]:
    """Expand inputs (folder, glob, .txt list, files, GIF/video) → (items, root).

    Animated GIF/TIFF and videos expand into one item per frame.
    """
    quiet_opencv()
    if isinstance(inputs, (str, Path)):
        inputs = [inputs]
    paths: list[Path] = []
    for s in inputs:
        p = Path(s)
        if p.suffix.lower() in VIDEO_EXTENSIONS:
            if not p.is_file():
                raise UserError(f"video file not found: {p}")
            paths.append(p)
        else:
            paths.extend(list_images(s))
    if len(inputs) == 1 and Path(inputs[0]).is_dir():
        root = Path(inputs[0])
    else:
        root = Path(os.path.commonpath([str(q.resolve().parent) for q in paths]))
    items = []
    for p in paths:
        try:
            rel = p.resolve().relative_to(root.resolve()).as_posix()
        except ValueError:
            rel = p.name
        n = _n_frames(p) if p.suffix.lower() in MULTI_FRAME + VIDEO_EXTENSIONS else 1
        if n > 1:
            items.extend(ImageItem(f"{rel}/{i:04d}", p, i) for i in range(n))
        else:
            items.append(ImageItem(rel, p))
    return items, root


def cap_size(img: np.ndarray, max_side: int = MAX_SIDE) -> tuple[np.ndarray, float]:
    """Downscale so that max(H, W) <= max_side; returns (image, factor original/scaled px)."""
    import cv2

    h, w = img.shape[:2]
    if max_side is None or max(h, w) <= max_side:
        return img, 1.0
    f = max(h, w) / float(max_side)
    out = cv2.resize(img, (max(1, round(w / f)), max(1, round(h / f))), interpolation=cv2.INTER_AREA)
    return out, max(h, w) / float(max(out.shape))


def to_original(xy: np.ndarray, factor: float) -> np.ndarray:
    """Keypoints (N, 2) in a downscaled image → original pixels (pixel centres at integers)."""
    if factor == 1.0:
        return xy
    return ((xy + 0.5) * factor - 0.5).astype(np.float32)


def listed_images(inputs) -> list[Path]:
    """The images named in the ``.txt`` list inputs (folders, globs and files are inputs as given), for
    :func:`didymosnet.outputs.check_not_input`: no frame counting, no decoding."""
    if isinstance(inputs, (str, Path)):
        inputs = [inputs]
    return [q for i in inputs if str(i).lower().endswith(".txt") for q in list_images(i)]
