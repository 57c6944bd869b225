"""A patch source from unposed real images: random homographies give exact correspondences.

For each source image (a file, a frame of an animated GIF/TIFF, or a FITS frame) we make
``views`` versions: view 0 is the image itself, views 1.. are random homographies of it
(:func:`random_homography`: rotation, scale, shift and a perspective corner jitter) with a
random photometric change (:func:`photometric`: gain, gamma, blur, noise). Keypoints are
detected in every view exactly as the posed-scene builder does (SIFT or FAST, whole patch
inside, optional mask), each keypoint of view i is carried into view j by the known
homography, and the correspondence tests of :mod:`didymosnet.patches.correspond` follow:
inside view j's valid area, nearest keypoint within ``max_px``, bijective, scale ratio within
``scale_tol`` of the homography's local scale √|det J|, optional orientation check. Tracks,
the per-track scale check and the patch cut are those of :mod:`didymosnet.patches.build`, so
the output file has the same layout (:mod:`didymosnet.patches.storage`) and trains the same way.

What the file holds differently: one "scene" per source image (``attrs["scenes"]`` lists
``path`` or ``path#frame``), one image row per view (``images/R`` identity, ``center`` 0: there
is no 3-D pose, so ``data.max_perspective`` never removes a homographic pair), ``gsd`` = source
pixels per view pixel at the keypoint, and ``edges/perspective`` = 0.

A homography is a plane seen from two cameras: it carries no parallax, occlusion or change of
sun direction. Mix this source with rendered scenes (``data.train`` list with weights,
docs/training.md) rather than training on it alone.
"""

from __future__ import annotations

import os
import time
from pathlib import Path

import numpy as np

from ..errors import UserError
from .build import _map, patch_inside
from .correspond import REASONS, _assign_nearest, _nearest, _scale_and_angle
from .storage import PatchWriter
from .grouping import build_tracks, scale_check_tracks

VERSION = 1

default_conf = {
    "detector": "sift",  # "sift" (16η patches) or "fast" (ORB pyramid, 31η patches)
    "n_features": 2000,  # keypoints per view
    "contrast_threshold": 0.04,  # SIFT DoG contrast threshold
    "views": 6,  # views per source image: the image and views − 1 warps
    "max_rotation": 180.0,  # degrees, uniform in ±max_rotation
    "scale_range": [0.6, 1.6],  # log-uniform zoom of the warp
    "max_shift": 0.1,  # fraction of the image side, uniform in ±
    "perspective": 0.12,  # corner jitter, fraction of the image side, uniform in ±
    "min_overlap": 0.3,  # warp kept only if this fraction of the view shows the image
    "gain": [0.75, 1.3],  # photometric: multiplicative gain (uniform)
    "gamma": [0.7, 1.4],  # photometric: gamma (log-uniform)
    "blur_sigma": [0.0, 1.2],  # photometric: Gaussian blur σ, px (uniform; 0 = none)
    "noise_sigma": [0.0, 4.0],  # photometric: additive Gaussian noise σ, DN of 255 (uniform)
    "max_px": 3.0,  # correspondence tolerance, pixels
    "scale_tol": 0.25,  # relative scale tolerance (Brown et al. 2010)
    "angle_tol": None,  # degrees: orientation check (None = off)
    "patch_size": 32,
    "border": "replicate",
    "max_side": 1024,  # larger images are downscaled first (area) to this longest side
    "seed": 0,
}

_RANGE_KEYS = ("scale_range", "gain", "gamma", "blur_sigma", "noise_sigma")


