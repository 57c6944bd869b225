"""A patch source from a real image sequence through SfM: the tracks of COLMAP's 3-D points.

The UBC / Brown recipe (Winder & Brown 2007; Brown, Hua & Winder 2011): reconstruct the sequence,
keep the 3-D points that are well constrained, and cut every observation of a point as one patch of
its track. Here: ``extract`` (any feature of :mod:`didymosnet.extractors`; default ``sift``) on the
frames, exhaustive ``match`` with F-RANSAC verification, ``to-colmap``, then
``pycolmap.incremental_mapping`` (seed 0, one thread: the same model on every run). Of the largest
model we keep the points with at least ``min_track`` observations and a mean reprojection error of
at most ``max_error`` px, and of their observations those within 2 × ``max_error``, one per frame;
each observation's keypoint (position, scale and orientation as detected) is cut as a 32×32 patch
(16η for DoG keypoints, 31η for FAST), and a per-track scale check against the model's depth
(GSD = range / focal) drops the observations whose detected scale disagrees.

It lives in ``tools`` (not ``patches``) because it runs the user tools (extract, match, to-colmap).
What the file holds (same layout as :mod:`didymosnet.patches.build`, :mod:`didymosnet.patches.storage`): one scene (the sequence),
one image row per registered frame with its pose (``R`` world→camera, ``center``), one track per
3-D point, edges = every pair of a track's observations with ``residual`` = the larger of the two
reprojection errors (px) and ``perspective`` = the angle between the two viewing rays (degrees),
so ``data.max_perspective`` applies. ``gsd`` = range / focal (model units per pixel).

Bias: a track exists only where the SfM feature matched, so these patches favour what that
feature already matches (measure it: ``benchmarks/sfm_bias.py``). Never cut frames you evaluate on.
"""

from __future__ import annotations

import os
import tempfile
import time
from pathlib import Path

import numpy as np

from ..defaults import MAX_SIDE
from ..errors import UserError, optional_import
from ..patches.grouping import scale_check_tracks
from ..patches.storage import PatchWriter

VERSION = 1

default_conf = {
    "feature": "sift",  # extractor of the SfM (didymosnet.extractors); its detector cuts the patches
    "n_features": 2000,  # keypoints per frame
    "min_track": 3,  # observations per kept 3-D point
    "max_error": 1.0,  # mean reprojection error of a kept point, px
    "ransac_px": 5.0,  # F-RANSAC threshold of the pair verification, px
    "scale_tol": 0.25,  # per-track scale check against range / focal (as the posed-scene builder)
    "patch_size": 32,
    "border": "replicate",
    "max_side": MAX_SIDE,  # px: larger frames are downscaled (as extract does)
    "seed": 0,
}


def resolve_conf(conf: dict | None = None, **overrides) -> dict:
    c = dict(default_conf)
    for k, v in {**(conf or {}), **overrides}.items():
        if k not in c:
            raise UserError(f"unknown SfM patch option {k!r}; valid: {', '.join(c)}")
        c[k] = v
    if int(c["min_track"]) < 2:
        raise UserError(f"min_track must be at least 2, got {c['min_track']}")
    if float(c["max_error"]) <= 0:
        raise UserError(f"max_error must be > 0 px, got {c['max_error']}")
    return c


def _detector_of(feature: str) -> str:
    """The patch geometry of a feature's keypoints: FAST-family (31η) or DoG (16η)."""
    from ..extractors.patchnet import DETECTORS

    head = feature.split("+", 1)[0]
    return "fast" if head == "orb" else DETECTORS[head][0] if head in DETECTORS else "sift"


def _pose(image):
    cfw = image.cam_from_world() if callable(image.cam_from_world) else image.cam_from_world
    return np.asarray(cfw.rotation.matrix(), np.float64), np.asarray(image.projection_center(), np.float64)


def incremental_map(db: Path, frames_dir: Path, sparse: Path, seed: int) -> dict:
    """pycolmap's incremental mapping of COLMAP database ``db`` into ``sparse`` with its default options,
    one thread and random seed ``seed`` (so reruns give the same models). Returns {index: Reconstruction}."""
    pycolmap = optional_import("pycolmap", "make-patches --sfm")
    sparse.mkdir(parents=True, exist_ok=True)
    pycolmap.logging.minloglevel = 2
    pycolmap.set_random_seed(seed)
    opts = pycolmap.IncrementalPipelineOptions()
    opts.num_threads = 1
    opts.random_seed = seed
    return pycolmap.incremental_mapping(str(db), str(frames_dir), str(sparse), options=opts)


