"""Stereo matching benchmark, the AstroVision protocol (paper, "Stereo Matching", Table 2, Figs. 3–4).

Two passes, as glue-factory does:

1. **export** (:func:`export_features`): per (scene, feature, n) detect ≤ n keypoints in every
   image used by a pair and describe them; stored in ``<out>/cache/<scene>-<fingerprint>/<feature>-n<n>.h5``
   (``SceneData.cache_key``: same-named scenes of other folders get their own files)
   in the layout of ``extract`` (:mod:`didymosnet.features.h5files`: one group per image name,
   descriptors (D, N) as hloc, plus ``angles`` and ``octaves``) with a ``config_hash``
   attribute over the extractor name, its resolved options, its version string (weights
   checksum), n and the cache layout. A different hash invalidates the file.
2. **score** (:func:`score_pair`): per image pair (A, B), mutual-NN matching (L2 for float,
   Hamming for binary descriptors), ground truth, metrics and relative pose.

Pairs (:func:`sample_pairs`): unordered pairs whose perspective change, the rotation angle of
R_B R_Aᵀ, is ≤ ``max_perspective`` (60°, Driver et al. 2022) and whose covisible fraction
(:func:`overlap`) is ≥ ``min_overlap``; a seeded random subset of ``max_pairs``.

Ground truth (:func:`didymosnet.patches.correspond.correspond_pair`, reused): keypoint i of A has
a GT match j in B when A's range at i is valid (and i is inside A's mask), its projection into
B is inside B's frame and mask and not occluded (range test, 1 % relative), the nearest B
keypoint j lies within ``max_px`` = 3 px and the relation is mutual (j's projection into A is
nearest to i). The SIFT scale test used for patch datasets is switched off (``scale_tol=∞``):
the benchmark scores positions only. GT matches are one-to-one.

Definitions per pair, A → B (N_A = number of keypoints of A, "features"):

* putative matches: the mutual-NN matches (i, j);
* correct match: a putative match (i, j) that is a GT match;
* correct non-match: a keypoint of A that has no putative match and no GT match;
* precision = correct / putative (0 when there are no putative matches);
* recall = correct / GT matches (pair left out of the mean when it has no GT match);
* accuracy = (correct matches + correct non-matches) / N_A.

Table values are means over pairs, in percent; "matches" is the mean number of putative
matches. Pose (:func:`didymosnet.features.geometry.estimate_pose`): essential matrix by OpenCV RANSAC on the putative
matches (points normalised by each image's K, threshold ``ransac_px`` / mean focal, confidence
0.99999, at most ``ransac_iters`` = 1000 iterations, OpenCV's default), ``cv2.recoverPose`` on each
returned solution, the one with most cheirality inliers kept; error (:func:`~didymosnet.features.geometry.pose_error`) =
max(rotation angle of R_estᵀ R_gt, angle between the unit translations), degrees, the
translation angle taken sign-free (min(e, 180° − e), SuperGlue convention: an essential matrix
fixes t only up to sign). Fewer than 5 matches or a RANSAC failure count as 180°. AUC at
5/10/20° by :func:`didymosnet.metrics.pose_auc`.
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from ..features.geometry import relative_pose, relative_pose_error
from ..metrics import pose_auc
from ..scenes.views import SceneData, visible
from ..errors import UserError
from ..features import h5files
from .conf import StereoConf

CACHE_LAYOUT = 2  # 2: the features-h5 layout of `extract` (features.h5files), descriptors (D, N)
FEATURE_KEYS = ("keypoints", "descriptors", "scales", "scores", "angles", "octaves")
AUC_THRESHOLDS = (5.0, 10.0, 20.0)


@dataclass
class PairMatches:
    """One feature's matches on one pair: keypoints (N, 2) OpenCV pixels of images ``ids``,
    mutual-NN ``matches`` (M, 2), ``correct`` (M,) bool by ground truth, ``gt`` GT matches, pose error °."""

    feature: str
    binary: bool
    ids: tuple
    kp_a: np.ndarray
    kp_b: np.ndarray
    matches: np.ndarray
    correct: np.ndarray
    gt: int
    pose_error: float


@dataclass
class ShownPair:
    """The pair a figure shows: scene key and folder, image names and ids, and one row per feature."""

    scene: str
    scene_dir: str
    names: tuple
    ids: tuple
    binary: bool
    rows: list


# ----------------------------------------------------------------------------- metrics


def match_metrics(matches: np.ndarray, gt_ia: np.ndarray, gt_ib: np.ndarray, n_features: int) -> dict:
    """Precision / recall / accuracy (fractions) of putative ``matches`` (M, 2) (index into A, B)
    against one-to-one GT matches ``gt_ia[k] ↔ gt_ib[k]``; ``n_features`` = keypoints of A.

    Returns ``{"putative", "correct", "gt", "correct_nonmatches", "precision", "recall",
    "accuracy", "correct_mask" (M,) bool}`` (module docstring for the definitions).
    """
    matches = np.asarray(matches, np.int64).reshape(-1, 2)
    gt_of = np.full(n_features, -1, np.int64)
    gt_of[np.asarray(gt_ia, np.int64)] = np.asarray(gt_ib, np.int64)
    correct = gt_of[matches[:, 0]] == matches[:, 1] if len(matches) else np.zeros(0, bool)
    matched = np.zeros(n_features, bool)
    matched[matches[:, 0]] = True
    nonmatch_ok = int(np.sum(~matched & (gt_of < 0)))
    nc, npu, ngt = int(correct.sum()), len(matches), len(gt_ia)
    return {
        "putative": npu,
        "correct": nc,
        "gt": ngt,
        "correct_nonmatches": nonmatch_ok,
        "precision": nc / npu if npu else 0.0,
        "recall": nc / ngt if ngt else float("nan"),
        "accuracy": (nc + nonmatch_ok) / n_features if n_features else float("nan"),
        "correct_mask": correct,
    }


# ----------------------------------------------------------------------------- scenes and pairs


def overlap(va, vb, stride: int = 8, occlusion_tol: float = 0.01) -> float:
    """Fraction of A's valid pixels (grid of ``stride`` px) visible and unoccluded in B."""
    from ..features.detect import Keypoints
    from ..patches.correspond import image_keypoints

    H, W = va.mask.shape
    g = np.stack(np.meshgrid(np.arange(0, W, stride), np.arange(0, H, stride)), -1).reshape(-1, 2).astype(np.float32)
    n = len(g)
    a = image_keypoints(Keypoints(g, np.ones(n), np.zeros(n), np.zeros(n), np.zeros(n), "sift"), va)
    X = a.X[a.valid]
    if len(X) == 0:
        return 0.0
    _, code = visible(X, vb, occlusion_tol)
    vis = code < 0
    return float(vis.mean())


