"""Building a patch dataset from posed scenes (paper, "Dataset Generation").

Per scene: (1) detect keypoints in every image (SIFT, or FAST for the binary models) and
attach their ground-truth range/point/GSD; (2) for every image pair within
``max_perspective`` find the ground-truth correspondences
(:func:`didymosnet.patches.correspond.correspond_pair`); (3) group them into tracks, run the
per-track scale check, cut the 32×32 patches (16η SIFT, 31η FAST) and append them to the
HDF5 file (:mod:`didymosnet.patches.storage`).

Interruption and resume: the file is written as ``OUT.partial`` (attr ``complete=False``)
and renamed to ``OUT`` only when every scene is done. Finished stages are checkpointed in
``OUT.partial.work/``: keypoints per scene, finished pairs in chunks, and finished
scenes in the file's ``done_scenes`` attr; ``resume=True`` continues from there (the
configuration and scene list must be unchanged).
"""

from __future__ import annotations

import json
import os
import shutil
import time
from contextlib import ExitStack
from pathlib import Path

import numpy as np

from ..errors import UserError
from .correspond import REASONS, View, image_keypoints, correspond_pair
from .pairs import select_pairs
from .storage import FORMAT, FORMAT_VERSION, PatchWriter
from .grouping import build_tracks, scale_check_tracks

VERSION = 1

default_conf = {
    "detector": "sift",  # "sift" (16η patches) or "fast" (ORB pyramid, 31η patches)
    "n_features": 2000,  # keypoints per image (the dataset recipe)
    "contrast_threshold": 0.04,  # SIFT DoG contrast threshold (OpenCV/Lowe default 0.04)
    "max_perspective": 60.0,  # degrees, pairs above are not matched
    "min_perspective": 0.0,
    "max_pairs": None,  # per scene, random subset (None = all)
    "max_px": 3.0,  # correspondence tolerance, pixels
    "occlusion_tol": 0.01,  # relative range disagreement that means "occluded"
    "scale_tol": 0.25,  # relative scale tolerance (Brown et al. 2010)
    "angle_tol": None,  # degrees: orientation check (not in the paper; None = off)
    "patch_size": 32,
    "border": "replicate",
    "inside_only": True,  # drop keypoints whose rotated patch would leave the image
    "upright": False,
    "seed": 0,
}


def resolve_conf(conf: dict | None = None, **overrides) -> dict:
    """``default_conf`` updated with ``conf`` and keyword overrides; unknown keys raise."""
    out = dict(default_conf)
    for src in (conf or {}, overrides):
        for k, v in src.items():
            if k not in default_conf:
                raise UserError(f"unknown patch-dataset option {k!r}; known: {', '.join(default_conf)}")
            out[k] = v
    if out["detector"] not in ("sift", "fast"):
        raise UserError(f"detector must be 'sift' or 'fast', got {out['detector']!r}")
    a = out["angle_tol"]
    if a is not None and not (np.isfinite(a) and 0 <= a <= 180):
        raise UserError(f"angle_tol must be between 0 and 180 degrees (or None for no check), got {a}")
    return out


# --------------------------------------------------------------------------- workers
# Process-pool workers are forked after the parent fills _G (copy-on-write).
_G: dict = {}


def _load_u8(scene, image_id):
    from ..features.io import to_uint8

    return to_uint8(scene.load_image(image_id))


def _detect_worker(i):
    return _detect_image(_G["scene"], _G["conf"], i, _G["views"][i])


def _detect_image(scene, conf, i, view):
    """Stage 1 for image ``i`` (index into ``scene.image_ids``): keypoints and their fields."""
    import cv2

    from ..features.detect import detect

    cv2.setNumThreads(1)
    iid = scene.image_ids[i]
    img = _load_u8(scene, iid)
    kw = {"contrastThreshold": conf["contrast_threshold"]} if conf["detector"] == "sift" else {}
    kp = detect(img, conf["detector"], conf["n_features"], **kw)
    n_det = len(kp)
    if conf["inside_only"] and len(kp):
        kp = kp.select(patch_inside(kp, img.shape))
    ik = image_keypoints(kp, view)
    return i, {
        "xy": ik.kp.xy,
        "scale": ik.kp.scale,
        "angle": ik.kp.angle,
        "score": ik.kp.score,
        "octave": ik.kp.octave,
        "n_detected": np.array(n_det),
    }


