"""Render posed scenes of real shape models: images, range maps, masks and landmarks.

Per pixel: the ray is cast against the coarse mesh with Embree (trimesh ``RayMeshIntersector``); the
procedural relief of :mod:`.surface` is a height field along the hit facet's normal, and the ray's
first crossing with the displaced surface gives the range (so depth and shading come from the same
surface, identical in every view). Shading uses the relief's normal (smooth mesh normal tilted by
grad h), the lunar-Lambert model and cast shadows: a shadow ray toward the Sun against the mesh plus a
horizon march through the relief. See docs/scenes.md.
"""

from __future__ import annotations

import os
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import asdict, dataclass, replace
from pathlib import Path

import numpy as np

from ..errors import UserError
from . import geometry
from .photometry import expose, hapke, lunar_lambert
from .scene import Camera, load_scene
from .shapes import ShapeModel, load_shape
from .surface import SurfaceDetail, horizon_shadow, intersect, set_threads
from .viewpoints import sample_views
from .writer import SceneWriter, image_files, make_tracks, write_json, write_npy, write_png


@dataclass
class RenderConf:
    """Renderer settings (written to scene.json). The defaults are the ``legacy`` preset; a body's
    preset (surface, photometry, camera, campaign) is :func:`.presets.preset_conf`."""

    size: int = 512  # image width = height (pixels)
    fov_deg: float = 20.0
    bits: int = 8
    detail: bool = True
    shadows: bool = True
    albedo: float = 0.05  # geometric albedo scale of the lunar-Lambert model (Bennu ~0.044)
    n_march: int = 5
    n_refine: int = 2
    horizon_steps: int = 5
    points_per_image: int = 200
    cone_deg: float = 35.0
    gsd_spread: float = 4.0
    phase_min_deg: float = 0.0
    phase_max_deg: float = 120.0
    read_noise: float = 20.0
    full_well: float = 20000.0
    psf_sigma: float = 0.6
    preset: str = "legacy"  # name of the preset these settings came from (scene.json)
    photometry: dict | None = None  # {"model": "hapke", w, b, c, B0, h, theta_bar_deg}; None: lunar-Lambert (albedo)
    exposure_target: float = 0.8  # the lit signal's exposure_percentile reaches this fraction of full well
    exposure_percentile: float = 99.5
    adc_bits: int = 0  # > 0: the camera's ADC quantises to this many bits before the output's `bits`
    pixel_aspect: float = 1.0  # > 1: detector pixels this many times taller than wide, resampled to square
    stray_light: tuple = (0.0, 0.0)  # (fraction, sigma px) of the light spread wide (photometry.expose)
    deblur: float = 0.0  # > 0: a ground product's PSF correction (Wiener, this noise-to-signal ratio; photometry.expose)
    aa_footprint: float = 1.0  # the relief's anti-alias footprint in pixels: octaves fade from shading below
    #   ~1.5 and are gone below ~0.5 footprints (smaller: finer relief survives, aliased; 1 = every earlier render)
    campaign: tuple = ()  # viewpoints.Phase tuples (approach / survey / descent); () = gsd_spread, phase range
    detail_params: dict | None = None  # SurfaceDetail overrides of the preset (on top of for_body)


def make_camera(size: int, fov_deg: float) -> Camera:
    f = 0.5 * size / np.tan(np.radians(fov_deg) / 2.0)
    return Camera(size, size, f, f, size / 2.0, size / 2.0)