def sample_pairs(sd: SceneData, conf: StereoConf, stats: dict | None = None) -> list[tuple[int, int, float, float]]:
    """Seeded image pairs (id_a, id_b, perspective °, overlap) of a scene (module docstring).

    ``stats`` (optional dict) receives why pairs were left out: ``low_overlap`` (covisible
    fraction < ``min_overlap``) and, among those, ``no_depth`` (an image of the pair has no
    finite depth at all, e.g. NaN range maps)."""
    from ..patches.pairs import select_pairs

    stats = {} if stats is None else stats
    stats.update(low_overlap=0, no_depth=0)

    Rs = np.stack([np.asarray(sd.scene.pose(i)[0]) for i in sd.ids]) if sd.ids else np.zeros((0, 3, 3))
    pairs, ang = select_pairs(Rs, max_perspective=conf.max_perspective)
    order = np.random.default_rng(conf.seed).permutation(len(pairs))
    out = []
    for k in order:
        a, b = sd.ids[pairs[k][0]], sd.ids[pairs[k][1]]
        va, vb = sd.view(a), sd.view(b)
        ov = overlap(va, vb, occlusion_tol=conf.occlusion_tol)
        if ov >= conf.min_overlap:
            out.append((a, b, float(ang[k]), ov))
        else:
            stats["low_overlap"] += 1
            if not np.isfinite(va.depth).any() or not np.isfinite(vb.depth).any():
                stats["no_depth"] += 1
        if conf.max_pairs and len(out) >= conf.max_pairs:
            break
    return out


# ----------------------------------------------------------------------------- features (pass 1)


def _jsonable(v):
    if isinstance(v, Path):
        return str(v)
    return v if isinstance(v, (int, float, str, bool, type(None))) else repr(v)


