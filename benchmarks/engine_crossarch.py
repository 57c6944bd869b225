"""Cross-architecture bit check of the deploy engine (issue #18): the same bits on another CPU.

Two steps, so that the second needs neither torch nor the repo's training code, only numpy, numba
and ``didymosnet.engine``:

    # 1. on the reference machine (x86-64, with torch): export the shipped nets, describe fixed patches
    python benchmarks/engine_crossarch.py write DIR [--n 2000]
    # 2. on the other machine (e.g. AArch64, or x86-64 under a forced numba target): describe them again
    python benchmarks/engine_crossarch.py check DIR [--out benchmarks/results/engine_crossarch.json]

``write`` puts into DIR one ``.dnet`` per shipped net (``didymosnet.engine.export``), the patches
(``patches.npy``: real FAST patches of the bundled TAG frames, then uniform random ones; uint8
(N, 32, 32)) and each net's engine output on them (``<net>.npy``; for a net with a float tail also its
binary trunk's output, ``<net>.trunk.npy``), with the machine and the engine's
kernel path in ``reference.json``. ``check`` loads each ``.dnet`` with the engine, describes the same
patches, and reports per net whether the output is byte-identical (floats compared as bytes), the
number of differing bits / floats, the per-descriptor time (1 thread, median of ``--repeats``) and the
kernel path (``didymosnet.engine._kernels.kernel_target``). Binary descriptors must be bit-identical;
a float descriptor's binary trunk must be bit-identical too, while its float tail (numpy's BLAS sgemm, whose
summation order belongs to the BLAS build, not to the engine) may differ by rounding: at most
``FLOAT_TOL`` per component. Exit status 1 when any net fails.
"""

from __future__ import annotations

import argparse
import json
import platform
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

NETS = ("didymosnet", "didymosnet_pm", "didymosnet_pmp")
FLOAT_TOL = 1e-5  # float descriptors (unit vectors): the largest |difference| of a component allowed


def _machine() -> str:
    import numba

    return f"{platform.machine()} {platform.processor() or ''}".strip() + (
        f"; python {platform.python_version()}; numpy {np.__version__}; numba {numba.__version__}"
    )