def resolve_conf(conf: dict | None = None, **overrides) -> dict:
    """``default_conf`` updated with ``conf`` and keyword overrides; unknown keys and bad values raise."""
    out = dict(default_conf)
    for src in (conf or {}, overrides):
        for k, v in src.items():
            if k not in default_conf:
                raise UserError(f"unknown homographic-patch option {k!r}; known: {', '.join(default_conf)}")
            out[k] = v
    if out["detector"] not in ("sift", "fast"):
        raise UserError(f"detector must be 'sift' or 'fast', got {out['detector']!r}")
    if not (isinstance(out["views"], int) and out["views"] >= 2):
        raise UserError(f"views must be an integer ≥ 2, got {out['views']!r}")
    for k in _RANGE_KEYS:
        v = out[k]
        if not (isinstance(v, (list, tuple)) and len(v) == 2 and all(np.isfinite(x) and x >= 0 for x in v) and v[0] <= v[1]):
            raise UserError(f"{k} must be [low, high] with 0 ≤ low ≤ high, got {v!r}")
        out[k] = [float(v[0]), float(v[1])]
    if out["scale_range"][0] <= 0 or out["gamma"][0] <= 0 or out["gain"][0] <= 0:
        raise UserError("scale_range, gain and gamma must be positive")
    for k in ("max_rotation", "max_shift", "perspective", "max_px", "scale_tol"):
        if not (np.isfinite(out[k]) and out[k] >= 0):
            raise UserError(f"{k} must be ≥ 0, got {out[k]!r}")
    if not 0 < out["min_overlap"] <= 1:
        raise UserError(f"min_overlap must be in (0, 1], got {out['min_overlap']!r}")
    return out


# --------------------------------------------------------------------------- geometry
def random_homography(shape, rng: np.random.Generator, conf: dict, tries: int = 50) -> np.ndarray:
    """(3, 3) homography source → view (pixel centres at integers) for an image of ``shape`` (H, W).

    A similarity about the image centre (rotation ±``max_rotation``°, log-uniform zoom in
    ``scale_range``, shift ±``max_shift``·side) followed by a jitter of each corner by
    ±``perspective``·side; redrawn until at least ``min_overlap`` of the view shows the image.
    """
    import cv2

    H, W = shape
    side = float(max(H, W))
    c = np.array([(W - 1) / 2.0, (H - 1) / 2.0])
    corners = np.array([[0, 0], [W - 1, 0], [W - 1, H - 1], [0, H - 1]], np.float64)
    lo, hi = np.log(conf["scale_range"])
    for _ in range(tries):
        th = np.radians(rng.uniform(-conf["max_rotation"], conf["max_rotation"]))
        s = np.exp(rng.uniform(lo, hi))
        Rm = s * np.array([[np.cos(th), -np.sin(th)], [np.sin(th), np.cos(th)]])
        shift = rng.uniform(-conf["max_shift"], conf["max_shift"], 2) * side
        dst = (corners - c) @ Rm.T + c + shift
        dst += rng.uniform(-conf["perspective"], conf["perspective"], dst.shape) * side
        Hm = cv2.getPerspectiveTransform(corners.astype(np.float32), dst.astype(np.float32)).astype(np.float64)
        if overlap(Hm, shape) >= conf["min_overlap"]:
            return Hm
    raise UserError(f"no homography with overlap ≥ {conf['min_overlap']} in {tries} tries; lower min_overlap or the warp ranges")


def apply_h(Hm: np.ndarray, xy: np.ndarray) -> np.ndarray:
    """Points (N, 2) through homography (3, 3); NaN where they map to infinity."""
    xy = np.asarray(xy, np.float64).reshape(-1, 2)
    p = np.c_[xy, np.ones(len(xy))] @ Hm.T
    with np.errstate(divide="ignore", invalid="ignore"):
        out = p[:, :2] / p[:, 2:3]
    out[~(p[:, 2] > 1e-12)] = np.nan
    return out


def local_scale(Hm: np.ndarray, xy: np.ndarray) -> np.ndarray:
    """√|det J| of the homography at points (N, 2): the local zoom (view px per source px)."""
    xy = np.asarray(xy, np.float64).reshape(-1, 2)
    w = xy @ Hm[2, :2] + Hm[2, 2]
    # det of the Jacobian of a homography: det(H) / w³
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.sqrt(np.abs(np.linalg.det(Hm) / w**3))


def overlap(Hm: np.ndarray, shape, step: int = 8) -> float:
    """Fraction of a view of ``shape`` whose pixels map back inside the source image."""
    H, W = shape
    ys, xs = np.mgrid[0:H:step, 0:W:step]
    src = apply_h(np.linalg.inv(Hm), np.c_[xs.ravel(), ys.ravel()])
    ok = np.isfinite(src).all(1) & (src[:, 0] >= 0) & (src[:, 0] <= W - 1) & (src[:, 1] >= 0) & (src[:, 1] <= H - 1)
    return float(ok.mean())