def patch_inside(kp, shape) -> np.ndarray:
    """(N,) bool: the patch of side ``kp.patch_side``, at any rotation (radius side/√2),
    lies inside an image of ``shape`` (H, W) (pixel centres 0..W−1)."""
    H, W = shape
    r = kp.patch_side / np.sqrt(2.0)
    x, y = kp.xy[:, 0], kp.xy[:, 1]
    return (x - r >= -0.5) & (y - r >= -0.5) & (x + r <= W - 0.5) & (y + r <= H - 0.5)


def _pair_worker(p):
    conf = _G["conf"]
    i, j = _G["pairs"][p]
    r = correspond_pair(
        _G["kps"][i],
        _G["kps"][j],
        _G["views"][i],
        _G["views"][j],
        conf["max_px"],
        conf["occlusion_tol"],
        conf["scale_tol"],
        conf.get("angle_tol"),
    )
    return p, r


def _cut_worker(task):
    i, sel = task
    return _cut_image(_G["scene"], _G["conf"], i, _G["kps"][i].kp.select(sel))


def _cut_image(scene, conf, i, kp):
    import cv2

    from ..features.cut import cut_keypoints

    cv2.setNumThreads(1)
    img = _load_u8(scene, scene.image_ids[i])
    return i, cut_keypoints(img, kp, out=conf["patch_size"], upright=conf["upright"], border=conf["border"])


# --------------------------------------------------------------------------- Dask tasks (didymosnet.cluster)
# Each loads what it needs from the scene folder and the keypoint checkpoint (shared storage) and
# caches it per worker process; results go back to the driver, which merges them by index.
def _stamp(path) -> tuple:
    """Cache key part that changes when the file is rewritten (a long-lived cluster outlives a run)."""
    st = os.stat(path)
    return (str(path), st.st_mtime_ns, st.st_size)


def _c_scene(scene_dir):
    from ..cluster import worker_cache

    return worker_cache(("scene", _stamp(Path(scene_dir) / "scene.json")), lambda: _open_scene(scene_dir), size=256)


def _c_view(scene_dir, i):
    from ..cluster import worker_cache

    def build():
        sc = _c_scene(scene_dir)
        iid = sc.image_ids[i]
        R, t = sc.pose(iid)
        return View(sc.camera(iid), R, t, sc.load_depth(iid), sc.load_mask(iid))

    return worker_cache(("view", _stamp(Path(scene_dir) / "scene.json"), i), build)


def _c_kp(kp_file, i, detector):
    from ..cluster import worker_cache
    from ..features.detect import Keypoints

    def build():
        z = worker_cache(("npz", _stamp(kp_file)), lambda: dict(np.load(kp_file)), size=256)
        return Keypoints(z[f"{i}_xy"], z[f"{i}_scale"], z[f"{i}_angle"], z[f"{i}_score"], z[f"{i}_octave"], detector)

    return worker_cache(("kp", _stamp(kp_file), i), build)


def _c_detect(scene_dir, conf, i):
    return _detect_image(_c_scene(scene_dir), conf, i, _c_view(scene_dir, i))


def _c_pairs(scene_dir, conf, kp_file, chunk):
    """[(pair index, Correspondences)] for ``chunk`` [(p, i, j)]."""
    from ..cluster import worker_cache

    def ik(i):
        return worker_cache(
            ("ik", _stamp(kp_file), i), lambda: image_keypoints(_c_kp(kp_file, i, conf["detector"]), _c_view(scene_dir, i))
        )

    out = []
    for p, i, j in chunk:
        out.append(
            (
                p,
                correspond_pair(
                    ik(i),
                    ik(j),
                    _c_view(scene_dir, i),
                    _c_view(scene_dir, j),
                    conf["max_px"],
                    conf["occlusion_tol"],
                    conf["scale_tol"],
                    conf.get("angle_tol"),
                ),
            )
        )
    return out


def _c_cut(scene_dir, conf, kp_file, i, sel):
    return _cut_image(_c_scene(scene_dir), conf, i, _c_kp(kp_file, i, conf["detector"]).select(sel))


