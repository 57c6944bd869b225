"""Read and write COLMAP sparse models (``cameras``, ``images``, ``points3D``; ``.bin`` or ``.txt``).

A small reader/writer of the documented COLMAP model format, so that a truncated or partial model
gives a one-line :class:`~didymosnet.errors.UserError` instead of a C++ abort, and so that ids may start
at 0 (AstroVision). Files written here are read by ``pycolmap.Reconstruction`` (tested).

Conventions (COLMAP's): ``qvec = (qw, qx, qy, qz)`` and ``tvec`` map world (body-fixed) points into the
camera frame, ``x_C = R(q) @ x_B + t``; 2D points use COLMAP pixel coordinates (centre of the top-left
pixel at (0.5, 0.5)). Only ``SIMPLE_PINHOLE`` and ``PINHOLE`` cameras are supported (no distortion).
"""

from __future__ import annotations

import os
import struct
import tempfile
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..errors import UserError

MODEL_FILES = ("cameras", "images", "points3D")
_MODEL_IDS = {0: ("SIMPLE_PINHOLE", 3), 1: ("PINHOLE", 4)}
_MODEL_NAMES = {v[0]: (k, v[1]) for k, v in _MODEL_IDS.items()}
INVALID_POINT3D = -1


@dataclass
class ColmapCamera:
    id: int
    model: str  # "PINHOLE" or "SIMPLE_PINHOLE"
    width: int
    height: int
    params: np.ndarray  # float64: (fx, fy, cx, cy) or (f, cx, cy)


@dataclass
class ColmapImage:
    id: int
    qvec: np.ndarray  # (4,) float64, (w, x, y, z)
    tvec: np.ndarray  # (3,) float64
    camera_id: int
    name: str
    xys: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))  # (M, 2) COLMAP pixels
    point3D_ids: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int64))  # (M,) -1 = none


@dataclass
class ColmapPoint3D:
    id: int
    xyz: np.ndarray  # (3,) float64, body frame
    rgb: np.ndarray  # (3,) uint8
    error: float
    image_ids: np.ndarray  # (L,) int
    point2D_idxs: np.ndarray  # (L,) int


@dataclass
class ColmapModel:
    cameras: dict[int, ColmapCamera]
    images: dict[int, ColmapImage]
    points3D: dict[int, ColmapPoint3D]


# ----------------------------------------------------------------------------------------------- rotations
def qvec_to_rotmat(q) -> np.ndarray:
    """(4,) Hamilton quaternion (w, x, y, z) -> (3, 3) rotation matrix (normalises q)."""
    w, x, y, z = np.asarray(q, np.float64) / np.linalg.norm(q)
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    )


def rotmat_to_qvec(R) -> np.ndarray:
    """(3, 3) rotation -> (4,) quaternion (w, x, y, z) with w >= 0."""
    from scipy.spatial.transform import Rotation

    x, y, z, w = Rotation.from_matrix(np.asarray(R, np.float64)).as_quat()
    q = np.array([w, x, y, z])
    return -q if w < 0 else q


# ----------------------------------------------------------------------------------------------- reading
def find_model(path: Path) -> tuple[Path, str] | None:
    """Return (dir, ext) of the COLMAP model in ``path`` or ``path/sparse[/0]``; None if there is none.

    Raises UserError for a partial model (some of the three files missing).
    """
    for d in (path, path / "sparse", path / "sparse" / "0"):
        for ext in (".bin", ".txt"):
            present = [(d / f"{m}{ext}").is_file() for m in MODEL_FILES]
            if all(present):
                return d, ext
            if any(present):
                missing = [f"{m}{ext}" for m, p in zip(MODEL_FILES, present) if not p]
                raise UserError(f"{d}: incomplete COLMAP model, missing {', '.join(missing)}")
    return None