def warp_view(img: np.ndarray, mask: np.ndarray, Hm: np.ndarray):
    """(view uint8 (H, W), valid bool (H, W)) of ``img`` warped by ``Hm``; anti-aliased where
    the warp shrinks (Gaussian pre-blur σ = 0.5·√(1/s² − 1) at the smallest local zoom s)."""
    import cv2

    H, W = img.shape
    corners = np.array([[0, 0], [W - 1, 0], [W - 1, H - 1], [0, H - 1]], np.float64)
    s = float(np.nanmin(local_scale(Hm, np.r_[corners, [[(W - 1) / 2, (H - 1) / 2]]])))
    src = img
    if s < 0.95:
        src = cv2.GaussianBlur(img, (0, 0), 0.5 * np.sqrt(1.0 / s**2 - 1.0))
    view = cv2.warpPerspective(src, Hm, (W, H), flags=cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT)
    valid = cv2.warpPerspective(mask.astype(np.uint8), Hm, (W, H), flags=cv2.INTER_NEAREST, borderMode=cv2.BORDER_CONSTANT) > 0
    valid = cv2.erode(valid.astype(np.uint8), np.ones((5, 5), np.uint8)) > 0  # no keypoints on the seam
    return view, valid


def photometric(img: np.ndarray, rng: np.random.Generator, conf: dict) -> np.ndarray:
    """Random gain, gamma, Gaussian blur and additive noise of a uint8 image (uint8 out)."""
    import cv2

    x = img.astype(np.float32) / 255.0
    g = np.exp(rng.uniform(*np.log(conf["gamma"])))
    x = np.power(np.clip(x, 0, 1), g) * rng.uniform(*conf["gain"])
    sig = rng.uniform(*conf["blur_sigma"])
    if sig > 0.2:
        x = cv2.GaussianBlur(x, (0, 0), sig)
    x = x * 255.0 + rng.normal(0.0, rng.uniform(*conf["noise_sigma"]), x.shape).astype(np.float32)
    return np.clip(x + 0.5, 0, 255).astype(np.uint8)


def predicted_angle_h(Hm: np.ndarray, xy: np.ndarray, angle: np.ndarray, step_px: float = 2.0) -> np.ndarray:
    """Orientation (radians, math convention) of keypoints (xy, angle) carried through ``Hm``."""
    ang = np.asarray(angle, np.float64)
    p0 = apply_h(Hm, xy)
    p1 = apply_h(Hm, np.asarray(xy, np.float64) + step_px * np.stack([np.cos(ang), -np.sin(ang)], 1))
    d = p1 - p0
    return np.arctan2(-d[:, 1], d[:, 0])


# --------------------------------------------------------------------------- one source image
def _views(img: np.ndarray, mask: np.ndarray, conf: dict, rng: np.random.Generator):
    """[(H source→view, view uint8, valid bool)] for view 0 (identity) and the warps."""
    import cv2

    out = [(np.eye(3), img, cv2.erode(mask.astype(np.uint8), np.ones((5, 5), np.uint8)) > 0)]
    for _ in range(conf["views"] - 1):
        Hm = random_homography(img.shape, rng, conf)
        v, valid = warp_view(img, mask, Hm)
        out.append((Hm, photometric(v, rng, conf), valid))
    return out


