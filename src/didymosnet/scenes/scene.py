"""A posed scene on disk (AstroVision layout): COLMAP model, images, range maps, masks, ``scene.json``.

Layout of a scene folder ``DIR``::

    DIR/cameras.bin images.bin points3D.bin   COLMAP model (or .txt; or under DIR/sparse[/0])
    DIR/images/<name>                         8/16-bit PNG (gray; RGB(A) is read as gray)
    DIR/depth/<stem>.npy                      float32 H x W range along each ray (NOT z), NaN = miss
    DIR/masks/<stem>.png                      255 where the surface is visible and lit
    DIR/scene.json                            body, unit, per-image Sun direction, renderer settings

See :mod:`didymosnet.scenes.geometry` for frames and the pixel convention.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path

import cv2
import numpy as np

from ..errors import UserError
from . import colmap

SCENE_JSON = "scene.json"


@dataclass(frozen=True)
class Camera:
    """Pinhole intrinsics in the COLMAP convention (top-left pixel centre at (0.5, 0.5)); pixels."""

    width: int
    height: int
    fx: float
    fy: float
    cx: float
    cy: float

    @property
    def K(self) -> np.ndarray:
        """(3, 3) float64 calibration matrix, COLMAP convention (subtract 0.5 from cx, cy for OpenCV)."""
        return np.array([[self.fx, 0.0, self.cx], [0.0, self.fy, self.cy], [0.0, 0.0, 1.0]])

    @classmethod
    def from_colmap(cls, c: colmap.ColmapCamera) -> "Camera":
        p = c.params
        if c.model == "SIMPLE_PINHOLE":
            return cls(c.width, c.height, float(p[0]), float(p[0]), float(p[1]), float(p[2]))
        return cls(c.width, c.height, float(p[0]), float(p[1]), float(p[2]), float(p[3]))

    def to_colmap(self, camera_id: int) -> colmap.ColmapCamera:
        return colmap.ColmapCamera(
            camera_id, "PINHOLE", int(self.width), int(self.height), np.array([self.fx, self.fy, self.cx, self.cy], np.float64)
        )


def read_gray_image(path: Path) -> np.ndarray:
    """Read an 8/16-bit image as H x W gray uint8/uint16; colour is converted with ITU-R 601 weights."""
    img = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
    if img is None:
        raise UserError(f"{path}: cannot read image (missing, empty or not an image)")
    if img.dtype not in (np.uint8, np.uint16):
        raise UserError(f"{path}: image has dtype {img.dtype}; expected 8- or 16-bit")
    if img.ndim == 3:
        if img.shape[2] == 4:
            img = img[:, :, :3]
        if img.shape[2] == 1:
            img = img[:, :, 0]
        elif np.array_equal(img[:, :, 0], img[:, :, 1]) and np.array_equal(img[:, :, 0], img[:, :, 2]):
            img = np.ascontiguousarray(img[:, :, 0])
        else:
            img = cv2.cvtColor(img, cv2.COLOR_BGR2GRAY)
    return img


def validate_depth(depth, path, shape=None) -> np.ndarray:
    """Check a range map: 2D, float, no negative or infinite value; returns float32 (NaN = invalid)."""
    d = np.asarray(depth)
    if d.ndim != 2 or not np.issubdtype(d.dtype, np.floating):
        raise UserError(f"{path}: depth must be a 2D float array, got {d.dtype} {d.shape}")
    if shape is not None and d.shape != tuple(shape):
        raise UserError(f"{path}: depth is {d.shape[1]}x{d.shape[0]}, image is {shape[1]}x{shape[0]}")
    d = d.astype(np.float32, copy=False)
    with np.errstate(invalid="ignore"):
        if np.any(d < 0):
            raise UserError(f"{path}: depth has {int(np.sum(d < 0))} negative values (range must be >= 0)")
    if np.any(np.isinf(d)):
        raise UserError(f"{path}: depth has infinite values (use NaN for rays that miss)")
    return d


def load_depth_file(p, shape=None) -> np.ndarray:
    """A range map ``.npy`` (float H × W, no pickle) checked by :func:`validate_depth`."""
    p = Path(p)
    try:
        d = np.load(p, allow_pickle=False)
    except Exception as e:  # noqa: BLE001 - numpy's header parser raises ValueError, SyntaxError, TokenError, …
        raise UserError(f"{p}: cannot read depth map ({str(e).splitlines()[0][:120] if str(e) else type(e).__name__})") from None
    if not isinstance(d, np.ndarray):
        raise UserError(f"{p}: not a single depth array")
    return validate_depth(d, p, shape)


def check_meta(meta, path) -> dict:
    """Validate a ``scene.json`` mapping: ``body``/``unit`` strings, ``sun`` {name: 3-vector}."""
    if not isinstance(meta, dict):
        raise UserError(f"{path}: scene.json must hold a JSON object")
    for k in ("body", "unit"):
        if k in meta and not isinstance(meta[k], str):
            raise UserError(f"{path}: {k!r} must be a string")
    sun = meta.get("sun", {})
    if not isinstance(sun, dict):
        raise UserError(f"{path}: 'sun' must map image names to 3-vectors")
    for name, v in sun.items():
        a = np.asarray(v, dtype=object)
        if (
            a.shape != (3,)
            or not all(isinstance(x, (int, float)) and not isinstance(x, bool) for x in a)
            or not np.isfinite(np.asarray(v, np.float64)).all()
            or not np.linalg.norm(np.asarray(v, float)) > 0
        ):
            raise UserError(f"{path}: sun direction of {name!r} is not a non-zero finite 3-vector")
    return meta


class Scene:
    """A posed scene folder; see the module docstring for the layout.

    Attributes: ``root`` (Path), ``body`` (str), ``unit`` (length unit of poses/depth, e.g. "km"),
    ``meta`` (the scene.json dict, {} if absent), ``image_ids`` (sorted list), ``names`` {id: name}.
    """

    check_meta = staticmethod(check_meta)

    def __init__(self, root, model: colmap.ColmapModel, meta: dict):
        self.root = Path(root)
        self.meta = meta
        self.body = str(meta.get("body", "unknown"))
        self.unit = str(meta.get("unit", "unknown"))
        self._model = model
        self.image_ids = sorted(model.images)
        self.names = {i: model.images[i].name for i in self.image_ids}
        self._cams = {cid: Camera.from_colmap(c) for cid, c in model.cameras.items()}
        self._poses = {i: (colmap.qvec_to_rotmat(im.qvec), np.asarray(im.tvec, np.float64)) for i, im in model.images.items()}

    def __repr__(self):
        return f"Scene({str(self.root)!r}, body={self.body!r}, {len(self.image_ids)} images)"

    def __len__(self):
        return len(self.image_ids)

    def _check(self, image_id):
        if image_id not in self._poses:
            raise UserError(f"scene {self.root}: no image with id {image_id}")

    def camera(self, image_id: int) -> Camera:
        self._check(image_id)
        return self._cams[self._model.images[image_id].camera_id]

    def pose(self, image_id: int) -> tuple[np.ndarray, np.ndarray]:
        """(R (3, 3), t (3,)) float64 mapping body-fixed to camera: ``x_C = R @ x_B + t``."""
        self._check(image_id)
        R, t = self._poses[image_id]
        return R.copy(), t.copy()

    def center(self, image_id: int) -> np.ndarray:
        """Camera centre in the body frame (3,), scene units."""
        R, t = self.pose(image_id)
        return -R.T @ t

    def sun(self, image_id: int) -> np.ndarray | None:
        """Unit vector from the body towards the Sun in the body frame, or None if not recorded."""
        self._check(image_id)
        s = self.meta.get("sun", {}).get(self.names[image_id])
        if s is None:
            return None
        s = np.asarray(s, np.float64)
        return s / np.linalg.norm(s)

    def _stem(self, image_id):
        return Path(self.names[image_id]).stem

    def image_path(self, image_id: int) -> Path:
        self._check(image_id)
        return self.root / "images" / self.names[image_id]

    def depth_path(self, image_id: int) -> Path:
        self._check(image_id)
        return self.root / "depth" / f"{self._stem(image_id)}.npy"

    def mask_path(self, image_id: int) -> Path:
        self._check(image_id)
        return self.root / "masks" / f"{self._stem(image_id)}.png"

    def load_image(self, image_id: int) -> np.ndarray:
        """H x W uint8 or uint16 gray image."""
        img = read_gray_image(self.image_path(image_id))
        cam = self.camera(image_id)
        if img.shape != (cam.height, cam.width):
            raise UserError(
                f"{self.image_path(image_id)}: image is {img.shape[1]}x{img.shape[0]}, camera says {cam.width}x{cam.height}"
            )
        return img

    @property
    def has_depth(self) -> bool:
        return bool(self.image_ids) and all(self.depth_path(i).is_file() for i in self.image_ids)

    def load_depth(self, image_id: int) -> np.ndarray:
        """float32 H x W range along each pixel's ray (scene units); NaN where the ray misses."""
        p = self.depth_path(image_id)
        if not p.is_file():
            raise UserError(
                f"scene {self.root} has no depth maps: render them with "
                f"`didymosnet render --scene {self.root} --mesh FILE --depth-only`"
            )
        cam = self.camera(image_id)
        return load_depth_file(p, (cam.height, cam.width))

    def load_mask(self, image_id: int) -> np.ndarray:
        """bool H x W: surface visible and lit; without a mask file, where the depth is finite."""
        p = self.mask_path(image_id)
        if not p.is_file():
            return np.isfinite(self.load_depth(image_id))
        m = cv2.imread(str(p), cv2.IMREAD_GRAYSCALE)
        cam = self.camera(image_id)
        if m is None:
            raise UserError(f"{p}: cannot read mask image")
        if m.shape != (cam.height, cam.width):
            raise UserError(f"{p}: mask is {m.shape[1]}x{m.shape[0]}, camera says {cam.width}x{cam.height}")
        return m > 127

    @cached_property
    def points3D(self):
        """(ids (N,) int64, xyz (N, 3) float64, observations {point_id: [(image_id, x, y), ...]}).

        Observation ``x, y`` are OpenCV pixels (top-left centre (0, 0)), converted from COLMAP's.
        """
        pts = self._model.points3D
        ids = np.array(sorted(pts), np.int64)
        xyz = np.array([pts[i].xyz for i in ids], np.float64).reshape(-1, 3)
        obs = {}
        for i in ids:
            p = pts[i]
            lst = []
            for iid, idx in zip(p.image_ids, p.point2D_idxs):
                x, y = self._model.images[int(iid)].xys[int(idx)]
                lst.append((int(iid), float(x) - 0.5, float(y) - 0.5))
            obs[int(i)] = lst
        return ids, xyz, obs


