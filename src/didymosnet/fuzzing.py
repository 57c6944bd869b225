"""Loader fuzzing: seeded mutations of valid files, each parsed in a child process.

Used by ``tests/test_fuzz.py`` (about a minute) and ``benchmarks/fuzz.py --minutes N``.

For every loader a valid seed file is made (:func:`make_seeds`); :func:`mutants` derives inputs
from it (random byte flips, truncation, inserted bytes, and structure-aware edits with the
checksum recomputed where the format has one). :func:`run_batch` feeds them to a child
process (``python -m didymosnet.fuzzing LOADER DIR``) that calls the real loader on each one
and prints one status line per input: ``ok``, ``user`` (a :class:`UserError`, the only
accepted failure) or ``foreign <ExceptionType>``. A signal (crash), a hang (the batch timeout)
or a foreign exception is a finding; the parent knows the input from the last line started.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

LOADERS = (
    "image",
    "frames",
    "fits",
    "dnet",
    "colmap_bin",
    "colmap_txt",
    "scene_json",
    "depth",
    "weights",
    "patch_h5",
    "features_h5",
    "config_yaml",
)


# ------------------------------------------------------------------------------------------ seeds
def make_seeds(root: Path) -> dict[str, Path]:
    """One small valid file (or folder) per loader under ``root``; returns {loader: path}."""
    import cv2

    root = Path(root)
    root.mkdir(parents=True, exist_ok=True)
    rng = np.random.default_rng(0)
    img = cv2.GaussianBlur(rng.integers(0, 256, (48, 40), dtype=np.uint8), (0, 0), 1.5)
    seeds = {}
    cv2.imwrite(str(root / "seed.png"), img)
    seeds["image"] = root / "seed.png"
    from PIL import Image

    frames = [Image.fromarray(img), Image.fromarray(255 - img)]
    frames[0].save(root / "seed.gif", save_all=True, append_images=frames[1:], duration=100)
    seeds["frames"] = root / "seed.gif"
    from astropy.io import fits

    fits.PrimaryHDU(img.astype(np.float32) / 255).writeto(root / "seed.fits", overwrite=True)
    seeds["fits"] = root / "seed.fits"
    seeds["dnet"] = _seed_dnet(root / "seed.dnet")
    seeds["colmap_bin"], seeds["colmap_txt"] = _seed_colmap(root)
    seeds["scene_json"] = root / "scene.json"
    seeds["scene_json"].write_text(json.dumps({"body": "bennu", "unit": "km", "sun": {"1": [1, 0, 0]}}))
    np.save(root / "seed_depth.npy", np.full((48, 40), 1.5, np.float32))
    seeds["depth"] = root / "seed_depth.npy"
    seeds["weights"] = _seed_weights(root / "seed.pt")
    seeds["patch_h5"] = _seed_patches(root / "seed_patches.h5")
    seeds["features_h5"] = _seed_features(root / "seed_feats.h5", img)
    (root / "seed.yaml").write_text(
        "model: didymosnet\ndata:\n  train: x.h5\n  val_pairs: 100\ntrain:\n  epochs: 2\n  lr: 0.001\n  batch_pairs: 64\n"
    )
    seeds["config_yaml"] = root / "seed.yaml"
    return seeds


def _seed_dnet(path: Path) -> Path:
    import torch

    from .engine.export import export_model
    from .models import build_model

    torch.manual_seed(0)
    return export_model(build_model("didymosnet_pmp").eval(), path)


def _seed_weights(path: Path) -> Path:
    import torch

    from .models import build_model, save_weights

    torch.manual_seed(0)
    return save_weights(build_model("didymosnet_pmp").eval(), path)


def _seed_colmap(root: Path) -> tuple[Path, Path]:
    from .scenes import colmap as C

    cams = {1: C.ColmapCamera(1, "PINHOLE", 40, 48, np.array([50.0, 50.0, 20.0, 24.0]))}
    xys = np.array([[10.5, 12.5], [20.5, 30.5]])
    imgs = {
        i: C.ColmapImage(
            i, np.array([1.0, 0, 0, 0]), np.array([0, 0, 5.0 + i]), 1, f"im{i}.png", xys, np.array([1, -1], np.int64)
        )
        for i in (1, 2)
    }
    pts = {
        1: C.ColmapPoint3D(
            1,
            np.array([0.1, 0.2, 0.3]),
            np.array([128, 128, 128], np.uint8),
            0.5,
            np.array([1, 2], np.int32),
            np.array([0, 0], np.int32),
        )
    }
    model = C.ColmapModel(cams, imgs, pts)
    b, t = root / "colmap_bin", root / "colmap_txt"
    b.mkdir(exist_ok=True)
    t.mkdir(exist_ok=True)
    C.write_model(model, b, ".bin")
    C.write_model(model, t, ".txt")
    return b, t


def _seed_patches(path: Path) -> Path:
    from .patches.storage import PatchWriter

    import h5py

    from .patches.storage import FORMAT, FORMAT_VERSION

    rng = np.random.default_rng(1)
    with h5py.File(path, "w") as f:
        w = PatchWriter(f, create=True)
        w.add_images(0, np.array([1, 2]), np.tile(np.eye(3), (2, 1, 1)), np.zeros((2, 3)), ["a.png", "b.png"])
        n = 6
        w.add_patches(
            rng.integers(0, 256, (n, 32, 32), dtype=np.uint8),
            track=np.repeat(np.arange(3), 2),
            image_index=np.tile([0, 1], 3),
            scene=np.zeros(n),
            image_id=np.tile([1, 2], 3),
            xy=rng.random((n, 2)).astype(np.float32) * 30,
            scale=np.ones(n, np.float32),
            angle=np.zeros(n, np.float32),
            gsd=np.ones(n, np.float32),
        )
        w.add_edges(a=np.array([0]), b=np.array([1]), residual=np.array([0.1]), perspective=np.array([5.0]))
        f.attrs.update({"format": FORMAT, "version": FORMAT_VERSION, "complete": True, "config": "{}", "stats": "{}"})
    return path


def _seed_features(path: Path, img) -> Path:
    from .extractors import get_extractor
    from .features import h5files

    ext = get_extractor("orb", n_features=40)
    with h5files.open_h5(path, "a") as f:
        h5files.write_header(f, "orb", ext.version)
        for name, im in (("a.png", img), ("b.png", np.ascontiguousarray(img[:, ::-1]))):
            ft = ext(im)
            h5files.write_features(
                f, name, ft.keypoints.xy, ft.keypoints.scale, ft.keypoints.score, ft.descriptors, (im.shape[1], im.shape[0])
            )
    return path


# --------------------------------------------------------------------------------------- mutants
def _bytes_mutant(data: bytes, rng) -> bytes:
    b = bytearray(data)
    kind = rng.integers(4)
    if kind == 0 and len(b):  # flip a few bytes
        for _ in range(int(rng.integers(1, 9))):
            b[int(rng.integers(len(b)))] = int(rng.integers(256))
    elif kind == 1 and len(b):  # truncate
        b = b[: int(rng.integers(len(b)))]
    elif kind == 2:  # insert bytes
        pos = int(rng.integers(len(b) + 1))
        b[pos:pos] = bytes(rng.integers(0, 256, int(rng.integers(1, 64)), dtype=np.uint8))
    else:  # overwrite a run with an extreme integer
        if len(b) >= 8:
            pos = int(rng.integers(len(b) - 4))
            b[pos : pos + 4] = int(rng.choice([0, 1, 0x7FFFFFFF, 0xFFFFFFFF, 0x80000000])).to_bytes(4, "little")
    return bytes(b)


_EXTREME = [0, -1, 1, 2, 7, 31, 33, 2**31 - 1, -(2**31), 10**12, 0.5, None, "x", [], {}]


def _json_mutant(obj, rng):
    """A copy of a JSON-able object with one leaf replaced by an extreme value (or a key dropped)."""
    import copy

    obj = copy.deepcopy(obj)
    paths = []

    def walk(o, p):
        if isinstance(o, dict):
            for k, v in o.items():
                paths.append(p + [k])
                walk(v, p + [k])
        elif isinstance(o, list):
            for i, v in enumerate(o):
                paths.append(p + [i])
                walk(v, p + [i])

    walk(obj, [])
    if not paths:
        return obj
    p = paths[int(rng.integers(len(paths)))]
    parent = obj
    for k in p[:-1]:
        parent = parent[k]
    if isinstance(parent, dict) and rng.random() < 0.2:
        del parent[p[-1]]
    else:
        parent[p[-1]] = _EXTREME[int(rng.integers(len(_EXTREME)))]
    return obj


def _dnet_structured(data: bytes, rng) -> bytes:
    """A .dnet whose header JSON has one field changed, re-serialised with a valid checksum."""
    import hashlib

    from .engine import format as fmt

    _, _, hlen, plen = fmt._PRE.unpack_from(data)
    hdr = json.loads(data[fmt._PRE.size : fmt._PRE.size + hlen].decode())
    payload = data[fmt._PRE.size + hlen : fmt._PRE.size + hlen + plen]
    hdr = _json_mutant(hdr, rng)
    h = json.dumps(hdr, separators=(",", ":")).encode()
    body = fmt._PRE.pack(fmt.MAGIC, fmt.VERSION, len(h), len(payload)) + h + payload
    return body + hashlib.sha256(body).digest()


def _h5_structured(path: Path, out: Path, rng) -> None:
    """Copy an HDF5 file with one dataset replaced by one of another shape or dtype (or removed)."""
    import shutil

    import h5py

    shutil.copy(path, out)
    with h5py.File(out, "a") as f:
        names = []
        f.visititems(lambda n, o: names.append(n) if isinstance(o, h5py.Dataset) else None)
        if not names:
            return
        names = [n for n in names if f[n].dtype.kind not in "OSU"]  # numeric datasets only
        if not names:
            return
        n = names[int(rng.integers(len(names)))]
        ds = f[n]
        a = ds[()]
        del f[n]
        k = rng.integers(5)
        if k == 0:
            return  # removed
        if k == 1 and a.ndim:
            a = a[: max(0, len(a) - int(rng.integers(1, 3)))]
        elif k == 2:
            a = a.astype(rng.choice([np.float64, np.int8, np.float16, np.int64]))
        elif k == 3:
            a = np.full(a.shape, np.nan) if a.dtype.kind == "f" else a.reshape(-1)
        else:
            a = np.zeros((3, 5, 7), np.float32)
        f.create_dataset(n, data=a)


def _yaml_mutant(text: str, rng) -> str:
    vals = ["abc", "-1", "0", "nan", "1e999", "[1, 2]", "{a: 1}", "null", "true", "\x00", "'\udcff'"]
    lines = text.splitlines()
    i = int(rng.integers(len(lines)))
    if ":" in lines[i] and not lines[i].rstrip().endswith(":"):
        key = lines[i].split(":")[0]
        lines[i] = f"{key}: {vals[int(rng.integers(len(vals)))]}"
    else:
        lines.insert(i, "  bogus_key: 1" if rng.random() < 0.5 else "\t:")
    return "\n".join(lines) + "\n"


def mutants(loader: str, seed_path: Path, out_dir: Path, n: int, seed: int = 0) -> list[Path]:
    """``n`` mutated inputs of ``loader`` written under ``out_dir``."""
    import shutil

    rng = np.random.default_rng([seed, LOADERS.index(loader)])
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    paths = []
    for k in range(n):
        if seed_path.is_dir():  # COLMAP models: mutate one of the three files
            d = out_dir / f"m{k:05d}"
            shutil.copytree(seed_path, d)
            files = sorted(p for p in d.iterdir() if p.is_file())
            f = files[int(rng.integers(len(files)))]
            if loader == "colmap_txt" and rng.random() < 0.3:
                f.write_bytes(f.read_bytes() + b"\xff\xfe bad \x80 text\n")  # non-UTF-8
            else:
                f.write_bytes(_bytes_mutant(f.read_bytes(), rng))
            paths.append(d)
            continue
        p = out_dir / f"m{k:05d}{seed_path.suffix}"
        data = seed_path.read_bytes()
        if loader == "dnet" and rng.random() < 0.5:
            p.write_bytes(_dnet_structured(data, rng))
        elif loader in ("patch_h5", "features_h5") and rng.random() < 0.5:
            _h5_structured(seed_path, p, rng)
        elif loader == "scene_json" and rng.random() < 0.5:
            p.write_text(json.dumps(_json_mutant(json.loads(data), rng)))
        elif loader == "config_yaml" and rng.random() < 0.6:
            p.write_text(_yaml_mutant(data.decode(), rng), errors="surrogateescape")
        elif loader == "fits" and rng.random() < 0.5:
            p.write_bytes(_fits_header_mutant(data, rng))
        else:
            p.write_bytes(_bytes_mutant(data, rng))
        paths.append(p)
    return paths


def _fits_header_mutant(data: bytes, rng) -> bytes:
    """A FITS file with one header card's value replaced (NAXISn huge, missing, BITPIX odd…)."""
    cards = [data[i : i + 80] for i in range(0, 2880, 80)]
    keys = [i for i, c in enumerate(cards) if c[:8].strip() in (b"NAXIS", b"NAXIS1", b"NAXIS2", b"BITPIX")]
    i = keys[int(rng.integers(len(keys)))]
    key = cards[i][:8]
    val = rng.choice([b"2147483647", b"0", b"-5", b"3", b"64", b"'abc'", b"99999"])
    card = key + b"= " + val.rjust(20) if rng.random() < 0.85 else b"COMMENT removed"
    cards[i] = card.ljust(80)[:80]
    return b"".join(cards) + data[2880:]