def reconstruct(frames_dir: Path, work: Path, conf: dict, mask=None, weights=None):
    """extract → match → to-colmap → incremental mapping in ``work`` (also ``benchmarks/tag_colmap.py``).

    Returns (the model with the most registered frames or None, the features file as
    ``read_features`` gives it plus ``angles``, stats: pairs, mean putative and inlier matches per
    pair, number of models)."""
    optional_import("pycolmap", "make-patches --sfm")  # fail before the extraction, not after it
    from ..features.h5files import open_h5, read_features, read_matches
    from .colmap_export import export_colmap
    from .extract import extract_features
    from .matching import match_features

    feats, mats, db = work / "features.h5", work / "matches.h5", work / "database.db"
    extract_features(
        [frames_dir],
        feats,
        feature=conf["feature"],
        n_features=conf["n_features"],
        weights=weights,
        overwrite=True,
        progress=False,
        mask=mask,
        max_side=conf["max_side"],
        log=lambda m: None,
    )
    match_features(
        feats,
        mats,
        exhaustive=True,
        verify_method="fundamental",
        ransac_px=conf["ransac_px"],
        overwrite=True,
        progress=False,
        log=lambda m: None,
    )
    export_colmap(feats, mats, db, overwrite=True)
    m = read_matches(mats)
    recs = incremental_map(db, frames_dir, work / "sparse", int(conf["seed"]))
    best = max(recs.values(), key=lambda r: r.num_reg_images(), default=None)
    fd = read_features(feats)
    with open_h5(feats) as f:  # orientations (not in read_features' validated set)
        for n, g in fd["images"].items():
            g["angles"] = (
                np.asarray(f[n]["angles"][()], np.float32) if "angles" in f[n] else np.zeros(len(g["scales"]), np.float32)
            )
    put = [int(v.get("n_putative", 0)) for v in m.values()]
    inl = [max(int(v.get("n_inliers", 0)), 0) for v in m.values()]
    stats = {
        "pairs": len(m),
        "mean_putative": float(np.mean(put)) if put else 0.0,
        "mean_inliers": float(np.mean(inl)) if inl else 0.0,
        "n_models": len(recs),
    }
    return best, fd, stats