class _Reader:
    def __init__(self, path: Path):
        self.path = path
        self.buf = path.read_bytes()
        self.pos = 0

    def read(self, fmt: str):
        n = struct.calcsize("<" + fmt)
        if self.pos + n > len(self.buf):
            raise UserError(f"{self.path}: truncated COLMAP file (ends at byte {len(self.buf)})")
        out = struct.unpack_from("<" + fmt, self.buf, self.pos)
        self.pos += n
        return out

    def array(self, dtype, count: int) -> np.ndarray:
        dt = np.dtype(dtype).newbyteorder("<")
        n = dt.itemsize * count
        if count < 0 or self.pos + n > len(self.buf):
            raise UserError(f"{self.path}: truncated COLMAP file (ends at byte {len(self.buf)})")
        out = np.frombuffer(self.buf, dt, count, self.pos)
        self.pos += n
        return out

    def cstring(self) -> str:
        end = self.buf.find(b"\x00", self.pos)
        if end < 0:
            raise UserError(f"{self.path}: truncated COLMAP file (unterminated image name)")
        try:
            s = self.buf[self.pos : end].decode("utf-8")
        except UnicodeDecodeError:
            raise UserError(f"{self.path}: an image name at byte {self.pos} is not UTF-8") from None
        self.pos = end + 1
        return s

    def done(self):
        if self.pos != len(self.buf):
            raise UserError(f"{self.path}: {len(self.buf) - self.pos} unexpected trailing bytes")


def _camera(path, cid, model, w, h, params) -> ColmapCamera:
    if model not in _MODEL_NAMES:
        raise UserError(f"{path}: camera {cid} has model {model}; only PINHOLE/SIMPLE_PINHOLE are supported")
    if len(params) != _MODEL_NAMES[model][1]:
        raise UserError(f"{path}: camera {cid} ({model}) has {len(params)} parameters")
    return ColmapCamera(int(cid), model, int(w), int(h), np.asarray(params, np.float64))


def read_cameras_bin(path: Path) -> dict[int, ColmapCamera]:
    r = _Reader(path)
    out = {}
    for _ in range(r.read("Q")[0]):
        cid, mid, w, h = r.read("iiQQ")
        if mid not in _MODEL_IDS:
            raise UserError(f"{path}: camera {cid} has model id {mid}; only PINHOLE/SIMPLE_PINHOLE are supported")
        name, npar = _MODEL_IDS[mid]
        out[cid] = _camera(path, cid, name, w, h, r.array(np.float64, npar))
    r.done()
    return out


def read_images_bin(path: Path) -> dict[int, ColmapImage]:
    r = _Reader(path)
    out = {}
    for _ in range(r.read("Q")[0]):
        iid, qw, qx, qy, qz, tx, ty, tz, cid = r.read("I7dI")
        name = r.cstring()
        (n2d,) = r.read("Q")
        rec = r.array([("x", "<f8"), ("y", "<f8"), ("id", "<i8")], n2d)
        out[iid] = ColmapImage(
            iid,
            np.array([qw, qx, qy, qz]),
            np.array([tx, ty, tz]),
            cid,
            name,
            np.stack([rec["x"], rec["y"]], 1).astype(np.float64),
            rec["id"].astype(np.int64),
        )
    r.done()
    return out


def read_points3D_bin(path: Path) -> dict[int, ColmapPoint3D]:
    r = _Reader(path)
    out = {}
    for _ in range(r.read("Q")[0]):
        pid, x, y, z, cr, cg, cb, err, ntr = r.read("Q3d3BdQ")
        tr = r.array([("img", "<u4"), ("idx", "<u4")], ntr)
        out[pid] = ColmapPoint3D(
            pid,
            np.array([x, y, z]),
            np.array([cr, cg, cb], np.uint8),
            err,
            tr["img"].astype(np.int64),
            tr["idx"].astype(np.int64),
        )
    r.done()
    return out


def _read_text(path: Path) -> str:
    try:
        return path.read_bytes().decode("utf-8")
    except UnicodeDecodeError as e:
        raise UserError(f"{path}: not UTF-8 text (byte {e.start})") from None


def _text_lines(path: Path):
    for i, line in enumerate(_read_text(path).splitlines(), 1):
        s = line.strip()
        if s and not s.startswith("#"):
            yield i, s


def read_cameras_txt(path: Path) -> dict[int, ColmapCamera]:
    out = {}
    for ln, s in _text_lines(path):
        f = s.split()
        try:
            out[int(f[0])] = _camera(path, f[0], f[1], f[2], f[3], [float(v) for v in f[4:]])
        except (IndexError, ValueError) as e:
            raise UserError(f"{path}:{ln}: bad camera line ({e})") from None
    return out