def _patches(n: int) -> np.ndarray:
    """Real FAST patches of the demo TAG frames (up to n/2), then uniform random ones."""
    from didymosnet.data import tag_frames
    from didymosnet.features.cut import cut_keypoints
    from didymosnet.features.detect import detect_fast
    from didymosnet.features.io import read_gray

    real = []
    for f in tag_frames():
        img = read_gray(f)
        real.append(cut_keypoints(img, detect_fast(img, 500, None)))
    real = np.concatenate(real)[: n // 2]
    rnd = np.random.default_rng(0).integers(0, 256, (n - len(real), 32, 32), dtype=np.uint8)
    return np.ascontiguousarray(np.concatenate([real, rnd]))


def _trunk(eng, p: np.ndarray) -> np.ndarray:
    """The binary trunk's float output (N, H·W·C) of a net with a float tail (the engine's own kernel)."""
    from didymosnet.engine import _kernels as K
    from didymosnet.engine.runtime import _threads

    c, h = eng.trunk_out
    out = np.empty((len(p), c * h * h), np.float32)
    with _threads(1):
        no_bits = np.zeros((len(p), 1), np.uint8)
        K.run_trunk(p, eng.f0, eng.w0, eng.fb0, eng.npad0, eng.tabs, eng.wbits, eng.fpar, out, no_bits, int(eng.conf["chunk"]))
    return out


def write(d: Path, n: int) -> None:
    from didymosnet.engine._kernels import kernel_target
    from didymosnet.engine.export import export
    from didymosnet.engine.runtime import Engine
    from didymosnet.models.zoo import pretrained_path

    d.mkdir(parents=True, exist_ok=True)
    p = _patches(n)
    np.save(d / "patches.npy", p)
    ref = {"machine": _machine(), "kernel_target": kernel_target(), "n": len(p), "nets": {}}
    for net in NETS:
        f = export(net, d / f"{net}.dnet", weights=pretrained_path(net))
        eng = Engine.load(f, threads=1)
        out = eng.describe(p)
        np.save(d / f"{net}.npy", out)
        ref["nets"][net] = {"dtype": str(out.dtype), "shape": list(out.shape)}
        if eng.tail:
            np.save(d / f"{net}.trunk.npy", _trunk(eng, p))
    (d / "reference.json").write_text(json.dumps(ref, indent=1))
    print(f"wrote {len(p)} patches and {len(NETS)} nets to {d}")


def check(d: Path, repeats: int, out: Path | None) -> int:
    from didymosnet.engine._kernels import kernel_target
    from didymosnet.engine.runtime import Engine

    ref = json.loads((d / "reference.json").read_text())
    p = np.load(d / "patches.npy")
    rows, bad = [], 0
    for net in NETS:
        want = np.load(d / f"{net}.npy")
        eng = Engine.load(d / f"{net}.dnet", threads=1)
        eng.describe(p[:2])  # compile / load the kernels
        ts = []
        for _ in range(repeats):
            t0 = time.perf_counter()
            got = eng.describe(p)
            ts.append(time.perf_counter() - t0)
        if got.shape != want.shape or got.dtype != want.dtype:
            raise SystemExit(f"{net}: output {got.dtype}{got.shape}, reference {want.dtype}{want.shape}")
        same = got.tobytes() == want.tobytes()
        row = {"net": net, "identical": same}
        if got.dtype == np.uint8:
            row["differing_bits"] = int(np.unpackbits(got ^ want).sum())
            ok, what = same, f"{row['differing_bits']} bits differ"
        else:  # a float descriptor: its float tail is BLAS sgemm, whose summation order is the BLAS build's
            row["differing_floats"] = int((got.view(np.uint32) != want.view(np.uint32)).sum())
            row["max_abs_diff"] = float(np.abs(got - want).max())
            ok = row["max_abs_diff"] <= FLOAT_TOL
            what = f"{row['differing_floats']} floats differ, max |diff| {row['max_abs_diff']:.1e}"
        tf = d / f"{net}.trunk.npy"
        if tf.is_file():  # the binary trunk's output: bit-exact by design, on any CPU
            tw, tg = np.load(tf), _trunk(eng, p)
            row["trunk_identical"] = tg.tobytes() == tw.tobytes()
            row["trunk_differing_floats"] = int((tg.view(np.uint32) != tw.view(np.uint32)).sum())
            ok = ok and row["trunk_identical"]
            what += f"; trunk {'identical' if row['trunk_identical'] else 'DIFFERENT'}"
        row["ok"] = ok
        bad += not ok
        row["ms_per_desc"] = round(1e3 * float(np.median(ts)) / len(p), 4)
        rows.append(row)
        verdict = "identical" if same else ("within tolerance" if ok else "DIFFERENT")
        print(f"{net:16s} {verdict} ({what})  {row['ms_per_desc']:.3f} ms/desc, 1 thread")
    res = {
        "machine": _machine(),
        "kernel_target": kernel_target(),
        "reference_machine": ref["machine"],
        "reference_kernel_target": ref["kernel_target"],
        "n_patches": len(p),
        "repeats": repeats,
        "rows": rows,
    }
    print(json.dumps(res["kernel_target"]))
    if out is not None:
        from _common import write_json

        write_json(out, res)
    return 1 if bad else 0


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    sub = ap.add_subparsers(dest="cmd", required=True)
    w = sub.add_parser("write", help="export the shipped nets and the reference outputs (needs torch)")
    w.add_argument("dir", type=Path)
    w.add_argument("--n", type=int, default=2000, help="patches (half real TAG FAST patches, half random)")
    c = sub.add_parser("check", help="describe the patches again here and compare (numpy + numba only)")
    c.add_argument("dir", type=Path)
    c.add_argument("--repeats", type=int, default=3)
    c.add_argument("--out", type=Path, default=None, help="JSON result file")
    a = ap.parse_args(argv)
    if a.cmd == "write":
        write(a.dir, a.n)
        return 0
    return check(a.dir, a.repeats, a.out)


if __name__ == "__main__":
    raise SystemExit(main())
