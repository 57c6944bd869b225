"""Bad-input sweep: every command against the bad inputs of the reliability issue, each in a subprocess.

    python benchmarks/bad_inputs.py [--out benchmarks/results/bad_inputs.json] [--only SUBSTRING]
    PYTHONPATH=/path/to/old/src python benchmarks/bad_inputs.py --out before.json   # another version

Each case runs ``python -m didymosnet ...`` (or a short library call) in a fresh temporary folder
with a 120 s timeout and is classified:

* ``crash``  — killed by a signal (exit status < 0 or ≥ 128 other than 130);
* ``hang``   — the timeout;
* ``traceback`` — a Python traceback on stderr;
* ``data_lost`` — a file the case protects was changed or removed;
* ``silent`` — silently wrong: exit 0 where the input is bad (or, for batch cases, the bad
  image aborted the batch / was not reported);
* ``clean``  — everything else: one error line and exit 2, or (batch cases) exit 1 with the bad
  image reported in one line and the others written.

Writes JSON (per case and totals) and prints the totals table.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import shutil
import struct
import subprocess
import sys
import tempfile
import time
import zlib
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import write_json  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
PY = sys.executable
TIMEOUT = 120


# ------------------------------------------------------------------------------------------- fixtures
def _dn(*args, cwd, env=None):
    return subprocess.run(
        [PY, "-m", "didymosnet", *map(str, args)], cwd=cwd, capture_output=True, text=True, timeout=TIMEOUT, env=env
    )


def build_fixtures(d: Path) -> dict:
    """Valid inputs every case starts from (made once with the CLI of the version under test)."""
    import cv2

    d.mkdir(parents=True, exist_ok=True)
    tag = sorted((ROOT / "src/didymosnet/data/orex_tag").glob("tag_*.png"))
    frames = d / "frames"
    frames.mkdir()
    for p in tag[:3]:
        shutil.copy(p, frames / p.name)
    fx = {"frames": frames, "frame0": frames / tag[0].name, "frame1": frames / tag[1].name}
    r = _dn("extract", frames, "--features", "sift", "--n-features", "300", "--out", d / "feats.h5", "--quiet", cwd=d)
    assert r.returncode == 0, r.stderr
    r = _dn("match", d / "feats.h5", "--exhaustive", "--out", d / "matches.h5", "--quiet", cwd=d)
    assert r.returncode == 0, r.stderr
    fx["feats"], fx["matches"] = d / "feats.h5", d / "matches.h5"
    shutil.copy(ROOT / "tests/data/eros_sample.h5", d / "patches.h5")
    fx["patches"] = d / "patches.h5"
    fx["weights"] = ROOT / "src/didymosnet/weights/didymosnet_pmp.pt"
    r = _dn("render", "--body", "bennu", "--n-images", "3", "--size", "64", "--out", d / "scene", "--quiet", cwd=d)
    assert r.returncode == 0, r.stderr
    fx["scene"] = d / "scene"
    cv2.imwrite(str(d / "good.png"), cv2.imread(str(tag[0]), cv2.IMREAD_GRAYSCALE))
    fx["good_png"] = d / "good.png"
    return fx


def _png_header_only(path: Path, w: int, h: int) -> None:
    """A PNG whose IHDR claims w × h, with a tiny (wrong) IDAT."""

    def chunk(t, data):
        return struct.pack(">I", len(data)) + t + data + struct.pack(">I", zlib.crc32(t + data) & 0xFFFFFFFF)

    ihdr = struct.pack(">IIBBBBB", w, h, 8, 0, 0, 0, 0)
    path.write_bytes(
        b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", ihdr) + chunk(b"IDAT", zlib.compress(b"\0" * 64)) + chunk(b"IEND", b"")
    )


def _gif_bomb(path: Path) -> None:
    """A GIF whose logical screen is 65535 × 65535 (PIL's DecompressionBombError while counting frames)."""
    from PIL import Image

    im = Image.new("L", (8, 8))
    im.save(path)
    b = bytearray(path.read_bytes())
    b[6:10] = struct.pack("<HH", 65535, 65535)
    path.write_bytes(bytes(b))


def _fits(path: Path, cards: dict, data: bytes = b"") -> None:
    hdr = "".join(f"{k:<8}= {v:>20}".ljust(80) for k, v in cards.items()) + "END".ljust(80)
    hdr = hdr.ljust(-(-len(hdr) // 2880) * 2880)
    path.write_bytes(hdr.encode() + data)


def _flip(src: Path, dst: Path, seed: int, n: int = 4) -> Path:
    b = bytearray(src.read_bytes())
    rng = np.random.default_rng(seed)
    for _ in range(n):
        b[int(rng.integers(512, len(b)))] ^= 0xFF
    dst.write_bytes(bytes(b))
    return dst


def _h5_edit(src: Path, dst: Path, fn) -> Path:
    import h5py

    shutil.copy(src, dst)
    with h5py.File(dst, "a") as f:
        fn(f)
    return dst


# ----------------------------------------------------------------------------------------------- cases
def cases(fx: dict) -> list[dict]:
    """[{id, cls, argv | code, setup(tmp) -> None, expect: error|ok|batch, protect: [names]}]."""
    F, M, S = fx["feats"], fx["matches"], fx["scene"]
    out = []

    def case(cid, cls, argv, setup=None, expect="error", protect=(), code=None):
        out.append(
            {"id": cid, "cls": cls, "argv": argv, "setup": setup, "expect": expect, "protect": list(protect), "code": code}
        )

    # -- data loss
    case(
        "extract --out onto a patch dataset",
        "data loss",
        ["extract", fx["frame0"], "--features", "sift", "--out", "{t}/p.h5"],
        lambda t: shutil.copy(fx["patches"], t / "p.h5"),
        protect=["p.h5"],
    )
    case(
        "extract --out onto another feature's file",
        "data loss",
        ["extract", fx["frame0"], "--features", "orb", "--out", "{t}/f.h5"],
        lambda t: shutil.copy(F, t / "f.h5"),
        protect=["f.h5"],
    )
    case(
        "to-colmap --overwrite, missing matches",
        "data loss",
        ["to-colmap", F, "{t}/nope.h5", "--database", "{t}/db.db", "--overwrite"],
        lambda t: (t / "db.db").write_bytes(b"precious database"),
        protect=["db.db"],
    )
    case(
        "to-colmap --overwrite, bad --camera",
        "data loss",
        ["to-colmap", F, M, "--database", "{t}/db.db", "--overwrite", "--camera", "{t}/nocam"],
        lambda t: (t / "db.db").write_bytes(b"precious database"),
        protect=["db.db"],
    )
    case(
        "track --out onto an existing file",
        "data loss",
        ["track", fx["frames"], "--features", "orb", "--n-features", "100", "--out", "{t}/t.h5"],
        lambda t: (t / "t.h5").write_bytes(b"user file"),
        protect=["t.h5"],
    )
    case(
        "make-patches --out onto an existing file",
        "data loss",
        ["make-patches", S, "--out", "{t}/p.h5"],
        lambda t: (t / "p.h5").write_bytes(b"user file"),
        protect=["p.h5"],
    )
    case(
        "export --out onto an existing file",
        "data loss",
        ["export", "didymosnet_pmp", "--weights", fx["weights"], "--out", "{t}/m.dnet"],
        lambda t: (t / "m.dnet").write_bytes(b"user file"),
        protect=["m.dnet"],
    )
    case(
        "render --out onto an existing scene",
        "data loss",
        ["render", "--body", "bennu", "--n-images", "2", "--size", "64", "--out", "{t}/sc"],
        lambda t: shutil.copytree(S, t / "sc"),
        protect=["sc/cameras.bin"],
    )

    # -- crashes and hangs
    for k in range(4):
        case(
            f"match: features h5 with 4 bytes flipped (seed {k})",
            "crash",
            ["match", "{t}/f.h5", "--exhaustive", "--out", "{t}/m.h5"],
            lambda t, k=k: _flip(F, t / "f.h5", k),
            expect="any",
        )
        case(
            f"to-colmap: features h5 with 4 bytes flipped (seed {k})",
            "crash",
            ["to-colmap", "{t}/f.h5", M, "--database", "{t}/db.db"],
            lambda t, k=k: _flip(F, t / "f.h5", 10 + k),
            expect="any",
        )
    case(
        "extract: FITS with NAXIS = 2147483647",
        "crash",
        ["extract", "{t}/x.fits", "--out", "{t}/f.h5"],
        lambda t: _fits(
            t / "x.fits", {"SIMPLE": "T", "BITPIX": "-32", "NAXIS": "2147483647", "NAXIS1": "40", "NAXIS2": "48"}, b"\0" * 14000
        ),
        expect="fail",
    )
    case(".dnet with dim = 1 (checksum recomputed)", "crash", None, code="dnet_dim1")
    case(".dnet with a layer's cout changed (checksum recomputed)", "crash", None, code="dnet_cout")

    # -- one bad image in a batch
    def batch(cid, make):
        def setup(t):
            (t / "imgs").mkdir()
            shutil.copy(fx["good_png"], t / "imgs" / "a_good.png")
            make(t / "imgs")

        case(
            cid,
            "batch",
            ["extract", "{t}/imgs", "--features", "orb", "--n-features", "100", "--out", "{t}/f.h5"],
            setup,
            expect="batch",
        )

    batch("GIF decompression bomb", lambda d: _gif_bomb(d / "bomb.gif"))
    batch("TIFF with no dimensions", lambda d: (d / "x.tif").write_bytes(b"II*\0\x08\0\0\0\0\0\0\0\0\0"))
    batch(
        "FITS without NAXIS1",
        lambda d: _fits(d / "x.fits", {"SIMPLE": "T", "BITPIX": "8", "NAXIS": "2", "NAXIS2": "4"}, b"\0" * 2880),
    )
    batch(
        "FITS needing 192 GiB",
        lambda d: _fits(
            d / "x.fits", {"SIMPLE": "T", "BITPIX": "-64", "NAXIS": "2", "NAXIS1": "160000", "NAXIS2": "160000"}, b"\0" * 2880
        ),
    )
    batch("PNG header claiming 100000 × 100000", lambda d: _png_header_only(d / "x.png", 100000, 100000))
    batch("PNG header claiming 30000 × 30000", lambda d: _png_header_only(d / "y.png", 30000, 30000))
    batch("empty PNG", lambda d: (d / "e.png").write_bytes(b""))

    # -- tracebacks: text that is not UTF-8
    bad = b"\xff\xfe\x80 not utf-8\n"
    case(
        "image list not UTF-8",
        "traceback",
        ["extract", "{t}/list.txt", "--out", "{t}/f.h5"],
        lambda t: (t / "list.txt").write_bytes(bad),
    )
    case(
        "--pairs file not UTF-8",
        "traceback",
        ["match", F, "--pairs", "{t}/pairs.txt", "--out", "{t}/m.h5"],
        lambda t: (t / "pairs.txt").write_bytes(bad),
    )
    case(
        "train YAML not UTF-8",
        "traceback",
        ["train", "{t}/c.yaml", "--run-dir", "{t}/run"],
        lambda t: (t / "c.yaml").write_bytes(b"model: didymosnet\n" + bad),
    )
    case(
        "scene.json not UTF-8",
        "traceback",
        ["make-patches", "{t}/sc", "--out", "{t}/p.h5"],
        lambda t: (shutil.copytree(S, t / "sc"), (t / "sc/scene.json").write_bytes(bad)),
    )

    def colmap_txt(t):
        shutil.copytree(S, t / "sc")
        from didymosnet.scenes.colmap import read_model, write_model

        m = read_model(t / "sc")
        for f in ("cameras.bin", "images.bin", "points3D.bin"):
            (t / "sc" / f).unlink()
        write_model(m, t / "sc", ".txt")
        (t / "sc/images.txt").write_bytes((t / "sc/images.txt").read_bytes() + bad)

    case("COLMAP .txt not UTF-8", "traceback", ["make-patches", "{t}/sc", "--out", "{t}/p.h5"], colmap_txt)

    def colmap_bin_name(t):
        shutil.copytree(S, t / "sc")
        b = (t / "sc/images.bin").read_bytes()
        i = b.find(b".png")
        (t / "sc/images.bin").write_bytes(b[: i - 1] + b"\xff" + b[i:])

    case("COLMAP .bin image name not UTF-8", "traceback", ["make-patches", "{t}/sc", "--out", "{t}/p.h5"], colmap_bin_name)

    # -- tracebacks: numbers
    case("extract --max-side 0", "traceback", ["extract", fx["frame0"], "--max-side", "0", "--out", "{t}/f.h5"])
    case("match-images --ratio -1", "traceback", ["match-images", fx["frame0"], fx["frame1"], "--ratio", "-1"])
    case("track --ratio -1", "traceback", ["track", fx["frames"], "--ratio", "-1", "--out", "{t}/t.h5"])
    case(
        "match --verify essential --fx 0",
        "traceback",
        ["match", F, "--exhaustive", "--verify", "essential", "--fx", "0", "--cx", "200", "--cy", "200", "--out", "{t}/m.h5"],
    )
    case(
        "match: h5 without descriptors",
        "traceback",
        ["match", "{t}/f.h5", "--exhaustive", "--out", "{t}/m.h5"],
        lambda t: _h5_edit(F, t / "f.h5", lambda f: [f[n].__delitem__("descriptors") for n in list(f) if "keypoints" in f[n]]),
    )
    case(
        "eval patches: h5 without track",
        "traceback",
        ["eval", "patches", "{t}/p.h5", "--models", "sift", "--json", "{t}/r.json"],
        lambda t: _h5_edit(fx["patches"], t / "p.h5", lambda f: f.__delitem__("track")),
    )
    for cmd in (
        ["extract", fx["frame0"], "--out", "{t}/file/f.h5"],
        ["match", F, "--exhaustive", "--out", "{t}/file/m.h5"],
        ["track", fx["frames"], "--features", "orb", "--out", "{t}/file/t.h5"],
        ["to-colmap", F, M, "--database", "{t}/file/db.db"],
        ["make-patches", S, "--out", "{t}/file/p.h5"],
        ["render", "--body", "bennu", "--n-images", "2", "--size", "64", "--out", "{t}/file/sc"],
        ["eval", "patches", fx["patches"], "--json", "{t}/file/r.json"],
        ["export", "didymosnet_pmp", "--out", "{t}/file/m.dnet"],
        ["match-images", fx["frame0"], fx["frame1"], "--json", "{t}/file/r.json"],
    ):
        case(f"{cmd[0]}: output's parent is a file", "traceback", cmd, lambda t: (t / "file").write_text("x"))
    case(
        "match-images --plot x.xyz",
        "traceback",
        ["match-images", fx["frame0"], fx["frame1"], "--features", "orb", "--plot", "{t}/x.xyz"],
    )
    for key, val in (
        ("lr", "abc"),
        ("lr", "-1"),
        ("batch_pairs", "0"),
        ("batch_pairs", "-5"),
        ("threads", "-1"),
        ("epochs", "abc"),
    ):
        case(
            f"train config {key}: {val}",
            "traceback",
            ["train", "{t}/c.yaml", "--run-dir", "{t}/run"],
            lambda t, key=key, val=val: (t / "c.yaml").write_text(
                f"model: didymosnet\ndata:\n  train: {fx['patches']}\ntrain:\n  {key}: {val}\n"
            ),
        )
    case(
        "train config val_pairs: 0",
        "traceback",
        ["train", "{t}/c.yaml", "--run-dir", "{t}/run"],
        lambda t: (t / "c.yaml").write_text(f"model: didymosnet\ndata:\n  train: {fx['patches']}\n  val_pairs: 0\n"),
    )
    for dev in ("bogus", "cuda"):
        case(
            f"train --device {dev}",
            "traceback",
            ["train", "{t}/c.yaml", "--run-dir", "{t}/run", "--device", dev],
            lambda t: (t / "c.yaml").write_text(f"model: didymosnet\ndata:\n  train: {fx['patches']}\n"),
        )

    def weights_as_ckpt(t):
        (t / "c.yaml").write_text(f"model: didymosnet_pmp\ndata:\n  train: {fx['patches']}\n")
        (t / "run").mkdir()
        shutil.copy(fx["weights"], t / "run/checkpoint.pt")

    case(
        "train --resume with a weights file as checkpoint",
        "traceback",
        ["train", "{t}/c.yaml", "--run-dir", "{t}/run", "--resume"],
        weights_as_ckpt,
    )
    for a, v in (("--fov", "0"), ("--fov", "nan"), ("--points-per-image", "-1"), ("--size", "100000")):
        case(f"render {a} {v}", "traceback", ["render", "--body", "bennu", "--n-images", "2", a, v, "--out", "{t}/sc"])
    case("make-patches --max-pairs -1", "traceback", ["make-patches", S, "--max-pairs", "-1", "--out", "{t}/p.h5"])
    case(
        "eval patches --max-perspective -1",
        "traceback",
        ["eval", "patches", fx["patches"], "--max-perspective", "-1", "--json", "{t}/r.json"],
    )
    case("demo --n-features -1", "traceback", ["demo", "--n-features", "-1", "--out", "{t}/demo"])
    case(
        "extract --weights: an empty .pt",
        "traceback",
        ["extract", fx["frame0"], "--features", "fast+didymosnet_pmp", "--weights", "{t}/e.pt", "--out", "{t}/f.h5"],
        lambda t: (t / "e.pt").write_bytes(b""),
    )

    def two_bytes(t):
        b = bytearray(fx["weights"].read_bytes())
        for i in (len(b) // 2, len(b) // 2 + 1):
            b[i] ^= 0x55
        (t / "w.pt").write_bytes(bytes(b))

    case(
        "extract --weights: shipped weights with 2 bytes changed",
        "traceback",
        ["extract", fx["frame0"], "--features", "fast+didymosnet_pmp", "--weights", "{t}/w.pt", "--out", "{t}/f.h5"],
        two_bytes,
    )

    # -- silently accepted nonsense
    for v in ("0", "-1"):
        case(f"extract --n-features {v}", "silent", ["extract", fx["frame0"], "--n-features", v, "--out", "{t}/f.h5"])
    for v in ("0", "-1", "nan"):
        case(
            f"match --ransac-px {v}",
            "silent",
            ["match", F, "--exhaustive", "--verify", "fundamental", "--ransac-px", v, "--out", "{t}/m.h5"],
        )
    for v in ("0", "-5"):
        case(
            f"to-colmap --fx {v}",
            "silent",
            ["to-colmap", F, M, "--database", "{t}/db.db", "--fx", v, "--cx", "200", "--cy", "200"],
        )
    for v in ("0", "-1"):
        case(
            f"train --epochs {v}",
            "silent",
            ["train", "{t}/c.yaml", "--run-dir", "{t}/run", "--epochs", v],
            lambda t: (t / "c.yaml").write_text(f"model: didymosnet\ndata:\n  train: {fx['patches']}\n"),
        )
    case("make-patches --max-px -1", "silent", ["make-patches", S, "--max-px", "-1", "--out", "{t}/p.h5"])
    case(
        "eval patches --models nosuch", "silent", ["eval", "patches", fx["patches"], "--models", "nosuch", "--json", "{t}/r.json"]
    )
    case(
        "eval patches: missing --weights-dir",
        "silent",
        ["eval", "patches", fx["patches"], "--models", "didymosnet", "--weights-dir", "{t}/none", "--json", "{t}/r.json"],
    )

    def nan_desc(f):
        for n in list(f):
            if "descriptors" in f[n]:
                d = f[n]["descriptors"][()].astype(np.float32)
                d[:] = np.nan
                del f[n]["descriptors"]
                f[n]["descriptors"] = d

    case(
        "match: NaN descriptors",
        "silent",
        ["match", "{t}/f.h5", "--exhaustive", "--out", "{t}/m.h5"],
        lambda t: _h5_edit(F, t / "f.h5", nan_desc),
    )
    case("to-colmap: a matches file given as features", "silent", ["to-colmap", M, M, "--database", "{t}/db.db"])
    return out


# ---------------------------------------------------------------------------------------------- running
def _lib_code(name: str, t: Path, fx: dict) -> list[str]:
    """A library call as a subprocess argv (cases that no command reaches directly)."""
    body = {
        "dnet_dim1": "h['dim'] = 1",
        "dnet_cout": "h['layers'][3]['cout'] = 16",
    }[name]
    code = f"""
import hashlib, json, sys
import numpy as np
from didymosnet.engine import Engine, format as fmt
from didymosnet.engine.export import export
from didymosnet.errors import UserError
p = export('didymosnet_pmp', {str(t / "m.dnet")!r}, weights={str(fx["weights"])!r})
data = p.read_bytes()
_, _, hl, pl = fmt._PRE.unpack_from(data)
h = json.loads(data[fmt._PRE.size:fmt._PRE.size + hl])
{body}
hb = json.dumps(h, separators=(',', ':')).encode()
body = fmt._PRE.pack(fmt.MAGIC, fmt.VERSION, len(hb), pl) + hb + data[fmt._PRE.size + hl:fmt._PRE.size + hl + pl]
p.write_bytes(body + hashlib.sha256(body).digest())
try:
    e = Engine.load(p)
    d = e.describe(np.zeros((64, 32, 32), np.uint8))
    print('described', d.shape)
except UserError as err:
    print('didymosnet: error:', err, file=sys.stderr)
    sys.exit(2)
"""
    return [PY, "-c", code]


def run_case(c: dict, fx: dict, work: Path) -> dict:
    t = Path(tempfile.mkdtemp(dir=work))
    try:
        if c["setup"]:
            c["setup"](t)
        before = {}
        for name in c["protect"]:
            p = t / name
            before[name] = hashlib.sha256(p.read_bytes()).hexdigest() if p.is_file() else None
        argv = (
            _lib_code(c["code"], t, fx)
            if c["code"]
            else [PY, "-m", "didymosnet", *[str(a).replace("{t}", str(t)) for a in c["argv"]]]
        )
        t0 = time.perf_counter()
        try:
            r = subprocess.run(
                argv, cwd=t, capture_output=True, text=True, timeout=TIMEOUT, env={**os.environ, "OMP_NUM_THREADS": "1"}
            )
            rc, err = r.returncode, r.stderr
        except subprocess.TimeoutExpired:
            rc, err = None, ""
        dt = time.perf_counter() - t0
        lost = [
            n
            for n, h in before.items()
            if h is not None and (not (t / n).is_file() or hashlib.sha256((t / n).read_bytes()).hexdigest() != h)
        ]
        lines = [x for x in err.strip().splitlines() if x.strip()]
        if rc is None:
            res = "hang"
        elif rc < 0 or (rc >= 128 and rc != 130):
            res = "crash"
        elif "Traceback (most recent call last)" in err:
            res = "traceback"
        elif lost:
            res = "data_lost"
        elif c["expect"] == "error":
            res = "clean" if rc == 2 else "silent"
        elif c["expect"] == "fail":  # refused: one line, exit 1 (the input reported) or 2
            res = "clean" if rc in (1, 2) and lines else "silent"
        elif c["expect"] == "batch":
            ok = rc == 1 and (t / "f.h5").is_file() and any("skipped" in x for x in lines)
            res = "clean" if ok else "silent"
        else:  # any: an error line or success, but no crash/traceback
            res = "clean" if rc in (0, 1, 2) else "silent"
        return {
            "id": c["id"],
            "class": c["cls"],
            "result": res,
            "rc": rc,
            "seconds": round(dt, 1),
            "stderr_tail": lines[-1][:200] if lines else "",
        }
    finally:
        shutil.rmtree(t, ignore_errors=True)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=Path(__file__).resolve().parent / "results" / "bad_inputs.json")
    ap.add_argument("--only", help="run only cases whose id contains this")
    a = ap.parse_args(argv)
    import didymosnet

    with tempfile.TemporaryDirectory() as td:
        work = Path(td)
        fx = build_fixtures(work / "fixtures")
        cs = [c for c in cases(fx) if not a.only or a.only in c["id"]]
        rows = []
        for i, c in enumerate(cs, 1):
            r = run_case(c, fx, work)
            rows.append(r)
            print(f"[{i:3d}/{len(cs)}] {r['result']:10s} {r['id']}  ({r['stderr_tail'][:90]})", flush=True)
    totals = {k: sum(r["result"] == k for r in rows) for k in ("clean", "traceback", "crash", "hang", "silent", "data_lost")}
    by_class = {}
    for r in rows:
        by_class.setdefault(r["class"], {}).setdefault(r["result"], 0)
        by_class[r["class"]][r["result"]] += 1
    print("totals:", json.dumps(totals))
    write_json(
        a.out,
        {
            "version_under_test": str(Path(didymosnet.__file__).parent),
            "cases": rows,
            "totals": totals,
            "by_class": by_class,
            "n_cases": len(rows),
            "command": "python benchmarks/bad_inputs.py " + " ".join(argv or sys.argv[1:]),
        },
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