def load_scene(path) -> Scene:
    """Open a scene folder (see module docstring); raises UserError naming the file and problem."""
    root = Path(path)
    if not root.is_dir():
        raise UserError(f"{root}: scene folder does not exist")
    model = colmap.read_model(root)
    meta = {}
    mp = root / SCENE_JSON
    if mp.is_file():
        try:
            meta = json.loads(mp.read_bytes().decode("utf-8"))
        except UnicodeDecodeError:
            raise UserError(f"{mp}: not UTF-8 text") from None
        except json.JSONDecodeError as e:
            raise UserError(f"{mp}: invalid JSON ({e})") from None
        check_meta(meta, mp)
    return Scene(root, model, meta)


def scene_inputs(root) -> list[Path]:
    """What a scene reader reads of the scene folder ``root``: its model files (``cameras``, ``images``,
    ``points3D`` .bin/.txt, ``scene.json``) and its ``images``, ``depth`` and ``masks`` folders, for
    :func:`didymosnet.outputs.check_not_input` (an output that would replace one of them is refused)."""
    root = Path(root)
    if not root.is_dir():
        return [root]
    return [root, *scene_model_files(root), *(root / d for d in ("images", "depth", "masks") if (root / d).is_dir())]


def scene_model_files(root) -> list[Path]:
    """The model files of the scene folder ``root``: ``cameras``, ``images``, ``points3D`` (.bin/.txt) and
    ``scene.json``, sorted."""
    model = ("cameras", "images", "points3D")
    return [p for p in sorted(Path(root).iterdir()) if p.is_file() and (p.stem in model or p.name == "scene.json")]