def extractor_config(ext, n: int) -> dict:
    """The resolved configuration that identifies an export (weights by checksum, not path)."""
    conf = {k: _jsonable(v) for k, v in ext.conf.items() if k not in ("weights", "threads", "batch")}
    conf["n_features"] = int(n)
    return {"feature": ext.name, "version": ext.version, "conf": conf}


def config_hash(cfg: dict) -> str:
    """sha256[:16] of the JSON of ``cfg`` (with the cache layout version)."""
    cfg = {**cfg, "cache_layout": CACHE_LAYOUT}
    return hashlib.sha256(json.dumps(cfg, sort_keys=True).encode()).hexdigest()[:16]


def _feature_arrays(feat, img) -> dict:
    kp = feat.keypoints
    return {
        "kp_xy": kp.xy,
        "scales": kp.scale,
        "scores": kp.score,
        "descriptors": feat.descriptors,
        "image_size": img.shape[::-1],
        "angles": kp.angle,
        "octaves": np.asarray(kp.octave),
        "attrs": {"detector": kp.detector},
    }


# ----------------------------------------------------------------------------- Dask tasks (didymosnet.cluster)
def _c_scene(path) -> "SceneData":
    from ..cluster import worker_cache

    st = (Path(path) / "scene.json").stat()
    return worker_cache(("stereo-scene", str(path), st.st_mtime_ns), lambda: SceneData(path), size=8)


def _c_extract(feature, n, weights_dir, superpoint_weights, scene_path, i) -> dict:
    """Features of image ``i`` of a scene on a worker (the extractor is built once per worker)."""
    from ..cluster import worker_cache

    ext = worker_cache(
        ("stereo-ext", feature, n, str(weights_dir), str(superpoint_weights)),
        lambda: _extractor_or_reason(feature, n, weights_dir, superpoint_weights)[0],
        size=4,
    )
    img = _c_scene(scene_path).scene.load_image(i)
    return _feature_arrays(ext(img), img)


def _c_score(scene_path, cache_path, conf, chunk) -> list:
    """[(k, per-pair record)] for ``chunk`` [(k, a, b)] of pairs, reading the feature cache."""
    sd = _c_scene(scene_path)
    out = []
    with h5files.open_h5(cache_path) as f:
        for k, a, b in chunk:
            kpa, da = read_cached_features(f, sd.name(a))
            kpb, db = read_cached_features(f, sd.name(b))
            out.append((k, score_pair(kpa, da, kpb, db, sd.view(a), sd.view(b), conf)))
    return out


PAIR_CHUNK = 16  # pairs per Dask task


def export_features(sd: SceneData, image_ids, ext, n: int, cache_dir, log=None, client=None, ext_args=None) -> Path:
    """Pass 1: features of ``image_ids`` into ``cache_dir/<cache_key>/<feature>-n<n>.h5`` (module docstring);
    images already stored under the same config hash are skipped, another hash rewrites the file."""
    cfg = extractor_config(ext, n)
    h = config_hash(cfg)
    path = Path(cache_dir) / sd.cache_key / f"{ext.name.replace('+', '_')}-n{n}.h5"
    path.parent.mkdir(parents=True, exist_ok=True)
    if path.is_file():
        try:
            with h5files.open_h5(path) as f:
                why = "configuration changed" if h5files.get_text(f, "config_hash", path) != h else None
        except UserError as e:  # a cache file damaged by a crash: rebuilt, never fatal
            why = f"unreadable ({e})"
        if why:
            if log:
                log(f"{path.name}: {why}, re-exporting")
            path.unlink()
    with h5files.open_h5(path, "a") as f:
        h5files.cleanup(f)
        h5files.write_header(f, ext.name, ext.version, config_hash=h, config=json.dumps(cfg, sort_keys=True))
        done = set(h5files.list_groups(f))
        todo = [i for i in image_ids if sd.name(i) not in done]
        if client is not None and todo:  # computed on the cluster, written here in image order
            from ..cluster import run_tasks

            got = dict(
                run_tasks(
                    client,
                    _c_extract,
                    [(*ext_args, str(sd.path.resolve()), i) for i in todo],
                    f"{sd.key} {ext.name} n={n}",
                    unit="img",
                )
            )
            for k, i in enumerate(todo):
                h5files.write_features(f, sd.name(i), **got[k])
                f.flush()
        else:
            for i in todo:
                img = sd.scene.load_image(i)
                h5files.write_features(f, sd.name(i), **_feature_arrays(ext(img), img))
                f.flush()  # a killed run leaves a readable file of whole groups; the next one resumes
    return path