class Renderer:
    """Ray caster for one shape model (+ optional relief); build once per process."""

    def __init__(self, shape: ShapeModel, detail: SurfaceDetail | None):
        from ..errors import optional_import

        RayMeshIntersector = optional_import("trimesh.ray.ray_pyembree", "render").RayMeshIntersector
        self.shape = shape
        self.detail = detail
        self.isect = RayMeshIntersector(shape.trimesh)
        self.eps = 1e-4 * shape.facet_size
        self.n_march, self.n_refine, self.aa_footprint = 5, 2, 1.0

    def cast(self, cam: Camera, R, t):
        """Primary rays of every pixel. Returns dict of flat arrays over hit pixels and the hit index."""
        uv = geometry.pixel_grid(cam.width, cam.height)
        d = geometry.pixel_rays(cam, uv) @ np.asarray(R)  # body-frame unit rays
        C = geometry.camera_center(R, t)
        tri = self.isect.intersects_first(np.broadcast_to(C, d.shape), d)
        idx = np.nonzero(tri >= 0)[0]
        tri = tri[idx]
        d = d[idx]
        sh = self.shape
        n_f = sh.face_normals[tri]
        p0 = sh.vertices[sh.faces[tri, 0]]
        s0 = np.einsum("ij,ij->i", p0 - C, n_f) / np.einsum("ij,ij->i", d, n_f)
        out = dict(idx=idx, tri=tri, d=d, n_f=n_f, s0=s0, C=C)
        if self.detail is not None:
            pix = self.aa_footprint / cam.fx
            s, g, alb, hh = intersect(self.detail, C, d, s0, n_f, self.n_march, self.n_refine, pix)
        else:
            s, g, alb, hh = s0.copy(), np.zeros_like(d), np.ones(len(d)), np.zeros(len(d))
        out.update(s=s, grad=g, albedo=alb, h=hh)
        return out

    def smooth_normals(self, tri, P):
        """Barycentric interpolation of vertex normals at mesh points P on triangles ``tri``."""
        from trimesh.triangles import points_to_barycentric

        sh = self.shape
        bc = points_to_barycentric(sh.vertices[sh.faces[tri]], P)
        n = np.einsum("ij,ijk->ik", bc, sh.vertex_normals[sh.faces[tri]])
        return n / np.linalg.norm(n, axis=1, keepdims=True)

    def render(self, cam: Camera, R, t, sun, conf: RenderConf, rng, with_image: bool = True):
        """Render one view. Returns (image or None, range float32, mask bool, info dict)."""
        H, W = cam.height, cam.width
        self.n_march, self.n_refine, self.aa_footprint = conf.n_march, conf.n_refine, conf.aa_footprint
        r = self.cast(cam, R, t)
        depth = np.full(H * W, np.nan, np.float32)
        ok = np.isfinite(r["s"])
        depth[r["idx"][ok]] = r["s"][ok]
        lit_full = np.zeros(H * W, bool)
        rad_full = np.zeros(H * W)
        if sun is not None:
            S = np.asarray(sun, np.float64) / np.linalg.norm(sun)
            d, s, n_f = r["d"][ok], r["s"][ok], r["n_f"][ok]
            tri, g, hh = r["tri"][ok], r["grad"][ok], r["h"][ok]
            X = r["C"] + s[:, None] * d
            P_mesh = r["C"] + r["s0"][ok][:, None] * d  # on the facet plane
            n_s = self.smooth_normals(tri, P_mesh)
            g_t = g - np.einsum("ij,ij->i", g, n_s)[:, None] * n_s
            n = n_s - g_t
            n /= np.linalg.norm(n, axis=1, keepdims=True)
            mu0 = n @ S
            mu = -np.einsum("ij,ij->i", n, d)
            lit = mu0 > 0
            if conf.shadows:
                sel = np.nonzero(lit)[0]
                origin = P_mesh[sel] + n_f[sel] * (np.maximum(hh[sel], 0.0) + self.eps)[:, None]
                blocked = self.isect.intersects_any(origin, np.broadcast_to(S, origin.shape))
                if self.detail is not None:
                    free = sel[~blocked]
                    blocked_h = horizon_shadow(
                        self.detail,
                        X[free],
                        n_f[free],
                        hh[free],
                        S,
                        conf.horizon_steps,
                        foot=np.median(s) * conf.aa_footprint / cam.fx,
                    )
                    lit[free[blocked_h]] = False
                lit[sel[blocked]] = False
            lit_full[r["idx"][ok]] = lit
            if with_image:
                phase = np.arccos(np.clip(-d @ S, -1, 1))
                local = r["albedo"][ok] if self.detail is not None else 1.0
                ph = conf.photometry
                if ph is not None and ph.get("model") == "hapke":
                    kw = {k: v for k, v in ph.items() if k != "model"}
                    rad = hapke(mu0, mu, phase, albedo=local, **kw)
                else:
                    rad = lunar_lambert(mu0, mu, phase, conf.albedo * local)
                rad_full[r["idx"][ok]] = np.where(lit, rad, 0.0)
        else:
            lit_full[r["idx"][ok]] = True
        mask = (lit_full & np.isfinite(depth)).reshape(H, W)
        depth = depth.reshape(H, W)
        info = dict(visible_fraction=float(np.isfinite(depth).mean()), lit_fraction=float(mask.mean()))
        image = None
        if with_image:
            image, gain = expose(
                rad_full.reshape(H, W),
                rng,
                conf.bits,
                conf.full_well,
                conf.read_noise,
                conf.psf_sigma,
                valid=mask,
                adc_bits=conf.adc_bits,
                target=conf.exposure_target,
                percentile=conf.exposure_percentile,
                pixel_aspect=conf.pixel_aspect,
                deblur=conf.deblur,
                stray_light=tuple(conf.stray_light),
            )
            info["gain_e_per_IF"] = float(f"{gain:.9g}")  # metadata: no last-bit float noise in scene.json
        return image, depth, mask, info