def make_sfm_patches(
    inputs,
    out,
    conf: dict | None = None,
    frames: str | None = None,
    mask: str | None = None,
    body: str = "real",
    weights=None,
    overwrite: bool = False,
    progress: bool = True,
    log=print,
) -> dict:
    """Build the patch file ``out`` from the SfM tracks of a real sequence (module docstring).

    ``inputs``: images, folders, globs, ``.txt`` lists or an animated GIF (``frames`` "A-B" keeps
    those frames); ``mask``: None, "tag" or a mask image, applied to extraction. Returns the stats.
    """
    import cv2
    import h5py

    from ..features.cut import cut_keypoints
    from ..features.detect import Keypoints
    from ..outputs import check_output
    from ..patches.homographic import load_sources

    t0 = time.monotonic()
    conf = resolve_conf(conf)
    out = Path(out)
    check_output(out, overwrite)
    sources = load_sources(inputs, frames, conf["max_side"])
    if len(sources) < 3:
        raise UserError(f"SfM patches need at least 3 frames, got {len(sources)}")
    detector = _detector_of(conf["feature"])
    with tempfile.TemporaryDirectory() as td:
        work = Path(td)
        fdir = work / "frames"
        fdir.mkdir()
        names = {}
        for k, (name, img) in enumerate(sources):
            fn = f"{k:04d}.png"
            cv2.imwrite(str(fdir / fn), img)
            names[fn] = (name, img)
        log(f"make-patches --sfm: {len(sources)} frames, SfM with {conf['feature']} ...")
        model, feats, mstats = reconstruct(fdir, work, conf, mask=mask, weights=weights)
    if model is None or model.num_reg_images() < 2:
        raise UserError(f"SfM with {conf['feature']} registered fewer than 2 of {len(sources)} frames: no tracks")
    reg = sorted(model.images.values(), key=lambda im: im.name)
    row_of = {im.image_id: r for r, im in enumerate(reg)}
    poses = {im.image_id: _pose(im) for im in reg}
    focal = {im.image_id: float(im.camera.mean_focal_length()) for im in reg}
    # kept 3-D points and their observations
    obs_img, obs_kp, obs_track, obs_err, obs_ray, obs_gsd = [], [], [], [], [], []
    n_points = n_kept = 0
    for t_id, (pid, p) in enumerate(sorted(model.points3D.items())):
        n_points += 1
        el = list(p.track.elements)
        if len(el) < conf["min_track"] or float(p.error) > conf["max_error"]:
            continue
        X = np.asarray(p.xyz, np.float64)
        for e in el:
            im = model.images[e.image_id]
            R, C = poses[e.image_id]
            uv = np.asarray(im.points2D[e.point2D_idx].xy, np.float64)
            proj = im.project_point(X)
            err = float(np.linalg.norm(np.asarray(proj) - uv)) if proj is not None else np.inf
            if err > 2.0 * conf["max_error"]:  # an outlying observation of a good point
                continue
            ray = X - C
            rng_ = float(np.linalg.norm(ray))
            obs_img.append(e.image_id)
            obs_kp.append(int(e.point2D_idx))
            obs_track.append(n_kept)
            obs_err.append(err)
            obs_ray.append(ray / rng_)
            obs_gsd.append(rng_ / focal[e.image_id])
        n_kept += 1
    if not n_kept:
        raise UserError(f"no 3-D point has {conf['min_track']}+ observations within {conf['max_error']} px")
    obs_img, obs_kp, obs_track = np.array(obs_img), np.array(obs_kp), np.array(obs_track)
    obs_err, obs_ray, obs_gsd = np.array(obs_err), np.stack(obs_ray), np.array(obs_gsd)
    fn_of = {im.image_id: im.name for im in reg}
    scale = np.array([feats["images"][fn_of[i]]["scales"][k] for i, k in zip(obs_img, obs_kp)], np.float64)
    keep, _ = scale_check_tracks(obs_track, scale, obs_gsd, conf["scale_tol"], np.random.default_rng(conf["seed"]))
    # one observation per frame and track (a point can hold two keypoints of one frame: SIFT's
    # duplicate keypoints with a second orientation)
    first = np.zeros(len(obs_track), bool)
    first[np.unique(np.stack([obs_track, obs_img], 1), axis=0, return_index=True)[1]] = True
    keep &= first
    # a track needs 2+ observations after the scale check
    cnt = np.bincount(obs_track[keep], minlength=n_kept)
    keep &= cnt[obs_track] >= 2
    sel = np.flatnonzero(keep)
    _, tid = np.unique(obs_track[sel], return_inverse=True)
    order = np.lexsort((obs_kp[sel], np.array([row_of[i] for i in obs_img[sel]])))
    sel, tid = sel[order], tid[order]
    S = conf["patch_size"]
    patches = np.zeros((len(sel), S, S), np.uint8)
    xy = np.zeros((len(sel), 2), np.float32)
    ang = np.zeros(len(sel), np.float32)
    for iid in np.unique(obs_img[sel]):
        rows = np.flatnonzero(obs_img[sel] == iid)
        g = feats["images"][fn_of[iid]]
        k = obs_kp[sel][rows]
        kp = Keypoints(g["keypoints"][k], g["scales"][k], g["angles"][k], g["scores"][k], np.zeros(len(k), np.int32), detector)
        img = names[fn_of[iid]][1]
        patches[rows] = cut_keypoints(img, kp, out=S, border=conf["border"])
        xy[rows], ang[rows] = kp.xy, kp.angle
    # edges: every pair of a track's observations
    ea, eb = [], []
    for t in range(int(tid.max()) + 1 if len(tid) else 0):
        r = np.flatnonzero(tid == t)
        ia, ib = np.triu_indices(len(r), 1)
        ea.append(r[ia])
        eb.append(r[ib])
    ea = np.concatenate(ea) if ea else np.zeros(0, np.int64)
    eb = np.concatenate(eb) if eb else np.zeros(0, np.int64)
    err, ray = obs_err[sel], obs_ray[sel]
    resid = np.maximum(err[ea], err[eb]).astype(np.float32)
    persp = np.degrees(np.arccos(np.clip(np.einsum("ij,ij->i", ray[ea], ray[eb]), -1, 1))).astype(np.float32)
    partial = out.with_name(out.name + ".partial")
    partial.unlink(missing_ok=True)
    try:
        with h5py.File(partial, "w") as f:
            w = PatchWriter(f, create=True, out=S)
            first_img = w.add_images(
                0,
                np.arange(len(reg)),
                np.stack([poses[im.image_id][0] for im in reg]),
                np.stack([poses[im.image_id][1] for im in reg]),
                [names[im.name][0] for im in reg],
            )
            img_rows = np.array([row_of[i] for i in obs_img[sel]], np.int64)
            first = w.add_patches(
                patches,
                track=tid.astype(np.int64),
                image_index=first_img + img_rows,
                scene=np.zeros(len(sel), np.int64),
                image_id=img_rows,
                xy=xy,
                scale=scale[sel].astype(np.float32),
                angle=ang,
                gsd=obs_gsd[sel],
            )
            w.add_edges(a=ea + first, b=eb + first, residual=resid, perspective=persp)
            seconds = time.monotonic() - t0
            total = {
                "frames": len(sources),
                "registered": int(model.num_reg_images()),
                "points3D": n_points,
                "points_kept": n_kept,
                "tracks": int(tid.max() + 1) if len(tid) else 0,
                "patches": w.n_patches,
                "correspondences": int(len(ea)),
                "rejected_observations": int((~keep).sum()),
                "mean_track_length": round(w.n_patches / max(int(tid.max() + 1) if len(tid) else 1, 1), 2),
                "reprojection_px_median": float(np.median(err)) if len(err) else None,
                "perspective_deg_median": float(np.median(persp)) if len(persp) else None,
                "sfm_pairs": mstats["pairs"],
                "sfm_mean_inliers": round(mstats["mean_inliers"], 1),
                "seconds": round(seconds, 2),
            }
            w.finish(
                source="sfm",
                builder_version=VERSION,
                detector=detector,
                conf=conf,
                scenes=[f"sfm:{inputs if isinstance(inputs, str) else list(map(str, inputs))}#{frames or 'all'}"],
                bodies=[body],
                scene_stats=[total],
                n_edges=int(len(ea)),
                track_offset=total["tracks"],
                stats=total,
                seconds=seconds,
            )
        os.replace(partial, out)
    except BaseException:
        partial.unlink(missing_ok=True)
        raise
    return total
