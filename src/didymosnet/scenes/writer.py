"""Write a scene folder (see :mod:`didymosnet.scenes.scene`): files atomically, the COLMAP model last.

A scene is complete only once ``cameras.bin`` exists, which :meth:`SceneWriter.close` writes after
everything else; an interrupted render therefore leaves a folder that :func:`load_scene` rejects.
"""

from __future__ import annotations

import io
import json
import os
from pathlib import Path

import cv2
import numpy as np

from ..errors import UserError
from . import colmap
from .colmap import _atomic_write
from .geometry import project, sample_depth
from .scene import SCENE_JSON, Camera, validate_depth


def write_png(path: Path, img: np.ndarray) -> None:
    """Atomically write an H x W uint8/uint16 (or bool -> 0/255) PNG."""
    if img.dtype == bool:
        img = img.astype(np.uint8) * 255
    ok, buf = cv2.imencode(".png", img)
    if not ok:
        raise UserError(f"{path}: PNG encoding failed")
    _atomic_write(path, buf.tobytes())


def write_npy(path: Path, arr: np.ndarray) -> None:
    bio = io.BytesIO()
    np.save(bio, arr, allow_pickle=False)
    _atomic_write(path, bio.getvalue())


def write_json(path: Path, obj) -> None:
    _atomic_write(path, (json.dumps(obj, indent=1, sort_keys=True) + "\n").encode())


def image_files(root: Path, name: str):
    stem = Path(name).stem
    return root / "images" / name, root / "depth" / f"{stem}.npy", root / "masks" / f"{stem}.png"


class SceneWriter:
    """Collects cameras/poses while image, depth and mask files are written; ``close()`` finishes.

    >>> w = SceneWriter(out, body="bennu", unit="km", meta={"seed": 0})
    >>> w.add_image(0, "000000.png", cam, R, t, image=img, depth=rng, mask=m, sun=s)   # doctest: +SKIP
    >>> w.close(points3D=...)                                                          # doctest: +SKIP
    """

    def __init__(self, root, body: str, unit: str, meta: dict | None = None, overwrite: bool = False):
        self.root = Path(root)
        if (self.root / "cameras.bin").exists() and not overwrite:
            raise UserError(f"{self.root}: already holds a scene (use --overwrite to replace it)")
        self.root.mkdir(parents=True, exist_ok=True)
        for f in ("cameras.bin", "images.bin", "points3D.bin"):  # an old model must not survive a re-render
            if (self.root / f).exists():
                os.unlink(self.root / f)
        self.meta = dict(meta or {})
        self.meta.update(format="didymosnet-scene", version=1, body=body, unit=unit)
        self.meta.setdefault("sun", {})
        self.meta.setdefault("images", {})
        self._cams: dict[Camera, int] = {}
        self.images: dict[int, colmap.ColmapImage] = {}
        self.cameras: dict[int, Camera] = {}

    def add_image(
        self, image_id: int, name: str, cam: Camera, R, t, image=None, depth=None, mask=None, sun=None, info: dict | None = None
    ) -> None:
        """Register image ``image_id`` with pose ``x_C = R x_B + t``; write whichever arrays are given.

        ``image`` H x W uint8/uint16, ``depth`` float32 range (NaN = miss), ``mask`` bool; ``sun`` unit
        vector towards the Sun in the body frame; ``info`` extra per-image metadata for scene.json.
        """
        if cam not in self._cams:
            self._cams[cam] = len(self._cams)
        cid = self._cams[cam]
        self.cameras[cid] = cam
        ip, dp, mp = image_files(self.root, name)
        if image is not None:
            write_png(ip, image)
        if depth is not None:
            write_npy(dp, validate_depth(depth, dp, (cam.height, cam.width)))
        if mask is not None:
            write_png(mp, np.asarray(mask, bool))
        self.images[image_id] = colmap.ColmapImage(
            int(image_id), colmap.rotmat_to_qvec(R), np.asarray(t, np.float64).copy(), cid, name
        )
        if sun is not None:
            self.meta["sun"][name] = [float(v) for v in np.asarray(sun, np.float64) / np.linalg.norm(sun)]
        if info:
            self.meta["images"][name] = info

    def close(self, points3D=None, ext: str = ".bin") -> Path:
        """Write scene.json, then the COLMAP model (cameras last). ``points3D`` from :func:`make_tracks`."""
        pts = {}
        if points3D is not None:
            pts = _attach_tracks(self.images, *points3D)
        write_json(self.root / SCENE_JSON, self.meta)
        cams = {cid: c.to_colmap(cid) for cid, c in self.cameras.items()}
        colmap.write_model(colmap.ColmapModel(cams, self.images, pts), self.root, ext)
        return self.root