PAIR_CHUNK = 32  # pairs per Dask task


def _map(fn, items, workers, desc, progress, chunksize=1):
    """Ordered-by-completion map over a fork pool (or inline when workers <= 1)."""
    from tqdm import tqdm

    bar = tqdm(total=len(items), desc=desc, disable=not progress, leave=False, smoothing=0.05)
    try:
        if workers <= 1 or len(items) <= 1:
            for it in items:
                yield fn(it)
                bar.update()
        else:
            import multiprocessing as mp

            import cv2

            # A forked child inherits OpenCV's thread-pool state but not its threads: if the
            # parent has run parallel OpenCV code, the child's first parallel call hangs.
            # Shrinking the pool to 1 thread before forking stops those threads.
            n_threads = cv2.getNumThreads()
            cv2.setNumThreads(1)
            try:
                with mp.get_context("fork").Pool(workers) as pool:
                    for res in pool.imap_unordered(fn, items, chunksize=chunksize):
                        yield res
                        bar.update()
            finally:
                cv2.setNumThreads(n_threads)
    finally:
        bar.close()


# --------------------------------------------------------------------------- checkpoints
def _save_npz(path: Path, **arrays):
    tmp = path.with_name(path.name + ".tmp.npz")
    np.savez(tmp, **arrays)
    os.replace(tmp, path)


def _no_depth_error(scene):
    return UserError(
        f"scene {scene.root} has no depth maps: render them with "
        f"`didymosnet render --scene {scene.root} --mesh FILE --depth-only`"
    )


def _open_scene(path):
    from ..scenes import load_scene

    return load_scene(path)


def _scene_views(scene):
    if not scene.has_depth:
        raise _no_depth_error(scene)
    views = []
    for iid in scene.image_ids:
        R, t = scene.pose(iid)
        views.append(View(scene.camera(iid), R, t, scene.load_depth(iid), scene.load_mask(iid)))
    return views