def read_images_txt(path: Path) -> dict[int, ColmapImage]:
    out = {}
    lines = list(_text_lines_keep_empty(path))
    if len(lines) % 2:
        raise UserError(f"{path}: truncated COLMAP file (odd number of image lines)")
    for (ln, a), (_, b) in zip(lines[::2], lines[1::2]):
        f = a.split()
        try:
            iid, cid = int(f[0]), int(f[8])
            vals = [float(v) for v in f[1:8]]
            name = " ".join(f[9:])
            p = b.split()
            if len(p) % 3:
                raise ValueError("points2D line needs X Y POINT3D_ID triples")
            xys = np.array([[float(p[i]), float(p[i + 1])] for i in range(0, len(p), 3)]).reshape(-1, 2)
            ids = np.array([int(p[i + 2]) for i in range(0, len(p), 3)], np.int64)
        except (IndexError, ValueError) as e:
            raise UserError(f"{path}:{ln}: bad image line ({e})") from None
        if not name:
            raise UserError(f"{path}:{ln}: image {iid} has no name")
        out[iid] = ColmapImage(iid, np.array(vals[:4]), np.array(vals[4:]), cid, name, xys, ids)
    return out


def _text_lines_keep_empty(path: Path):
    """images.txt pairs lines; the points2D line may be empty, so only comments are dropped."""
    for i, line in enumerate(_read_text(path).splitlines(), 1):
        if not line.startswith("#"):
            yield i, line.strip()


def read_points3D_txt(path: Path) -> dict[int, ColmapPoint3D]:
    out = {}
    for ln, s in _text_lines(path):
        f = s.split()
        try:
            pid = int(f[0])
            tr = np.array([int(v) for v in f[8:]], np.int64)
            if len(tr) % 2:
                raise ValueError("odd track length")
            out[pid] = ColmapPoint3D(
                pid,
                np.array([float(v) for v in f[1:4]]),
                np.array([int(v) for v in f[4:7]], np.uint8),
                float(f[7]),
                tr[0::2],
                tr[1::2],
            )
        except (IndexError, ValueError) as e:
            raise UserError(f"{path}:{ln}: bad point line ({e})") from None
    return out


def read_model(path) -> ColmapModel:
    """Read a COLMAP model from ``path`` (or ``path/sparse[/0]``), ``.bin`` preferred over ``.txt``."""
    path = Path(path)
    found = find_model(path)
    if found is None:
        raise UserError(f"{path}: no COLMAP model (cameras.bin, images.bin, points3D.bin or .txt)")
    d, ext = found
    if ext == ".bin":
        cams, imgs, pts = (
            read_cameras_bin(d / "cameras.bin"),
            read_images_bin(d / "images.bin"),
            read_points3D_bin(d / "points3D.bin"),
        )
    else:
        cams, imgs, pts = (
            read_cameras_txt(d / "cameras.txt"),
            read_images_txt(d / "images.txt"),
            read_points3D_txt(d / "points3D.txt"),
        )
    for im in imgs.values():
        if im.camera_id not in cams:
            raise UserError(f"{d / ('images' + ext)}: image {im.id} refers to missing camera {im.camera_id}")
    for p in pts.values():
        for iid, idx in zip(p.image_ids, p.point2D_idxs):
            if iid not in imgs or idx >= len(imgs[iid].xys):
                raise UserError(f"{d / ('points3D' + ext)}: point {p.id} observes missing image/point2D ({iid}, {idx})")
    return ColmapModel(cams, imgs, pts)


# ----------------------------------------------------------------------------------------------- writing
def _umask() -> int:
    """The process umask (read once: reading it means setting it)."""
    global _UMASK
    if _UMASK is None:
        _UMASK = os.umask(0o022)
        os.umask(_UMASK)
    return _UMASK


_UMASK = None


def _atomic_write(path: Path, data: bytes):
    """Write ``data`` to ``path`` through a temporary file in the same folder and ``os.replace``."""
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix="." + path.name, suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(data)
        os.chmod(tmp, 0o666 & ~_umask())  # mkstemp's 0600 would make the scene private to its writer
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


def _bin_cameras(cams) -> bytes:
    out = [struct.pack("<Q", len(cams))]
    for c in sorted(cams.values(), key=lambda c: c.id):
        mid, npar = _MODEL_NAMES[c.model]
        out.append(struct.pack("<iiQQ", c.id, mid, c.width, c.height))
        out.append(np.asarray(c.params, "<f8").reshape(npar).tobytes())
    return b"".join(out)