def read_cached_features(f, key):
    """(Keypoints, descriptors (N, D)) of one image group of an export file."""
    from ..features.detect import Keypoints

    d = h5files.read_image_features(f, key, f.filename, keys=FEATURE_KEYS)
    kp = Keypoints(
        d["keypoints"],
        d["scales"],
        d["angles"],
        d["scores"],
        d["octaves"],
        h5files.get_text(f[key], "detector", f.filename, "sift"),
    )
    return kp, d["descriptors"]


# ----------------------------------------------------------------------------- scoring (pass 2)


def score_pair(kpa, da, kpb, db, va, vb, conf: StereoConf) -> dict:
    """Metrics and pose error of one pair (module docstring); also the matches for plots."""
    from ..features.match import match_mutual_nn
    from ..patches.correspond import image_keypoints, correspond_pair

    if len(kpa) and len(kpb):
        m, _ = match_mutual_nn(da, db)
    else:
        m = np.zeros((0, 2), np.int64)
    a, b = image_keypoints(kpa, va), image_keypoints(kpb, vb)
    gt = correspond_pair(a, b, va, vb, max_px=conf.max_px, occlusion_tol=conf.occlusion_tol, scale_tol=np.inf)
    res = match_metrics(m, gt.ia, gt.ib, len(kpa))
    R_gt, t_gt = relative_pose(va.R, va.t, vb.R, vb.t)
    res["pose_error"] = relative_pose_error(
        kpa.xy[m[:, 0]], kpb.xy[m[:, 1]], va.cam.K, vb.cam.K, R_gt, t_gt, conf.ransac_px, conf.ransac_conf, conf.ransac_iters
    )
    res["matches"] = m
    return res


def summarize(per_pair: list[dict]) -> dict:
    """Means over pairs (percent) and pose AUC (percent) of per-pair results."""

    def mean(k):
        v = np.array([p[k] for p in per_pair], np.float64)
        v = v[np.isfinite(v)]
        return float(100.0 * v.mean()) if len(v) else None

    errs = [p["pose_error"] for p in per_pair]
    auc = [100.0 * a for a in pose_auc(errs, AUC_THRESHOLDS)] if errs else [None] * 3
    return {
        "n_pairs": len(per_pair),
        "matches": float(np.mean([p["putative"] for p in per_pair])) if per_pair else None,
        "precision": mean("precision"),
        "recall": mean("recall"),
        "accuracy": mean("accuracy"),
        "auc5": auc[0],
        "auc10": auc[1],
        "auc20": auc[2],
        "gt_matches": float(np.mean([p["gt"] for p in per_pair])) if per_pair else None,
    }


def _unavailable(scene, feature, n, reason, n_images=None) -> dict:
    return {
        "scene": scene,
        "n_images": n_images,
        "feature": feature,
        "n_features": n,
        "available": False,
        "reason": reason,
        "n_pairs": 0,
        "matches": None,
        "precision": None,
        "recall": None,
        "accuracy": None,
        "auc5": None,
        "auc10": None,
        "auc20": None,
    }


def _extractor_or_reason(feature: str, n: int, weights_dir=None, superpoint_weights=None):
    """(extractor, None), or (None, reason) when it is unavailable here (missing weights or
    optional package: a record with ``"available": false``); UserError for a bad name.
    ``weights_dir`` None: the shipped ``<model>.pt`` (the paper-protocol, Bennu-only files of Table 2,
    not the user tools' default :data:`didymosnet.defaults.TOOL_WEIGHTS`)."""
    from ..defaults import WEIGHTS_DIR
    from ..extractors import Unavailable, make_extractor as build

    try:
        wd = WEIGHTS_DIR if weights_dir is None else weights_dir
        return build(feature, n, weights_dir=wd, superpoint_weights=superpoint_weights), None
    except Unavailable as e:
        return None, str(e)