def _match(kp_a, kp_b, Hab, valid_b, conf):
    """Correspondences of keypoints a → b under homography ``Hab``: (ia, ib, residual px, counts)."""
    from scipy.spatial import cKDTree

    na = len(kp_a)
    reason = np.full(na, -1, np.int64)  # codes as REASONS; no_depth/occluded never occur here
    uv = apply_h(Hab, kp_a.xy)
    Hh, Ww = valid_b.shape
    fin = np.isfinite(uv).all(1)
    inside = fin & (uv[:, 0] >= -0.5) & (uv[:, 0] <= Ww - 0.5) & (uv[:, 1] >= -0.5) & (uv[:, 1] <= Hh - 0.5)
    reason[~inside] = 1
    c = np.clip(np.rint(np.nan_to_num(uv[:, 0])).astype(np.int64), 0, Ww - 1)
    r = np.clip(np.rint(np.nan_to_num(uv[:, 1])).astype(np.int64), 0, Hh - 1)
    reason[(reason < 0) & ~valid_b[r, c]] = 2
    cand = np.flatnonzero(reason < 0)
    ib_of = np.full(na, -1, np.int64)
    pred = predicted_angle_h(Hab, kp_a.xy, kp_a.angle) if na else np.zeros(0)
    _assign_nearest(reason, cand, ib_of, kp_b.xy, kp_b.angle, uv, pred, conf["max_px"])
    cand = np.flatnonzero(reason < 0)
    if len(cand):
        Hba = np.linalg.inv(Hab)
        uvb = apply_h(Hba, kp_b.xy)
        ok = np.isfinite(uvb).all(1)
        back = np.full(len(kp_b), -1, np.int64)
        if ok.any():
            pb = predicted_angle_h(Hba, kp_b.xy[ok], kp_b.angle[ok])
            back[ok] = _nearest(cKDTree(kp_a.xy), kp_a.angle, uvb[ok], pb, conf["max_px"])
        reason[cand[back[ib_of[cand]] != cand]] = 5
    keep = _scale_and_angle(
        reason,
        ib_of,
        lambda c: local_scale(Hab, kp_a.xy[c]),  # expected eta_b / eta_a
        kp_a.scale,
        kp_b.scale,
        kp_b.angle,
        pred,
        conf["scale_tol"],
        conf["angle_tol"],
    )
    counts = np.array([np.sum(reason == k) for k in range(len(REASONS))], np.int64)
    res = np.linalg.norm(uv[keep] - kp_b.xy[ib_of[keep]], axis=1).astype(np.float32)
    return keep, ib_of[keep], res, counts


def source_patches(img: np.ndarray, mask: np.ndarray | None, conf: dict, rng: np.random.Generator) -> dict:
    """Tracks and patches of one source image (uint8 H×W; ``mask`` nonzero = use, or None).

    Returns a dict of per-patch arrays (``patches`` (N, S, S) uint8, ``track`` (N,) 0..T−1,
    ``view``, ``xy``, ``scale``, ``angle``, ``gsd``), edges (``a``, ``b`` rows, ``residual``),
    ``counts`` (keypoint fate per :data:`REASONS`, summed over ordered pairs) and sizes."""
    import cv2

    from ..features.cut import cut_keypoints
    from ..features.detect import detect

    cv2.setNumThreads(1)
    m = np.ones(img.shape, bool) if mask is None else np.asarray(mask) != 0
    views = _views(img, m, conf, rng)
    kw = {"contrastThreshold": conf["contrast_threshold"]} if conf["detector"] == "sift" else {}
    kps, gsd = [], []
    for Hm, v, valid in views:
        kp = detect(v, conf["detector"], conf["n_features"], mask=valid.astype(np.uint8), **kw)
        if len(kp):
            kp = kp.select(patch_inside(kp, v.shape))
        kps.append(kp)
        # source px per view px: 1 / local zoom of source → view at the keypoint's source position
        src_xy = apply_h(np.linalg.inv(Hm), kp.xy) if len(kp) else np.zeros((0, 2))
        gsd.append(1.0 / local_scale(Hm, src_xy) if len(kp) else np.zeros(0))
    V = len(views)
    sizes = np.array([len(k) for k in kps], np.int64)
    offset = np.r_[0, np.cumsum(sizes)]
    node_view = np.repeat(np.arange(V), sizes)
    ea, eb, eres = [], [], []
    counts = np.zeros(len(REASONS), np.int64)
    for i in range(V):
        for j in range(i + 1, V):
            Hij = views[j][0] @ np.linalg.inv(views[i][0])
            ia, ib, res, c = _match(kps[i], kps[j], Hij, views[j][2], conf)
            counts += c
            ea.append(offset[i] + ia)
            eb.append(offset[j] + ib)
            eres.append(res)
    ea, eb, eres = np.concatenate(ea), np.concatenate(eb), np.concatenate(eres)
    node_xy = np.concatenate([k.xy for k in kps]) if V else np.zeros((0, 2))
    nodes, tid, tstats = build_tracks(node_view, ea, eb, node_xy)
    v_of = node_view[nodes]
    k_of = nodes - offset[v_of]
    scale = np.array([kps[v].scale[k] for v, k in zip(v_of, k_of)], np.float64)
    g = np.array([gsd[v][k] for v, k in zip(v_of, k_of)], np.float64)
    keep, _ = scale_check_tracks(tid, scale, g, conf["scale_tol"], rng)
    nodes, tid, v_of, k_of = nodes[keep], tid[keep], v_of[keep], k_of[keep]
    _, tid = np.unique(tid, return_inverse=True)
    order = np.lexsort((k_of, v_of))  # rows grouped by view
    nodes, tid, v_of, k_of = nodes[order], tid[order], v_of[order], k_of[order]
    S = conf["patch_size"]
    patches = np.zeros((len(nodes), S, S), np.uint8)
    for v in range(V):
        sel = np.flatnonzero(v_of == v)
        if len(sel):
            patches[sel] = cut_keypoints(views[v][1], kps[v].select(k_of[sel]), out=S, border=conf["border"])
    row = np.full(int(offset[-1]), -1, np.int64)
    row[nodes] = np.arange(len(nodes))
    ra, rb = row[ea], row[eb]
    ok = (ra >= 0) & (rb >= 0)
    cat = lambda f: (
        np.concatenate([getattr(kps[v], f)[k_of[v_of == v]] for v in range(V)])
        if len(nodes)
        else np.zeros((0, 2) if f == "xy" else 0, np.float32)
    )
    return {
        "patches": patches,
        "track": tid.astype(np.int64),
        "view": v_of.astype(np.int32),
        "xy": cat("xy"),
        "scale": cat("scale"),
        "angle": cat("angle"),
        "gsd": np.concatenate([gsd[v][k_of[v_of == v]] for v in range(V)]) if len(nodes) else np.zeros(0),
        "a": ra[ok],
        "b": rb[ok],
        "residual": eres[ok],
        "counts": counts,
        "keypoints": int(sizes.sum()),
        "conflict_patches": tstats["conflict_patches"],
        "scale_rejected": int((~keep).sum()),
    }


