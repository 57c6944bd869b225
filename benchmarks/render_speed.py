"""Renderer speed at 1024x1024 with shadows, and range-map consistency over all pairs of a scene.

    python benchmarks/render_speed.py            # writes benchmarks/results/render_speed.json

Speed: wall time of ``render_scene`` (N images, process pool over the available cores, relief + cast
shadows + noise + landmarks), divided by N, after a warm-up render that compiles/loads numba's cache;
also CPU seconds per image (the honest figure on a shared machine: wall ~ CPU / cores when idle).
Consistency: :func:`didymosnet.scenes.checks.scene_consistency` (0.5% range tolerance, all ordered
pairs) on a 20-image 256 px scene per body.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import resource
import subprocess
import tempfile
import time
from pathlib import Path

from didymosnet.scenes import load_scene
from didymosnet.scenes.checks import landmark_reprojection, scene_consistency
from didymosnet.scenes.render import RenderConf, default_workers, render_scene


def cpu_model() -> str:
    try:
        out = subprocess.run(["lscpu"], capture_output=True, text=True).stdout
        return next(ln.split(":", 1)[1].strip() for ln in out.splitlines() if ln.startswith("Model name"))
    except (OSError, StopIteration):
        return platform.processor()


def cpu_s() -> float:
    """User + system CPU seconds of this process and its reaped children (the render pool)."""
    a, b = resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(resource.RUSAGE_CHILDREN)
    return a.ru_utime + a.ru_stime + b.ru_utime + b.ru_stime


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--bodies", default="bennu,eros")
    ap.add_argument("--n-speed", type=int, default=4, help="1024^2 images timed per body")
    ap.add_argument("--size", type=int, default=1024)
    ap.add_argument("--n-consistency", type=int, default=20)
    ap.add_argument("--consistency-bodies", default="bennu,itokawa,eros,67p,phobos")
    ap.add_argument(
        "--no-detail-reference", action="store_true", help="also measure the same views rendered on the plain mesh (no relief)"
    )
    ap.add_argument("--out", type=Path, default=Path(__file__).parent / "results" / "render_speed.json")
    a = ap.parse_args()
    res = dict(
        machine=dict(cpu=cpu_model(), cores=len(os.sched_getaffinity(0)), workers=default_workers()), speed={}, consistency={}
    )
    with tempfile.TemporaryDirectory() as tmp:
        render_scene("bennu", Path(tmp) / "warm", 2, seed=0, conf=RenderConf(size=32), progress=False)
        for body in a.bodies.split(","):
            t, c = time.perf_counter(), cpu_s()
            render_scene(body, Path(tmp) / f"speed_{body}", a.n_speed, seed=0, conf=RenderConf(size=a.size), progress=False)
            dt, dc = time.perf_counter() - t, cpu_s() - c
            s = load_scene(Path(tmp) / f"speed_{body}")
            vis = sum(float(v["visible_fraction"]) for v in s.meta["images"].values()) / a.n_speed
            res["speed"][body] = dict(
                size=a.size,
                n_images=a.n_speed,
                wall_s=round(dt, 2),
                s_per_image=round(dt / a.n_speed, 2),
                cpu_s_per_image=round(dc / a.n_speed, 2),
                mean_visible_fraction=round(vis, 3),
                shadows=True,
                detail=True,
                load_avg_1min=os.getloadavg()[0],
            )
            print(body, res["speed"][body], flush=True)
        tot_p = tot_ok = tot_occ = 0
        for body in a.consistency_bodies.split(","):
            root = Path(tmp) / f"cons_{body}"
            render_scene(body, root, a.n_consistency, seed=0, conf=RenderConf(size=256), progress=False)
            s = load_scene(root)
            c = scene_consistency(s)
            c["landmarks"] = landmark_reprojection(s)
            res["consistency"][body] = c
            tot_p += c["points"]
            tot_ok += c["within"]
            tot_occ += c["occluded"]
            if a.no_detail_reference:  # same views on the plain mesh: occlusion by the real shape itself
                ref = Path(tmp) / f"plain_{body}"
                render_scene(body, ref, a.n_consistency, seed=0, conf=RenderConf(size=256, detail=False), progress=False)
                c["plain_mesh"] = scene_consistency(load_scene(ref))
            print(body, c, flush=True)
        res["consistency"]["all_bodies"] = dict(
            fraction=tot_ok / max(tot_p, 1), fraction_unoccluded=tot_ok / max(tot_p - tot_occ, 1)
        )
    res["command"] = "python benchmarks/render_speed.py"
    a.out.parent.mkdir(parents=True, exist_ok=True)
    a.out.write_text(json.dumps(res, indent=1) + "\n")
    print(a.out)


if __name__ == "__main__":
    main()