def evaluate_stereo(
    scenes,
    features,
    n_features=(500, 1000),
    out_dir="eval_stereo",
    conf: StereoConf | None = None,
    weights_dir=None,
    superpoint_weights=None,
    figures: bool = False,
    log=None,
    cluster=None,
) -> dict:
    """Run the benchmark on every scene × feature × n; returns ``{"results", "config"}``.

    ``figures``: also return ``"figures"``, a list of :class:`ShownPair` (per scene, the pair with
    most ground-truth matches, float and binary features apart) for
    :func:`didymosnet.tools.plots.plot_stereo` (Figures 3–4); not JSON.

    Features without weights (SuperPoint without ``superpoint_weights``, patch models without
    a weights file) give a record with ``"available": false`` and null metrics. ``cluster``: a
    :mod:`didymosnet.cluster` spec or Client; features (one task per image) and pair scores (16
    pairs per task) are computed there and merged in pair order, so the records are the same.
    """
    from contextlib import ExitStack

    log = log or (lambda m: None)
    with ExitStack() as stack:
        client = None
        if cluster is not None:
            from ..cluster import client_for

            client = stack.enter_context(client_for(cluster, log))
        return _evaluate(scenes, features, n_features, out_dir, conf, weights_dir, superpoint_weights, figures, log, client)


def _evaluate(scenes, features, n_features, out_dir, conf, weights_dir, superpoint_weights, figures, log, client) -> dict:
    conf = conf or StereoConf()
    from ..extractors import check_features

    check_features(features)
    cache = Path(out_dir) / "cache"
    results, weights_used, plot_data, shown = [], {}, {}, []
    for sp in scenes:
        sd = SceneData(sp)
        drop = {}
        pairs = sample_pairs(sd, conf, drop)
        msg = f"{sd.key}: {len(pairs)} pairs (≤ {conf.max_perspective:g}°, overlap ≥ {conf.min_overlap:g})"
        if drop["low_overlap"]:
            msg += f"; {drop['low_overlap']} pairs left out for overlap < {conf.min_overlap:g}"
            if drop["no_depth"]:
                msg += f", {drop['no_depth']} of them because an image has no finite depth (NaN range map)"
        log(msg)
        if not pairs:
            log(f"warning: {sd.key}: no image pair to evaluate")
        ids = sorted({p[0] for p in pairs} | {p[1] for p in pairs})
        for feat in features:
            for n in n_features:
                ext, why = _extractor_or_reason(feat, n, weights_dir, superpoint_weights)
                if ext is None:
                    log(f"{sd.key} {feat} n={n}: unavailable ({why})")
                    results.append(_unavailable(sd.key, feat, n, why, len(sd.ids)))
                    continue
                if getattr(ext, "weights", None) is not None:
                    weights_used[feat] = {"path": str(ext.weights), "version": ext.version}
                path = export_features(sd, ids, ext, n, cache, log, client, (feat, n, weights_dir, superpoint_weights))
                scored = {}
                if client is not None:
                    from ..cluster import run_tasks

                    todo = [(k, a, b) for k, (a, b, _, _) in enumerate(pairs)]
                    chunks = [todo[s : s + PAIR_CHUNK] for s in range(0, len(todo), PAIR_CHUNK)]
                    for _, res in run_tasks(
                        client,
                        _c_score,
                        [(str(sd.path.resolve()), str(path.resolve()), conf, c) for c in chunks],
                        f"{sd.key} {feat} n={n}: pairs",
                    ):
                        scored.update(res)
                per = []
                with h5files.open_h5(path) as f:
                    for k, (a, b, ang, ov) in enumerate(pairs):
                        kpa, da = read_cached_features(f, sd.name(a))
                        kpb, db = read_cached_features(f, sd.name(b))
                        r = scored[k] if k in scored else score_pair(kpa, da, kpb, db, sd.view(a), sd.view(b), conf)
                        r.update(pair=(sd.name(a), sd.name(b)), perspective=ang, overlap=ov)
                        per.append(r)
                        if figures and n == max(n_features):
                            plot_data.setdefault(sd.key, {}).setdefault(feat, []).append(
                                PairMatches(
                                    feat,
                                    bool(ext.binary),
                                    (a, b),
                                    kpa.xy,
                                    kpb.xy,
                                    r["matches"],
                                    r["correct_mask"],
                                    r["gt"],
                                    r["pose_error"],
                                )
                            )
                s = summarize(per)
                rec = {
                    "scene": sd.key,
                    "scene_dir": str(sp),
                    "n_images": len(sd.ids),
                    "feature": feat,
                    "n_features": n,
                    "available": True,
                    "binary": bool(ext.binary),
                    **s,
                    "version": ext.version,
                    "config_hash": config_hash(extractor_config(ext, n)),
                }
                log(
                    f"{sd.key} {feat} n={n}: {s['n_pairs']} pairs, matches {_f(s['matches'], 0)}, "
                    f"P {_f(s['precision'])} R {_f(s['recall'])} A {_f(s['accuracy'])} "
                    f"AUC {_f(s['auc5'])}/{_f(s['auc10'])}/{_f(s['auc20'])}"
                )
                results.append(rec)
        if figures and sd.key in plot_data:
            # the shown pair: most ground-truth matches summed over the features (most covisible)
            per_feat = plot_data.pop(sd.key)
            k = int(np.argmax(np.sum([[d.gt for d in v] for v in per_feat.values()], 0)))
            chosen = [v[k] for v in per_feat.values()]
            a, b = chosen[0].ids
            for binary in (False, True):
                rows = [d for d in chosen if d.binary == binary]
                if rows:
                    shown.append(ShownPair(sd.key, str(sp), (sd.name(a), sd.name(b)), (a, b), binary, rows))
    cfg = {
        **asdict(conf),
        "scenes": [str(s) for s in scenes],
        "features": list(features),
        "n_features": list(n_features),
        "weights_dir": None if weights_dir is None else str(weights_dir),
        "superpoint_weights": None if superpoint_weights is None else str(superpoint_weights),
        "weights_used": weights_used,
    }
    out = {"results": results, "config": cfg}
    if figures:
        out["figures"] = shown
    return out