# ------------------------------------------------------------------------------------------ process pool
_WORKER: dict = {}


def _init_worker(shape, detail_kw, threads):
    # OpenCV runs single-threaded in every render path (the same floats everywhere): the callers set
    # it — never here, since in a forked child cv2.setNumThreads waits for the parent's threads.
    set_threads(threads)
    detail = SurfaceDetail(**detail_kw) if detail_kw is not None else None
    _WORKER["r"] = Renderer(shape, detail)


WORK = ".render_work"  # per-image "done" records of a render in progress (removed when it completes)


def _render_task(root, name, cam, R, t, sun, conf, seed, with_image):
    r = _WORKER["r"]
    image, depth, mask, info = r.render(cam, R, t, sun, conf, np.random.default_rng(seed), with_image)
    ip, dp, mp = image_files(Path(root), name)
    if image is not None:
        write_png(ip, image)
    write_npy(dp, depth)
    write_png(mp, mask)
    write_json(Path(root) / WORK / f"{Path(name).stem}.json", info)  # last: the image is complete
    return name, info


def _option_defaults() -> dict:
    """{signature key: {field name: its default, as JSON}} for the dataclasses a render signature holds
    under that key (``renderer``: RenderConf, ``detail_params``: SurfaceDetail, ``campaign``: each
    Phase): the values that a version before a field existed rendered with."""
    import json
    from dataclasses import MISSING, fields

    from .viewpoints import Phase

    def of(cls):
        return {f.name: json.loads(json.dumps(f.default, default=str)) for f in fields(cls) if f.default is not MISSING}

    return {"renderer": of(RenderConf), "detail_params": of(SurfaceDetail), "campaign": of(Phase)}


_NO_DEFAULT = object()


def _same_run(stored, current, defaults: dict | None = None, here: dict | None = None) -> bool:
    """Whether an interrupted render's signature ``stored`` (JSON) is that of ``current``. An option
    that ``stored`` lacks (written by a version before the option existed) matches when ``current``
    holds its default, so a newer version resumes an older render whose settings it reproduces
    (the renderer's code itself is not recorded). ``defaults``: :func:`_option_defaults`; ``here``:
    the defaults of the dataclass whose fields this level holds (none at the top)."""
    defaults = _option_defaults() if defaults is None else defaults
    here = {} if here is None else here
    if isinstance(stored, dict) and isinstance(current, dict):
        if set(stored) - set(current):
            return False
        return all(
            _same_run(stored[k], v, defaults, defaults.get(k, {})) if k in stored else here.get(k, _NO_DEFAULT) == v
            for k, v in current.items()
        )
    if isinstance(stored, list) and isinstance(current, list):
        return len(stored) == len(current) and all(_same_run(a, b, defaults, here) for a, b in zip(stored, current))
    return stored == current


