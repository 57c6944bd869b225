"""Dask scaling on this machine: tasks per second of `render`, `make-patches` and `eval stereo` with
1 and 2 local workers (``--cluster local:N``), against the serial run, side by side in one run.

    python benchmarks/cluster_scaling.py [--images 24] [--size 384] [--workers 1,2]
                                         [--out benchmarks/results/cluster_scaling.json]

One Bennu scene of ``--images`` images at the standard build's size (384 px) is rendered serially
(workers=1), then again on each LocalCluster (started before the clock starts: the time is the
stage's, not the cluster start-up, which is reported apart); make-patches (SIFT) and eval stereo
(sift, 1000 features, all pairs) run on it the same way. Every cluster output is checked equal to
the serial one. Writes JSON and a Markdown table next to it.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import write_results  # noqa: E402


def _same_tree(a: Path, b: Path) -> bool:
    fa = {p.relative_to(a): p.read_bytes() for p in a.rglob("*") if p.is_file()}
    fb = {p.relative_to(b): p.read_bytes() for p in b.rglob("*") if p.is_file()}
    return fa == fb


def _same_h5(a: Path, b: Path) -> bool:
    import h5py
    import numpy as np

    with h5py.File(a) as fa, h5py.File(b) as fb:
        names = []
        fa.visit(names.append)
        return all(np.array_equal(fa[n][()], fb[n][()]) for n in names if isinstance(fa[n], h5py.Dataset))


def main(argv=None) -> int:
    import distributed

    from didymosnet.eval.stereo import StereoConf, evaluate_stereo
    from didymosnet.machine import machine_description
    from didymosnet.patches import make_patches
    from didymosnet.scenes.render import RenderConf, render_scene

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--images", type=int, default=24)
    ap.add_argument("--size", type=int, default=384)
    ap.add_argument("--workers", default="1,2")
    ap.add_argument("--out", type=Path, default=Path(__file__).resolve().parent / "results" / "cluster_scaling.json")
    a = ap.parse_args(argv)
    n_img = a.images
    n_pairs_patches = None
    rows = []
    quiet = lambda *x: None
    with tempfile.TemporaryDirectory() as td:
        td = Path(td)
        conf = RenderConf(size=a.size)
        sconf = StereoConf(max_pairs=None)

        def stage_runs(label, client):
            out = {}
            t = time.perf_counter()
            render_scene("bennu", td / f"scene_{label}", n_img, seed=11, conf=conf, workers=1, progress=False, cluster=client)
            out["render"] = time.perf_counter() - t
            t = time.perf_counter()
            st = make_patches([td / "scene_serial"], td / f"p_{label}.h5", workers=1, progress=False, log=quiet, cluster=client)
            out["make-patches"] = time.perf_counter() - t
            t = time.perf_counter()
            ev = evaluate_stereo([td / "scene_serial"], ["sift"], (1000,), out_dir=td / f"ev_{label}", conf=sconf, cluster=client)
            out["eval stereo"] = time.perf_counter() - t
            return out, st, ev

        serial, st, ev = stage_runs("serial", None)
        n_pairs_patches = st["pairs"]
        n_pairs_eval = ev["results"][0]["n_pairs"]
        tasks = {
            "render": n_img,
            "make-patches": 2 * n_img + -(-n_pairs_patches // 32),  # detect + cut per image, 32 pairs a task
            "eval stereo": n_img + -(-n_pairs_eval // 16),
        }
        for stage, sec in serial.items():
            rows.append(
                {
                    "stage": stage,
                    "workers": "serial",
                    "tasks": tasks[stage],
                    "seconds": round(sec, 2),
                    "tasks_per_s": round(tasks[stage] / sec, 2),
                    "equal": True,
                }
            )
        for w in [int(x) for x in a.workers.split(",") if x]:
            t = time.perf_counter()
            cl = distributed.LocalCluster(
                n_workers=w, threads_per_worker=1, processes=True, dashboard_address=":0", silence_logs=50
            )
            client = distributed.Client(cl)
            startup = time.perf_counter() - t
            try:
                res, _, ev_c = stage_runs(f"local{w}", client)
            finally:
                client.close()
                cl.close()
            equal = {
                "render": _same_tree(td / "scene_serial", td / f"scene_local{w}"),
                "make-patches": _same_h5(td / "p_serial.h5", td / f"p_local{w}.h5"),
                "eval stereo": ev_c["results"] == ev["results"],
            }
            for stage, sec in res.items():
                rows.append(
                    {
                        "stage": stage,
                        "workers": w,
                        "tasks": tasks[stage],
                        "seconds": round(sec, 2),
                        "tasks_per_s": round(tasks[stage] / sec, 2),
                        "speedup_vs_serial": round(serial[stage] / sec, 2),
                        "equal": equal[stage],
                        "cluster_startup_s": round(startup, 2),
                    }
                )
            print(f"local:{w}: " + ", ".join(f"{k} {v:.1f} s" for k, v in res.items()), flush=True)
    md = ["| stage | workers | tasks | seconds | tasks/s | × serial | equal to serial |", "|---|---|---:|---:|---:|---:|---|"]
    for r in rows:
        md.append(
            f"| {r['stage']} | {r['workers']} | {r['tasks']} | {r['seconds']} | {r['tasks_per_s']} | "
            f"{r.get('speedup_vs_serial', 1.0)} | {'yes' if r['equal'] else 'NO'} |"
        )
    res = {
        "rows": rows,
        "images": n_img,
        "size": a.size,
        "pairs_make_patches": n_pairs_patches,
        "machine": machine_description(),
        "command": "python benchmarks/cluster_scaling.py " + " ".join(argv if argv is not None else sys.argv[1:]),
    }
    write_results(a.out, res, md)
    return 0


if __name__ == "__main__":
    sys.exit(main())