def _f(v, nd=1):
    return "—" if v is None else f"{v:.{nd}f}"


# ----------------------------------------------------------------------------- outputs


def format_table(res: dict) -> str:
    """Table 2 layout: full-precision then binary descriptors, per scene; values for the
    smallest n with the largest in parentheses, e.g. ``42.5 (42.9)``."""
    rows = res["results"]
    ns = sorted({r["n_features"] for r in rows})
    lo, hi = ns[0], ns[-1]
    keys = ("matches", "precision", "recall", "accuracy", "auc5", "auc10", "auc20")
    by = {(r["scene"], r["feature"], r["n_features"]): r for r in rows}
    scenes = list(dict.fromkeys(r["scene"] for r in rows))
    feats = list(dict.fromkeys(r["feature"] for r in rows))

    binary = {r["feature"]: r.get("binary") for r in rows}

    def is_bin(f):
        return bool(binary.get(f)) if binary.get(f) is not None else (f == "orb" or f.startswith("fast+"))

    npair = {s: max((r["n_pairs"] for r in rows if r["scene"] == s), default=0) for s in scenes}
    nimg = {s: next((r.get("n_images") for r in rows if r["scene"] == s and r.get("n_images")), "") for s in scenes}
    what = f"{lo} ({hi}) features" if hi != lo else f"{lo} features"
    lines = [
        f"Values for {what}; P, R, A and AUC in percent; mean over image pairs.",
        "",
        "| Dataset | # Images | # Pairs | Feature | # Matches | P | R | A | AUC@5° | AUC@10° | AUC@20° |",
        "|---|---:|---:|---|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for title, flag in (("Full-precision descriptors", False), ("Binary descriptors", True)):
        fs = [f for f in feats if is_bin(f) == flag]
        if not fs:
            continue
        lines.append(f"| **{title}** |" + " |" * 10)
        for s in scenes:
            for k, f in enumerate(fs):
                a, b = by.get((s, f, lo)), by.get((s, f, hi))
                if a is None or not a.get("available", True):
                    cells = ["n/a"] * len(keys)
                else:
                    cells = []
                    for key in keys:
                        nd = 0 if key == "matches" else 1
                        c = _f(a[key], nd)
                        if hi != lo and b is not None and b.get("available", True):
                            c += f" ({_f(b[key], nd)})"
                        cells.append(c)
                first = k == 0
                lines.append(
                    f"| {s if first else ''} | {nimg[s] if first else ''} | {npair[s] if first else ''} | {f} | "
                    + " | ".join(cells)
                    + " |"
                )
    un = sorted({r["feature"] for r in rows if not r.get("available", True)})
    if un:
        lines += ["", "n/a: unavailable (no weights): " + ", ".join(un) + "."]
    return "\n".join(lines) + "\n"