def _resume_state(root: Path, signature: dict, names, resume: bool, with_image: bool) -> dict:
    """{name: info} of the images an interrupted run of the same render finished (``resume``), else {};
    (re)starts the work folder with the run's ``signature`` (its options)."""
    import json
    import shutil

    work = root / WORK
    sig_file = work / "run.json"
    done = {}
    if resume and sig_file.is_file():
        if not _same_run(json.loads(sig_file.read_text()), json.loads(json.dumps(signature, sort_keys=True, default=str))):
            raise UserError(
                f"{root}: the interrupted render was started with other options; rerun it with the same ones, or without --resume"
            )
        for n in names:
            f = work / f"{Path(n).stem}.json"
            files = image_files(root, n)[0 if with_image else 1 :]
            if f.is_file() and all(p.is_file() for p in files):
                done[n] = json.loads(f.read_text())
    else:
        shutil.rmtree(work, ignore_errors=True)
    work.mkdir(parents=True, exist_ok=True)
    write_json(sig_file, json.loads(json.dumps(signature, sort_keys=True, default=str)))
    return done


def _detail_kw(detail: SurfaceDetail | None):
    if detail is None:
        return None
    kw = asdict(detail)
    kw.pop("tables")
    return kw


def _cluster_render_task(shape_spec, detail_kw, task):
    """One image on a Dask worker (didymosnet.cluster): the renderer is built once per worker process."""
    from ..cluster import worker_cache

    def build():
        import cv2

        set_threads(1)
        cv2.setNumThreads(1)
        detail = SurfaceDetail(**detail_kw) if detail_kw is not None else None
        return Renderer(load_shape(shape_spec), detail)

    _WORKER["r"] = worker_cache(("renderer", str(shape_spec), repr(detail_kw)), build, size=2)
    return _render_task(*task)


def _run_pool(shape, detail, tasks, workers, desc, progress, cluster=None, shape_spec=None):
    from tqdm import tqdm

    results = {}
    if cluster is not None:  # tasks write their own files atomically; results keyed by image name
        from ..cluster import client_for, run_tasks

        with client_for(cluster) as client:
            spec = str(Path(shape_spec).resolve()) if Path(str(shape_spec)).is_file() else shape_spec
            args = [(spec, _detail_kw(detail), (str(Path(t[0]).resolve()), *t[1:])) for t in tasks]
            for _, (n, info) in run_tasks(client, _cluster_render_task, args, desc, progress, unit="img"):
                results[n] = info
        return results
    workers = max(1, int(workers))
    if workers == 1:
        import cv2

        n_cv = cv2.getNumThreads()
        cv2.setNumThreads(1)
        try:
            _init_worker(shape, _detail_kw(detail), 1)
            for task in tqdm(tasks, desc=desc, disable=not progress, unit="img"):
                n, info = _render_task(*task)
                results[n] = info
        finally:
            cv2.setNumThreads(n_cv)  # the caller's OpenCV threads as they were
        return results
    import multiprocessing as mp

    import cv2

    ctx = mp.get_context("fork") if "fork" in mp.get_all_start_methods() else None
    # A forked child inherits OpenCV's thread-pool state but not its threads: shrink the pool to one
    # thread before forking (the children then render single-threaded) and restore it afterwards.
    n_cv = cv2.getNumThreads()
    cv2.setNumThreads(1)
    try:
        with ProcessPoolExecutor(
            workers, mp_context=ctx, initializer=_init_worker, initargs=(shape, _detail_kw(detail), 1)
        ) as ex:
            futs = [ex.submit(_render_task, *task) for task in tasks]
            for f in tqdm(as_completed(futs), total=len(futs), desc=desc, disable=not progress, unit="img"):
                n, info = f.result()
                results[n] = info
    finally:
        cv2.setNumThreads(n_cv)
    return results


def default_workers() -> int:
    return max(1, min(2, len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count()))