# --------------------------------------------------------------------------- sources and the build
def load_sources(inputs, frames: str | None = None, max_side: int = 1024) -> list[tuple[str, np.ndarray]]:
    """[(name, uint8 image)] from files, folders, globs or ``.txt`` lists (:func:`list_images`).

    Animated GIF/TIFF files give one source per frame, named ``path#k``; ``frames`` ("A-B" or
    "A,B,C", 0-based, inclusive) keeps only those frames of every multi-frame file. FITS and
    16-bit images are stretched to 8 bits as ``extract`` does; larger images are downscaled to
    ``max_side``."""
    import cv2

    from ..features.io import list_images, read_frames, read_gray

    keep = parse_frames(frames)
    out = []
    for p in list_images(inputs):
        if p.suffix.lower() in (".gif", ".tif", ".tiff"):
            fr = read_frames(p)
            idx = [k for k in range(len(fr)) if keep is None or k in keep]
            if not idx:
                raise UserError(f"{p}: none of its {len(fr)} frames is in --frames {frames}")
            items = [(f"{p}#{k}", fr[k]) for k in idx] if len(fr) > 1 else [(str(p), fr[0])]
        else:
            items = [(str(p), read_gray(p))]
        for name, img in items:
            s = max(img.shape) / float(max_side)
            if s > 1:
                img = cv2.resize(img, (round(img.shape[1] / s), round(img.shape[0] / s)), interpolation=cv2.INTER_AREA)
            out.append((name, img))
    return out


def parse_frames(spec: str | None) -> set[int] | None:
    """ "A-B" / "A,B,C" / "A-B,C" → set of frame indices; None → all."""
    if spec is None or spec == "":
        return None
    out: set[int] = set()
    try:
        for part in str(spec).split(","):
            if "-" in part:
                a, b = part.split("-", 1)
                lo, hi = int(a), int(b)
                if lo < 0 or hi < lo:
                    raise ValueError
                out.update(range(lo, hi + 1))
            else:
                k = int(part)
                if k < 0:
                    raise ValueError
                out.add(k)
    except ValueError:
        raise UserError(f"frames must look like 0-17 or 0,2,4 (0-based, non-negative), got {spec!r}") from None
    return out


def _source_worker(k):
    name, img = _G_SRC["sources"][k]
    conf = _G_SRC["conf"]
    mask = _G_SRC["mask_fn"](img.shape) if _G_SRC["mask_fn"] else None
    return k, source_patches(img, mask, conf, np.random.default_rng([conf["seed"], k]))


_G_SRC: dict = {}