def _attach_tracks(images, xyz, obs):
    """Store observations ``obs`` (list per point of (image_id, u_cv, v_cv)) as COLMAP points2D/tracks."""
    per_img = {i: [] for i in images}
    pts = {}
    for pid, (X, track) in enumerate(zip(xyz, obs)):
        iids, idxs = [], []
        for iid, u, v in track:
            lst = per_img[iid]
            iids.append(iid)
            idxs.append(len(lst))
            lst.append((u + 0.5, v + 0.5, pid))
        pts[pid] = colmap.ColmapPoint3D(
            pid,
            np.asarray(X, np.float64),
            np.array([128, 128, 128], np.uint8),
            0.0,
            np.array(iids, np.int64),
            np.array(idxs, np.int64),
        )
    for iid, lst in per_img.items():
        a = np.array(lst, np.float64).reshape(-1, 3)
        images[iid].xys = a[:, :2]
        images[iid].point3D_ids = a[:, 2].astype(np.int64)
    return pts


def make_tracks(views, n_per_image: int = 200, rel_tol: float = 1e-3, seed: int = 0):
    """Landmarks from range maps: sample ``n_per_image`` masked pixels per view, back-project them, and
    observe each in every other view where it projects inside the mask with a range that agrees with
    that view's map within ``rel_tol`` (visibility test).

    ``views``: list of (image_id, Camera, R, t, depth, mask). Returns (xyz (N, 3), obs) where obs[k] is a
    list of (image_id, u, v) in OpenCV pixels: exact projections of xyz[k], the first one the seed pixel.
    """
    from .geometry import backproject

    rng = np.random.default_rng(seed)
    xyz, obs = [], []
    for a, (ia, cam_a, Ra, ta, da, ma) in enumerate(views):
        vv, uu = np.nonzero(ma & np.isfinite(da))
        if len(uu) == 0:
            continue
        sel = rng.choice(len(uu), size=min(n_per_image, len(uu)), replace=False)
        uv = np.stack([uu[sel], vv[sel]], 1).astype(np.float64)
        X = backproject(cam_a, Ra, ta, uv, da[vv[sel], uu[sel]])
        tracks = [[(ia, *p)] for p in uv.tolist()]
        for b, (ib, cam_b, Rb, tb, db, mb) in enumerate(views):
            if b == a:
                continue
            uvb, z, dist = project(cam_b, Rb, tb, X)
            rb = sample_depth(db, uvb)
            ok = (z > 0) & np.isfinite(rb) & (np.abs(rb - dist) <= rel_tol * dist)
            ok[ok] = mb[np.rint(uvb[ok, 1]).astype(int), np.rint(uvb[ok, 0]).astype(int)]
            for k in np.nonzero(ok)[0]:
                tracks[k].append((ib, float(uvb[k, 0]), float(uvb[k, 1])))
        # the seed observation is the exact projection too (identical to the pixel up to rounding)
        uva = project(cam_a, Ra, ta, X)[0]
        for k in range(len(tracks)):
            tracks[k][0] = (ia, float(uva[k, 0]), float(uva[k, 1]))
        xyz.append(X)
        obs.extend(tracks)
    return (np.concatenate(xyz) if xyz else np.zeros((0, 3))), obs