def render_scene(
    body,
    out,
    n_images: int,
    seed: int = 0,
    conf: RenderConf | None = None,
    workers: int | None = None,
    overwrite: bool = False,
    progress: bool = True,
    detail_overrides: dict | None = None,
    cluster=None,
    resume: bool = False,
) -> Path:
    """Render a complete synthetic scene of ``body`` (bundled name or mesh path) into ``out``.

    Same arguments -> byte-identical files, with any ``workers`` or ``cluster`` (a
    :mod:`didymosnet.cluster` spec such as "local:4" or "tcp://host:8786", or a Client: one task
    per image; workers must see ``out`` and the mesh at the same paths). ``resume``: continue an
    interrupted render into ``out`` with the same arguments, skipping the images it finished. Returns
    the scene folder.
    """
    conf = conf or RenderConf()
    if cluster is not None:
        from ..cluster import check_cluster

        check_cluster(cluster)
    if n_images < 1:
        raise UserError(f"--n-images must be >= 1, got {n_images}")
    if conf.size < 8:
        raise UserError(f"--size must be >= 8 pixels, got {conf.size}")
    if conf.bits not in (8, 16):
        raise UserError(f"--bits must be 8 or 16, got {conf.bits}")
    shape = load_shape(body)
    dkw = {**(conf.detail_params or {}), **(detail_overrides or {})}
    # the surface's seed is the render seed unless the detail parameters name their own (a sweep of surfaces)
    dkw.setdefault("seed", seed)
    detail = SurfaceDetail.for_body(shape.name, shape.radius, **dkw) if conf.detail else None
    rng = np.random.default_rng([seed, 1])
    views = sample_views(
        shape,
        n_images,
        rng,
        conf.fov_deg,
        conf.cone_deg,
        conf.gsd_spread,
        (conf.phase_min_deg, conf.phase_max_deg),
        campaign=conf.campaign,
        min_altitude=1.5 * detail.h_max if detail is not None else 0.0,
    )
    cam = make_camera(conf.size, conf.fov_deg)
    meta = dict(
        seed=int(seed),
        renderer=dict(asdict(conf), detail_params=_detail_kw(detail), mesh=str(body), facet_size=shape.facet_size),
        photometry="lunar-Lambert (McEwen 1991), L(phase)=exp(-phase/60deg)"
        if not conf.photometry
        else "Hapke (1984, 2002), double Henyey-Greenstein, shadow-hiding opposition surge",
    )
    out = Path(out)
    is_scene = (out / "cameras.bin").exists() or (out / "cameras.txt").exists()
    # a folder with other files (not an interrupted render, which has its work folder) is someone's data
    mesh = Path(str(body)).resolve()
    others = not is_scene and out.is_dir() and not (out / WORK).is_dir() and any(p.resolve() != mesh for p in out.iterdir())
    if is_scene or others:
        if not overwrite:
            what = "a scene" if is_scene else "files that are not a scene"
            raise UserError(f"{out}: already holds {what} (use --overwrite to replace it, or another --out)")
        # --overwrite: render beside it and swap the folders when complete (didymosnet.outputs),
        # so a failed re-render leaves the old scene as it was
        from ..outputs import atomic_dir

        with atomic_dir(out, overwrite=True) as tmp:
            _render(shape, detail, views, cam, meta, tmp, n_images, seed, conf, workers, progress, cluster, body)
        return out
    return _render(shape, detail, views, cam, meta, out, n_images, seed, conf, workers, progress, cluster, body, resume)


