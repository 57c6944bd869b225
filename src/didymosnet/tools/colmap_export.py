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
from ..features import h5files


def export_colmap(features, matches, database, intrinsics=None, overwrite=False) -> dict:
    """Write ``database`` (refused if it exists, unless ``overwrite``) → counts written.

    The database is built under a temporary name and renamed over ``database`` only when
    complete (:func:`didymosnet.outputs.atomic_output`): a bad input or camera leaves an
    existing database as it was."""
    from ..outputs import atomic_output, check_not_input, check_output

    database = Path(database)
    check_not_input((database,), (features, matches))
    check_output(database, overwrite)  # also: its folder accepts a new file
    with atomic_output(database, overwrite=overwrite, checked=True) as tmp:
        return _export(features, matches, tmp, intrinsics)


def _export(features, matches, database: Path, intrinsics) -> dict:
    from ..errors import optional_import

    pycolmap = optional_import("pycolmap", "to-colmap")
    feats = h5files.read_features(features)
    if not feats["feature"] or not feats["images"]:
        raise UserError(f"{features} holds no image features (not a file written by `didymosnet extract`)")
    with h5files.open_h5(matches) as f:
        mv = h5files.get_text(f, "version", matches, "")
        is_matches = "features_file" in f.attrs
    if not is_matches:
        raise UserError(f"{matches} is not a matches file (written by `didymosnet match`)")
    mats = h5files.read_matches(matches)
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
            n0_kp = len(feats["images"][n0]["keypoints"])
            n1_kp = len(feats["images"][n1]["keypoints"])
            if len(m["matches0"]) != n0_kp or (len(m["matches0"]) and m["matches0"].max() >= n1_kp):
                raise UserError(
                    f"pair {n0} {n1} in {matches} does not fit the keypoints of {features} (matched with another features file?)"
                )
            pm = h5files.matches_to_pairs(m["matches0"]).astype(np.uint32)
            db.write_matches(ids[n0], ids[n1], pm)
            n_m += 1
            if m.get("verify", "none") in ("fundamental", "essential"):
                tv = pycolmap.TwoViewGeometry()
                tv.inlier_matches = pm
                tv.config = (
                    pycolmap.TwoViewGeometryConfiguration.CALIBRATED
                    if m["verify"] == "essential"
                    else pycolmap.TwoViewGeometryConfiguration.UNCALIBRATED
                )
                db.write_two_view_geometry(ids[n0], ids[n1], tv)
                n_tv += 1
    finally:
        db.close()
    return {"images": len(ids), "keypoints": n_kp, "matched_pairs": n_m, "verified_pairs": n_tv}