# ------------------------------------------------------------------------------------------ child
def _load(loader: str, path: Path) -> None:
    """Call the real loader(s) of ``loader`` on ``path``, using the result a little."""
    if loader == "image":
        from .features.io import read_gray

        read_gray(path)
    elif loader == "frames":
        from .features.io import read_frames

        read_frames(path)
    elif loader == "fits":
        from .features.io import read_gray

        read_gray(path)
    elif loader == "dnet":
        from .engine import Engine

        e = Engine.load(path)
        e.describe(np.random.default_rng(0).integers(0, 256, (3, 32, 32), dtype=np.uint8))
    elif loader in ("colmap_bin", "colmap_txt"):
        from .scenes.colmap import read_model

        read_model(path)
    elif loader == "scene_json":
        from .scenes.scene import Scene

        from .errors import UserError

        try:
            meta = json.loads(path.read_bytes().decode("utf-8"))
        except (UnicodeDecodeError, json.JSONDecodeError) as e:
            raise UserError(f"{path}: invalid JSON ({type(e).__name__})") from None
        Scene.check_meta(meta, path)
    elif loader == "depth":
        from .scenes.scene import load_depth_file

        load_depth_file(path)
    elif loader == "weights":
        from .models import build_model, load_weights

        load_weights(build_model("didymosnet_pmp"), path)
    elif loader == "patch_h5":
        from .patches import PatchDataset

        with PatchDataset(path) as ds:
            ds[np.arange(len(ds))]
            if len(ds) > 1:
                ds.perspective(np.array([0]), np.array([len(ds) - 1]))
    elif loader == "features_h5":
        from .features import h5files
        from .tools.matching import match_pair

        f = h5files.read_features(path)
        ims = list(f["images"].values())
        if len(ims) >= 2:
            a, b = ims[0], ims[1]
            match_pair(a["keypoints"], a["descriptors"], b["keypoints"], b["descriptors"], None, None, 5.0)
    elif loader == "config_yaml":
        from .train.config import load_config

        load_config(path)
    else:
        raise ValueError(loader)