def _render(
    shape, detail, views, cam, meta, out, n_images, seed, conf, workers, progress, cluster=None, shape_spec=None, resume=False
) -> Path:
    import shutil

    writer = SceneWriter(out, body=shape.name, unit=shape.unit, meta=meta, overwrite=True)
    names = [f"{i:06d}.png" for i in range(n_images)]
    seeds = np.random.SeedSequence([seed, 2]).generate_state(n_images, np.uint64)
    infos = _resume_state(writer.root, {"meta": meta, "n_images": n_images}, names, resume, True)
    check_phase_cameras(conf)
    confs = _phase_confs(conf)
    tasks = [
        (str(writer.root), names[i], cam, v.R, v.t, v.sun, confs.get(v.info.get("campaign_phase"), conf), int(seeds[i]), True)
        for i, v in enumerate(views)
        if names[i] not in infos
    ]
    infos.update(
        _run_pool(shape, detail, tasks, workers or default_workers(), f"render {shape.name}", progress, cluster, shape_spec)
    )
    for i, v in enumerate(views):
        writer.add_image(i, names[i], cam, v.R, v.t, sun=v.sun, info=dict(v.info, **infos[names[i]]))
    pv = []
    for i, v in enumerate(views):
        _, dp, mp_ = image_files(writer.root, names[i])
        pv.append((i, cam, v.R, v.t, np.load(dp), _read_mask(mp_)))
    tracks = make_tracks(pv, conf.points_per_image, seed=seed)
    root = writer.close(points3D=tracks)
    shutil.rmtree(root / WORK, ignore_errors=True)
    return root


#: RenderConf fields a campaign phase may override for its own views (``Phase.camera``): the camera and
#: exposure, not the geometry (size, field of view) or the surface, which every view shares
PHASE_CAMERA_FIELDS = frozenset(
    {
        "read_noise",
        "full_well",
        "psf_sigma",
        "exposure_target",
        "exposure_percentile",
        "adc_bits",
        "pixel_aspect",
        "deblur",
        "stray_light",
    }
)


def _phases(conf: RenderConf) -> list:
    from .viewpoints import Phase

    return [p if isinstance(p, Phase) else Phase(**p) for p in conf.campaign]


def check_phase_cameras(conf: RenderConf) -> None:
    """UserError if a campaign phase overrides anything but :data:`PHASE_CAMERA_FIELDS`."""
    for ph in _phases(conf):
        bad = sorted(set(dict(ph.camera or ())) - PHASE_CAMERA_FIELDS)
        if bad:
            raise UserError(
                f"campaign phase {ph.name!r}: camera setting(s) {bad} cannot be set per phase; "
                f"allowed: {sorted(PHASE_CAMERA_FIELDS)}"
            )


def _phase_confs(conf: RenderConf) -> dict:
    """Campaign phase name → ``conf`` with that phase's camera overrides (``Phase.camera``), for the phases
    that have any; built once per scene."""
    return {ph.name: replace(conf, **dict(ph.camera)) for ph in _phases(conf) if ph.camera}


def _view_conf(conf: RenderConf, view) -> RenderConf:
    """``conf`` with the camera overrides of the campaign phase ``view`` belongs to."""
    return _phase_confs(conf).get(view.info.get("campaign_phase"), conf)


def _read_mask(path):
    import cv2

    return cv2.imread(str(path), cv2.IMREAD_GRAYSCALE) > 127


def render_depth_only(
    scene_dir, mesh, workers: int | None = None, progress: bool = True, shadows: bool = True, cluster=None, resume: bool = False
) -> Path:
    """Render range maps and masks for an existing posed scene with ``mesh`` (no relief), leaving its
    images and COLMAP model untouched. Masks are lit-and-visible where scene.json has Sun vectors,
    visible otherwise."""
    if cluster is not None:
        from ..cluster import check_cluster

        check_cluster(cluster)
    scene = load_scene(scene_dir)
    shape = load_shape(mesh)
    conf = RenderConf(detail=False, shadows=shadows)
    import shutil

    names = [scene.names[i] for i in scene.image_ids]
    done = _resume_state(scene.root, {"depth_only": str(mesh), "shadows": shadows}, names, resume, False)
    tasks = []
    for i in scene.image_ids:
        R, t = scene.pose(i)
        if scene.names[i] not in done:
            tasks.append((str(scene.root), scene.names[i], scene.camera(i), R, t, scene.sun(i), conf, 0, False))
    _run_pool(shape, None, tasks, workers or default_workers(), "depth", progress, cluster, mesh)
    shutil.rmtree(scene.root / WORK, ignore_errors=True)
    return scene.root
