"""``to-colmap``: features + matches files → a COLMAP database (pycolmap ``Database`` API).

Keypoints are shifted by +0.5 px: COLMAP puts the centre of the top-left pixel at
(0.5, 0.5), our files at (0, 0). One camera per image (SIMPLE_RADIAL, f = 1.2·max(W, H),
principal point at the image centre — COLMAP's own default guess) unless intrinsics are
given. Every pair becomes a ``matches`` row; pairs verified by ``match --verify`` also get a
``two_view_geometries`` row (inlier matches, UNCALIBRATED for fundamental, CALIBRATED for
essential), so ``colmap mapper`` can run without ``colmap matches_importer``. Descriptors
are not written (COLMAP only reads them for its own matching).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..errors import UserError
from . import h5files


def export_colmap(features, matches, database, intrinsics=None, overwrite=False) -> dict:
    """Write ``database`` (refused if it exists, unless ``overwrite``) → counts written."""
    import pycolmap

    database = Path(database)
    if database.exists():
        if not overwrite:
            raise UserError(f"{database} exists; pass --overwrite to replace it")
        database.unlink()
    database.parent.mkdir(parents=True, exist_ok=True)
    feats = h5files.read_features(features)
    mats = h5files.read_matches(matches)
    with h5files.open_h5(matches) as f:
        mv = str(f.attrs.get("version", ""))
    if mv and mv != feats["version"]:
        raise UserError(f"{matches} was made from features of {mv}, but {features} holds {feats['version']}")
    ids = {}
    n_kp = n_m = n_tv = 0
    db = pycolmap.Database.open(str(database))
    try:
        for name, g in feats["images"].items():
            w, h = (int(x) for x in g["image_size"])
            if intrinsics is not None:
                K = intrinsics(name)
                cam = pycolmap.Camera.create_from_model_name(0, "PINHOLE", float(K[0, 0]), w, h)
                cam.params = [K[0, 0], K[1, 1], K[0, 2] + 0.5, K[1, 2] + 0.5]
            else:
                cam = pycolmap.Camera.create_from_model_name(0, "SIMPLE_RADIAL", 1.2 * max(w, h), w, h)
            cid = db.write_camera(cam)
            iid = db.write_image(pycolmap.Image(name=name, camera_id=cid))
            kp = np.asarray(g["keypoints"], np.float32).reshape(-1, 2) + np.float32(0.5)
            db.write_keypoints(iid, kp)
            ids[name] = iid
            n_kp += len(kp)
        for (n0, n1), m in mats.items():
            if n0 not in ids or n1 not in ids:
                raise UserError(f"pair {n0} {n1} in {matches} names an image not in {features}")
            pm = h5files.matches_to_pairs(m["matches0"]).astype(np.uint32)
            db.write_matches(ids[n0], ids[n1], pm)
            n_m += 1
            if m.get("verify", "none") in ("fundamental", "essential"):
                tv = pycolmap.TwoViewGeometry()
                tv.inlier_matches = pm
                tv.config = (pycolmap.TwoViewGeometryConfiguration.CALIBRATED if m["verify"] == "essential"
                             else pycolmap.TwoViewGeometryConfiguration.UNCALIBRATED)
                db.write_two_view_geometry(ids[n0], ids[n1], tv)
                n_tv += 1
    finally:
        db.close()
    return {"images": len(ids), "keypoints": n_kp, "matched_pairs": n_m, "verified_pairs": n_tv}