def _child(loader: str, paths: list[Path]) -> int:
    import warnings

    from .errors import UserError

    warnings.simplefilter("ignore")
    for p in paths:
        print(f"start {p.name}", flush=True)
        try:
            _load(loader, p)
            res = "ok"
        except UserError:
            res = "user"
        except Exception as e:  # noqa: BLE001 - what we are looking for
            res = f"foreign {type(e).__name__}: {str(e).splitlines()[0][:100] if str(e) else ''}"
        print(f"done {p.name} {res}", flush=True)
    return 0


def run_batch(loader: str, paths: list[Path], timeout: float) -> dict:
    """Run ``paths`` through ``loader`` in one child process → counts and findings.

    ``findings``: [(input name, "crash SIG…" | "hang" | "foreign …")]. After a crash or a hang
    the remaining inputs are run in a new child."""
    counts = {"ok": 0, "user": 0, "foreign": 0, "crash": 0, "hang": 0}
    findings = []
    todo = list(paths)
    env = {**os.environ, "PYTHONFAULTHANDLER": "0", "OMP_NUM_THREADS": "1", "NUMBA_NUM_THREADS": "1"}
    while todo:
        listfile = todo[0].parent / f".batch_{loader}.txt"
        listfile.write_text("\n".join(str(p) for p in todo))
        t0 = time.monotonic()
        try:
            proc = subprocess.run(
                [sys.executable, "-m", "didymosnet.fuzzing", loader, str(listfile)],
                capture_output=True,
                text=True,
                timeout=timeout,
                env=env,
            )
            out, rc, hung = proc.stdout, proc.returncode, False
        except subprocess.TimeoutExpired as e:
            out = (e.stdout.decode() if isinstance(e.stdout, bytes) else e.stdout) or ""
            rc, hung = None, True
        started, finished = None, set()
        for line in out.splitlines():
            if line.startswith("start "):
                started = line[6:]
            elif line.startswith("done "):
                name, res = line[5:].split(" ", 1)
                finished.add(name)
                key = res.split(" ")[0]
                counts[key] += 1
                if key == "foreign":
                    findings.append((name, res))
        rest = [p for p in todo if p.name not in finished]
        if hung or (rc not in (0, None)):
            bad = started if started and started not in finished else (rest[0].name if rest else "?")
            kind = "hang" if hung else f"crash (exit {rc})"
            counts["hang" if hung else "crash"] += 1
            findings.append((bad, kind))
            rest = [p for p in rest if p.name != bad]
        elif rest:  # the child stopped early without a signal: count what it skipped as crashes
            counts["crash"] += len(rest)
            findings += [(p.name, "not run") for p in rest]
            rest = []
        todo = rest
        _ = t0
    return {"loader": loader, "inputs": len(paths), **counts, "findings": findings}


if __name__ == "__main__":  # the child: python -m didymosnet.fuzzing LOADER LISTFILE
    _loader, _list = sys.argv[1], Path(sys.argv[2])
    sys.exit(_child(_loader, [Path(x) for x in _list.read_text().splitlines() if x]))