def _process_scene(k, scene, conf, work: Path, workers: int, progress: bool, log, client=None):
    """Stages 1–2 for one scene (detection, pair matching), resuming from checkpoints in
    ``work``; returns (views, keypoints per image, {pair: result}, pairs (P, 2), angles (P,))."""
    from ..features.detect import Keypoints

    views = _scene_views(scene)
    n = len(scene.image_ids)
    _G.clear()
    _G.update(scene=scene, conf=conf, views=views)
    kp_file = work / f"s{k:03d}_keypoints.npz"
    if kp_file.is_file():
        z = np.load(kp_file)
        raw = {i: {f: z[f"{i}_{f}"] for f in ("xy", "scale", "angle", "score", "octave", "n_detected")} for i in range(n)}
    elif client is not None:
        from ..cluster import run_tasks

        raw = dict(
            r
            for _, r in run_tasks(
                client, _c_detect, [(str(scene.root), conf, i) for i in range(n)], f"{scene.body}: detect", progress, unit="img"
            )
        )
        _save_npz(kp_file, **{f"{i}_{f}": v for i, d in raw.items() for f, v in d.items()})
    else:
        raw = dict(_map(_detect_worker, list(range(n)), workers, f"{scene.body}: detect", progress))
        _save_npz(kp_file, **{f"{i}_{f}": v for i, d in raw.items() for f, v in d.items()})
    kps = []
    for i in range(n):
        kp = Keypoints(raw[i]["xy"], raw[i]["scale"], raw[i]["angle"], raw[i]["score"], raw[i]["octave"], conf["detector"])
        kps.append(image_keypoints(kp, views[i]))
    _G["n_detected"] = int(sum(int(raw[i]["n_detected"]) for i in range(n)))
    R = np.stack([v.R for v in views]) if views else np.zeros((0, 3, 3))
    pairs, angles = select_pairs(R, conf["max_perspective"], conf["min_perspective"], conf["max_pairs"], seed=[conf["seed"], k])
    # finished pairs from earlier runs
    results: dict[int, tuple] = {}
    for f in sorted(work.glob(f"s{k:03d}_pairs_*.npz")):
        z = np.load(f)
        counts = z["counts"]
        for q, p in enumerate(z["pair"]):
            sl = slice(z["offs"][q], z["offs"][q + 1])
            results[int(p)] = (z["ia"][sl], z["ib"][sl], z["res"][sl], counts[q])
    todo = [p for p in range(len(pairs)) if p not in results]
    if results:
        log(f"{scene.root}: resuming, {len(results)} of {len(pairs)} pairs already done")
    _G.update(kps=kps, pairs=pairs)
    buf: list = []
    last = time.monotonic()
    chunk_id = len(list(work.glob(f"s{k:03d}_pairs_*.npz")))

    def flush():
        nonlocal buf, chunk_id, last
        if not buf:
            return
        offs = np.cumsum([0] + [len(r.ia) for _, r in buf])
        _save_npz(
            work / f"s{k:03d}_pairs_{chunk_id:05d}.npz",
            pair=np.array([p for p, _ in buf], np.int64),
            offs=offs,
            ia=np.concatenate([r.ia for _, r in buf]).astype(np.int64),
            ib=np.concatenate([r.ib for _, r in buf]).astype(np.int64),
            res=np.concatenate([r.residual for _, r in buf]).astype(np.float32),
            counts=np.array([[r.counts[c] for c in REASONS] for _, r in buf], np.int64),
        )
        chunk_id += 1
        buf = []
        last = time.monotonic()

    if client is not None:
        from ..cluster import run_tasks

        chunks = [
            [(p, int(pairs[p][0]), int(pairs[p][1])) for p in todo[s : s + PAIR_CHUNK]] for s in range(0, len(todo), PAIR_CHUNK)
        ]
        stream = (
            pr
            for _, res in run_tasks(
                client,
                _c_pairs,
                [(str(scene.root), conf, str(kp_file.resolve()), c) for c in chunks],
                f"{scene.body}: pairs",
                progress,
            )
            for pr in res
        )
    else:
        stream = _map(
            _pair_worker,
            todo,
            workers,
            f"{scene.body}: pairs",
            progress,
            chunksize=max(1, min(16, len(todo) // (8 * max(workers, 1)) or 1)),
        )
    try:
        for p, r in stream:
            results[p] = (r.ia, r.ib, r.residual, np.array([r.counts[c] for c in REASONS]))
            buf.append((p, r))
            if len(buf) >= 256 or time.monotonic() - last > 30:
                flush()
    finally:  # keep what is finished, also when interrupted
        flush()
    return views, kps, results, pairs, angles


def _finish_scene(
    k,
    scene,
    conf,
    views,
    kps,
    results,
    pairs,
    angles,
    writer: PatchWriter,
    track_offset: int,
    workers: int,
    progress: bool,
    client=None,
    kp_file=None,
):
    """Stage 3: tracks, scale check, patches; appends to ``writer``. Returns scene stats."""
    n = len(kps)
    sizes = np.array([len(x.kp) for x in kps], np.int64)
    offset = np.r_[0, np.cumsum(sizes)]
    node_image = np.repeat(np.arange(n), sizes)
    counts = np.zeros(len(REASONS), np.int64)
    ea, eb, eres, eang = [], [], [], []
    skipped = 0
    for p in range(len(pairs)):
        ia, ib, res, c = results[p]
        counts += np.asarray(c, np.int64)
        if len(ia) == 0:
            skipped += 1
            continue
        i, j = pairs[p]
        ea.append(offset[i] + ia)
        eb.append(offset[j] + ib)
        eres.append(res)
        eang.append(np.full(len(ia), angles[p], np.float32))
    cat = lambda x, dt: np.concatenate(x).astype(dt) if x else np.zeros(0, dt)
    ea, eb = cat(ea, np.int64), cat(eb, np.int64)
    eres, eang = cat(eres, np.float32), cat(eang, np.float32)
    node_xy = np.concatenate([x.kp.xy for x in kps]) if n else np.zeros((0, 2))
    nodes, tid, tstats = build_tracks(node_image, ea, eb, node_xy)
    img_of = node_image[nodes]
    kp_of = nodes - offset[img_of]
    scale = np.array([kps[i].kp.scale[j] for i, j in zip(img_of, kp_of)], np.float64)
    gsd = np.array([kps[i].gsd[j] for i, j in zip(img_of, kp_of)], np.float64)
    keep, _ = scale_check_tracks(tid, scale, gsd, conf["scale_tol"], np.random.default_rng([conf["seed"], k, 1]))
    n_scale_rej = int((~keep).sum())
    nodes, tid, img_of, kp_of = nodes[keep], tid[keep], img_of[keep], kp_of[keep]
    _, tid = np.unique(tid, return_inverse=True)
    # patches: cut per image
    tasks = [(i, kp_of[img_of == i]) for i in range(n) if np.any(img_of == i)]
    _G.update(kps=kps)
    if client is not None:
        from ..cluster import run_tasks

        cut = dict(
            r
            for _, r in run_tasks(
                client,
                _c_cut,
                [(str(scene.root), conf, str(Path(kp_file).resolve()), i, sel) for i, sel in tasks],
                f"{scene.body}: cut",
                progress,
                unit="img",
            )
        )
    else:
        cut = dict(_map(_cut_worker, tasks, workers, f"{scene.body}: cut", progress))
    first_img = writer.add_images(
        k,
        scene.image_ids,
        np.stack([v.R for v in views]),
        np.stack([scene.center(i) for i in scene.image_ids]),
        [scene.names[i] for i in scene.image_ids],
    )
    row_of_node = np.full(int(offset[-1]), -1, np.int64)
    first_row = writer.n_patches
    for i, sel in tasks:
        m = img_of == i
        ik = kps[i]
        row = writer.add_patches(
            cut[i],
            track=tid[m] + track_offset,
            image_index=np.full(m.sum(), first_img + i),
            scene=np.full(m.sum(), k),
            image_id=np.full(m.sum(), scene.image_ids[i]),
            xy=ik.kp.xy[sel],
            scale=ik.kp.scale[sel],
            angle=ik.kp.angle[sel],
            gsd=ik.gsd[sel],
        )
        row_of_node[nodes[m]] = row + np.arange(m.sum())
    ra, rb = row_of_node[ea], row_of_node[eb]
    ok = (ra >= 0) & (rb >= 0)
    writer.add_edges(a=ra[ok], b=rb[ok], residual=eres[ok], perspective=eang[ok])
    stats = {
        "body": scene.body,
        "scene": str(scene.root),
        "images": n,
        "detected": _G.get("n_detected", int(sizes.sum())),
        "keypoints": int(sizes.sum()),
        "pairs": int(len(pairs)),
        "pairs_skipped": skipped,
        "reasons": {r: int(c) for r, c in zip(REASONS, counts)},
        "track_conflict_patches": tstats["conflict_patches"],
        "track_duplicates": tstats["duplicates"],
        "scale_mismatch_track": n_scale_rej,
        "tracks": int(tid.max() + 1) if len(tid) else 0,
        "patches": int(writer.n_patches - first_row),
        "correspondences": int(ok.sum()),
        "residual_px_median": float(np.median(eres[ok])) if ok.any() else None,
        "residual_px_p90": float(np.percentile(eres[ok], 90)) if ok.any() else None,
    }
    return stats


def _sum_stats(per_scene: list[dict]) -> dict:
    tot = {
        "images": 0,
        "detected": 0,
        "keypoints": 0,
        "pairs": 0,
        "pairs_skipped": 0,
        "tracks": 0,
        "patches": 0,
        "correspondences": 0,
        "track_conflict_patches": 0,
        "track_duplicates": 0,
        "scale_mismatch_track": 0,
        "reasons": dict.fromkeys(REASONS, 0),
    }
    for s in per_scene:
        for key in tot:
            if key == "reasons":
                for r in REASONS:
                    tot["reasons"][r] += s["reasons"].get(r, 0)
            else:
                tot[key] += s[key]
    return tot


def _compact_partial(partial: Path, patch_size: int) -> None:
    """Copy the finished scenes of ``partial`` (rows up to its ``n_patches``/``n_images``/``n_edges``
    attributes) into a fresh HDF5 file that replaces it.

    A run killed while appending a scene leaves that file's allocation bookkeeping behind the data
    it had started to write (h5py then fails with "len not positive after adjustment for EOA"
    when the resume writes); the finished scenes were flushed when their file was closed, so they
    are copied as they are and the half-written rows are dropped."""
    import h5py

    from .storage import _EDGE_FIELDS, _IMAGE_FIELDS, _PATCH_FIELDS, PatchWriter

    tmp = partial.with_name(partial.name + ".compact")
    try:
        with h5py.File(partial, "r") as f, h5py.File(tmp, "w") as g:
            n_p, n_i, n_e = (int(f.attrs[k]) for k in ("n_patches", "n_images", "n_edges"))
            PatchWriter(g, create=True, out=patch_size)
            g.attrs.update({k: f.attrs[k] for k in f.attrs})
            for key in ("patches", *_PATCH_FIELDS):
                _append_rows(g[key], f[key][:n_p])
            for key in (*_IMAGE_FIELDS, "name"):
                _append_rows(g["images"][key], f["images"][key][:n_i])
            for key in _EDGE_FIELDS:
                _append_rows(g["edges"][key], f["edges"][key][:n_e])
    except (OSError, KeyError, ValueError) as e:
        tmp.unlink(missing_ok=True)
        raise UserError(
            f"{partial}: cannot recover the finished scenes ({type(e).__name__}: {e}); delete it and start again"
        ) from None
    os.replace(tmp, partial)


def _append_rows(ds, arr) -> None:
    n = ds.shape[0]
    ds.resize(n + len(arr), axis=0)
    if len(arr):
        ds[n:] = arr


def _build_scenes(scenes, conf, per_scene, partial, work, workers, progress, log, client, t0, elapsed_before):
    """Stages 1–3 of every scene not yet in ``per_scene`` (appended to in place)."""
    import h5py

    for k, scene in enumerate(scenes):
        if k < len(per_scene):
            continue
        ts = time.monotonic()
        views, kps, results, pairs, angles = _process_scene(k, scene, conf, work, workers, progress, log, client)
        with h5py.File(partial, "a") as f:
            w = PatchWriter(f, create=False)
            # undo a scene that was being appended when a previous run died
            w.truncate(int(f.attrs["n_patches"]), int(f.attrs["n_images"]), int(f.attrs["n_edges"]))
            st = _finish_scene(
                k,
                scene,
                conf,
                views,
                kps,
                results,
                pairs,
                angles,
                w,
                int(f.attrs["track_offset"]),
                workers,
                progress,
                client,
                work / f"s{k:03d}_keypoints.npz",
            )
            st["seconds"] = round(time.monotonic() - ts, 2)
            per_scene.append(st)
            f.attrs.update(
                n_patches=w.n_patches,
                n_images=w.n_images,
                n_edges=int(f["edges/a"].shape[0]),
                track_offset=int(f.attrs["track_offset"]) + st["tracks"],
                scene_stats=json.dumps(per_scene),
                build_seconds=elapsed_before + time.monotonic() - t0,
            )
        _G.clear()
        log(
            f"{scene.root}: {st['patches']} patches, {st['tracks']} tracks, "
            f"{st['pairs']} pairs ({st['pairs_skipped']} without correspondences) in {st['seconds']} s"
        )


def make_patches(
    scene_dirs,
    out,
    conf: dict | None = None,
    resume: bool = False,
    overwrite: bool = False,
    workers: int = 2,
    progress: bool = True,
    log=print,
    cluster=None,
) -> dict:
    """Build a patch dataset file ``out`` from scene folders; returns the stats dict.

    See the module docstring for the procedure and for ``resume``. ``workers``: processes
    for detection, pair matching and cutting. ``cluster``: run those on Dask instead
    (:mod:`didymosnet.cluster`: "local:N", "tcp://HOST:PORT" or a Client; tasks of one image or
    32 pairs, results merged in index order: the file equals the serial one).
    """
    import h5py

    t0 = time.monotonic()
    conf = resolve_conf(conf)
    out = Path(out)
    scene_dirs = [str(Path(s).resolve()) for s in scene_dirs]
    if not scene_dirs:
        raise UserError("no scene folders given")
    from ..outputs import check_output

    check_output(out, overwrite)  # parent folders, not a folder, no replacement without overwrite
    if cluster is not None:
        from ..cluster import check_cluster

        check_cluster(cluster)
    partial = out.with_name(out.name + ".partial")
    work = out.with_name(out.name + ".partial.work")
    scenes = [_open_scene(d) for d in scene_dirs]  # fail early on bad folders
    for s in scenes:
        if not s.has_depth:
            raise _no_depth_error(s)
    conf_json = json.dumps(conf, sort_keys=True)
    per_scene: list[dict] = []
    elapsed_before = 0.0
    if resume and partial.is_file():
        try:
            with h5py.File(partial, "r") as f:
                if f.attrs.get("config") != conf_json or json.loads(f.attrs["scenes"]) != scene_dirs:
                    raise UserError(
                        f"{partial}: was started with another configuration or scene "
                        f"list; delete it or rerun with the same options"
                    )
                per_scene = json.loads(f.attrs.get("scene_stats", "[]"))
                elapsed_before = float(f.attrs.get("build_seconds", 0.0))
        except OSError as e:
            raise UserError(f"{partial} is unreadable ({e}); delete it and start again") from None
        _compact_partial(partial, conf["patch_size"])
        log(f"resuming {partial}: {len(per_scene)} of {len(scenes)} scenes done")
    else:
        if partial.exists():
            log(f"removing stale {partial} (pass --resume to continue it)")
            partial.unlink()
        shutil.rmtree(work, ignore_errors=True)
        out.parent.mkdir(parents=True, exist_ok=True)
        with h5py.File(partial, "w") as f:
            PatchWriter(f, create=True, out=conf["patch_size"])
            f.attrs.update(
                format=FORMAT,
                version=FORMAT_VERSION,
                builder_version=VERSION,
                complete=False,
                detector=conf["detector"],
                seed=conf["seed"],
                config=conf_json,
                scenes=json.dumps(scene_dirs),
                bodies=json.dumps([s.body for s in scenes]),
                scene_stats="[]",
                n_patches=0,
                n_images=0,
                n_edges=0,
                track_offset=0,
                build_seconds=0.0,
            )
    work.mkdir(parents=True, exist_ok=True)
    with ExitStack() as stack:
        client = None
        if cluster is not None and len(per_scene) < len(scenes):
            from ..cluster import client_for

            client = stack.enter_context(client_for(cluster, log))
        _build_scenes(scenes, conf, per_scene, partial, work, workers, progress, log, client, t0, elapsed_before)
    total = _sum_stats(per_scene)
    seconds = elapsed_before + time.monotonic() - t0
    total["seconds"] = round(seconds, 2)
    total["patches_per_second"] = round(total["patches"] / seconds, 1) if seconds > 0 else None
    with h5py.File(partial, "a") as f:
        res = f["edges/residual"][:]
        total["residual_px_median"] = float(np.median(res)) if len(res) else None
        f.attrs.update(complete=True, stats=json.dumps(total), build_seconds=seconds)
    os.replace(partial, out)  # atomic: the old file stays until the new one is complete
    shutil.rmtree(work, ignore_errors=True)
    total["per_scene"] = per_scene
    return total


def format_stats(stats: dict) -> str:
    """Human-readable rejection table and counts."""
    r = stats["reasons"]
    n = max(1, sum(r.values()))
    lines = [
        f"keypoints: {stats['detected']} detected, {stats['keypoints']} with the whole patch inside the image",
        "keypoint fate (A→B, summed over pairs):",
    ]
    for k in REASONS:
        lines.append(f"  {k:<20s} {r.get(k, 0):>10d}  {100 * r.get(k, 0) / n:5.1f} %")
    lines += [
        f"pairs: {stats['pairs']} ({stats['pairs_skipped']} skipped: no valid correspondence)",
        f"track conflicts (patches dropped): {stats['track_conflict_patches']}",
        f"per-track scale mismatch (patches dropped): {stats['scale_mismatch_track']}",
        f"tracks: {stats['tracks']}   patches: {stats['patches']}",
    ]
    if stats.get("residual_px_median") is not None:
        lines.append(f"ground-truth residual of kept correspondences: median {stats['residual_px_median']:.3f} px")
    if stats.get("seconds") is not None:
        lines.append(f"time: {stats['seconds']:.1f} s ({stats.get('patches_per_second')} patches/s)")
    return "\n".join(lines)