def _bin_images(imgs) -> bytes:
    out = [struct.pack("<Q", len(imgs))]
    for im in sorted(imgs.values(), key=lambda i: i.id):
        out.append(struct.pack("<I7dI", im.id, *im.qvec, *im.tvec, im.camera_id))
        out.append(im.name.encode("utf-8") + b"\x00")
        rec = np.zeros(len(im.xys), [("x", "<f8"), ("y", "<f8"), ("id", "<i8")])
        rec["x"], rec["y"] = np.asarray(im.xys).reshape(-1, 2).T
        rec["id"] = im.point3D_ids
        out.append(struct.pack("<Q", len(rec)) + rec.tobytes())
    return b"".join(out)


def _bin_points(pts) -> bytes:
    out = [struct.pack("<Q", len(pts))]
    for p in sorted(pts.values(), key=lambda p: p.id):
        out.append(struct.pack("<Q3d3BdQ", p.id, *p.xyz, *[int(v) for v in p.rgb], p.error, len(p.image_ids)))
        tr = np.zeros(len(p.image_ids), [("img", "<u4"), ("idx", "<u4")])
        tr["img"], tr["idx"] = p.image_ids, p.point2D_idxs
        out.append(tr.tobytes())
    return b"".join(out)


def _txt_cameras(cams) -> bytes:
    lines = ["# Camera list: CAMERA_ID, MODEL, WIDTH, HEIGHT, PARAMS[]"]
    for c in sorted(cams.values(), key=lambda c: c.id):
        lines.append(f"{c.id} {c.model} {c.width} {c.height} " + " ".join(repr(float(v)) for v in c.params))
    return ("\n".join(lines) + "\n").encode()


def _txt_images(imgs) -> bytes:
    lines = ["# Image list: IMAGE_ID, QW, QX, QY, QZ, TX, TY, TZ, CAMERA_ID, NAME", "#   POINTS2D[] as (X, Y, POINT3D_ID)"]
    for im in sorted(imgs.values(), key=lambda i: i.id):
        lines.append(f"{im.id} " + " ".join(repr(float(v)) for v in (*im.qvec, *im.tvec)) + f" {im.camera_id} {im.name}")
        lines.append(" ".join(f"{x!r} {y!r} {int(i)}" for (x, y), i in zip(np.asarray(im.xys).tolist(), im.point3D_ids)))
    return ("\n".join(lines) + "\n").encode()


def _txt_points(pts) -> bytes:
    lines = ["# 3D point list: POINT3D_ID, X, Y, Z, R, G, B, ERROR, TRACK[] as (IMAGE_ID, POINT2D_IDX)"]
    for p in sorted(pts.values(), key=lambda p: p.id):
        tr = " ".join(f"{int(a)} {int(b)}" for a, b in zip(p.image_ids, p.point2D_idxs))
        lines.append(
            f"{p.id} "
            + " ".join(repr(float(v)) for v in p.xyz)
            + " "
            + " ".join(str(int(v)) for v in p.rgb)
            + f" {float(p.error)!r} {tr}"
        )
    return ("\n".join(lines) + "\n").encode()


def write_model(model: ColmapModel, path, ext: str = ".bin") -> None:
    """Write ``model`` into folder ``path`` as ``.bin`` or ``.txt``, each file atomically.

    ``points3D`` and ``images`` are written first and ``cameras`` last, so a model that is missing
    ``cameras.*`` is one whose writing was interrupted.
    """
    path = Path(path)
    for c in model.cameras.values():
        if c.model not in _MODEL_NAMES:
            raise UserError(f"camera {c.id}: unsupported model {c.model}")
    if ext == ".bin":
        parts = [("points3D", _bin_points), ("images", _bin_images), ("cameras", _bin_cameras)]
    elif ext == ".txt":
        parts = [("points3D", _txt_points), ("images", _txt_images), ("cameras", _txt_cameras)]
    else:
        raise UserError(f"COLMAP model extension must be .bin or .txt, not {ext!r}")
    objs = {"points3D": model.points3D, "images": model.images, "cameras": model.cameras}
    for name, fn in parts:
        _atomic_write(path / f"{name}{ext}", fn(objs[name]))