def make_homographic_patches(
    inputs,
    out,
    conf: dict | None = None,
    frames: str | None = None,
    mask: str | None = None,
    body: str = "real",
    overwrite: bool = False,
    workers: int = 2,
    progress: bool = True,
    log=print,
) -> dict:
    """Build a patch file ``out`` from unposed real images (module docstring); returns the stats.

    ``mask``: None, "tag" (the TAGSAM arm of the OSIRIS-REx SamCam frames) or a mask image
    (nonzero = use) applied to every source. ``body``: recorded in ``attrs["bodies"]``.
    The result does not depend on ``workers``."""
    import h5py

    from ..outputs import check_output
    from ..features.masks import load_mask

    t0 = time.monotonic()
    conf = resolve_conf(conf)
    out = Path(out)
    check_output(out, overwrite)
    sources = load_sources(inputs, frames, conf["max_side"])
    mask_fn = None
    if mask not in (None, "none"):
        load_mask(mask, sources[0][1].shape)  # fail early on a bad mask
        mask_fn = lambda shape: load_mask(mask, shape)
    _G_SRC.clear()
    _G_SRC.update(sources=sources, conf=conf, mask_fn=mask_fn)
    try:
        results = dict(_map(_source_worker, list(range(len(sources))), workers, "homographic", progress))
    finally:
        _G_SRC.clear()
    partial = out.with_name(out.name + ".partial")
    partial.unlink(missing_ok=True)
    counts = np.zeros(len(REASONS), np.int64)
    per_source = []
    try:
        with h5py.File(partial, "w") as f:
            w = PatchWriter(f, create=True, out=conf["patch_size"])
            n_tracks = 0
            for k, (name, img) in enumerate(sources):
                r = results[k]
                V = conf["views"]
                first_img = w.add_images(
                    k,
                    np.arange(V),
                    np.repeat(np.eye(3)[None], V, 0),
                    np.zeros((V, 3)),
                    [f"{Path(name).name}@v{v}" for v in range(V)],
                )
                first = w.add_patches(
                    r["patches"],
                    track=r["track"] + n_tracks,
                    image_index=first_img + r["view"],
                    scene=np.full(len(r["track"]), k),
                    image_id=r["view"],
                    xy=r["xy"],
                    scale=r["scale"],
                    angle=r["angle"],
                    gsd=r["gsd"],
                )
                w.add_edges(
                    a=r["a"] + first, b=r["b"] + first, residual=r["residual"], perspective=np.zeros(len(r["a"]), np.float32)
                )
                nt = int(r["track"].max() + 1) if len(r["track"]) else 0
                n_tracks += nt
                counts += r["counts"]
                per_source.append(
                    {
                        "source": name,
                        "keypoints": r["keypoints"],
                        "tracks": nt,
                        "patches": int(len(r["track"])),
                        "correspondences": int(len(r["a"])),
                    }
                )
            res = f["edges/residual"][:]
            seconds = time.monotonic() - t0
            total = {
                "sources": len(sources),
                "views": conf["views"],
                "images": len(sources) * conf["views"],
                "detected": int(sum(s["keypoints"] for s in per_source)),
                "keypoints": int(sum(s["keypoints"] for s in per_source)),
                "pairs": len(sources) * conf["views"] * (conf["views"] - 1) // 2,
                "pairs_skipped": 0,
                "reasons": {n: int(c) for n, c in zip(REASONS, counts)},
                "track_conflict_patches": int(sum(results[k]["conflict_patches"] for k in results)),
                "track_duplicates": 0,
                "scale_mismatch_track": int(sum(results[k]["scale_rejected"] for k in results)),
                "tracks": n_tracks,
                "patches": w.n_patches,
                "correspondences": int(len(res)),
                "residual_px_median": float(np.median(res)) if len(res) else None,
                "seconds": round(seconds, 2),
                "patches_per_second": round(w.n_patches / seconds, 1) if seconds > 0 else None,
            }
            w.finish(
                source="homographic",
                builder_version=VERSION,
                detector=conf["detector"],
                conf=conf,
                scenes=[n for n, _ in sources],
                bodies=[body] * len(sources),
                scene_stats=per_source,
                n_edges=int(len(res)),
                track_offset=n_tracks,
                stats=total,
                seconds=seconds,
            )
        os.replace(partial, out)
    except BaseException:
        partial.unlink(missing_ok=True)
        raise
    total["per_source"] = per_source
    return total
