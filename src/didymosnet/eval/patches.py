"""Patch matching benchmark: FPR95 per (test dataset, model) and the cross-body table (paper Table 1).

Protocol (paper, "Patch Matching"; Brown et al. 2010): from a patch file draw ``n_pairs``
matching pairs (two patches of one track, perspective change ≤ the file's own limit,
``config["max_perspective"]``, 60° for the standard recipe) and ``n_pairs`` non-matching
pairs (patches of two different tracks) with a fixed seed (:func:`sample_eval_pairs`);
describe every patch; FPR95 is the fraction of non-matching pairs whose descriptor distance
is within the distance that accepts 95 % of the matching pairs (:func:`metrics.fpr95`),
reported in percent. Distances: L2 for float descriptors; binary (±1) descriptors use L2 of
the ±1 vectors, a monotonic function of the Hamming distance, so FPR95 is the Hamming one.

SIFT on patches (the ``sift`` row): OpenCV ``SIFT.compute`` on each 32×32 patch with one
keypoint at the patch centre (15.5, 15.5), angle 0 (patches are already rotated to the
keypoint orientation) and ``size = 2·η_p`` where η_p = 32 / 16 = 2 patch pixels: a SIFT
patch covers 16η of the image (the 16η convention of :mod:`didymosnet.features.cut`) and
OpenCV's ``size`` is the diameter 2σ (:mod:`didymosnet.features.detect`). So the 4×4-cell
descriptor window (12σ = 24 px) lies inside the patch, as when SIFT describes the
keypoint in the full image, except that the image context outside the 16η square is
missing and the gradients come from the resampled patch. Descriptors are L2-normalised.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import UserError
from ..outputs import file_sha16
from ..metrics import fpr95
from .output import write_results

SIFT_PATCH_ETA = 32 / 16  # η of a 16η patch resampled to 32 px, in patch pixels
SIMHASH_BITS = 256  # the `simhash` row: as many bits as DidymosNet± / ±′
FLOAT_MODELS = ("sift", "hynet", "baseline", "didymosnet")  # table order; others appended


def sift_describe_patches(patches: np.ndarray) -> np.ndarray:
    """SIFT descriptors (N, 128) float32, unit L2, of uint8 patches (N, 32, 32) (module docstring)."""
    import cv2

    patches = np.asarray(patches, np.uint8)
    out = np.zeros((len(patches), 128), np.float32)
    if len(patches) == 0:
        return out
    h, w = patches.shape[1:]
    sift = cv2.SIFT_create()
    kp = [cv2.KeyPoint((w - 1) / 2.0, (h - 1) / 2.0, 2.0 * SIFT_PATCH_ETA * w / 32, 0.0, 1.0, 0)]
    for n, p in enumerate(patches):
        _, d = sift.compute(np.ascontiguousarray(p), kp)
        if d is not None and len(d):
            out[n] = d[0]
    out /= np.maximum(np.linalg.norm(out, axis=1, keepdims=True), 1e-12)
    return out


@dataclass
class PatchModel:
    """A descriptor for patches: ``name`` (zoo name or ``sift``), ``describe(patches) -> (N, D)``
    float, ``weights`` (path or None), ``train_body`` (None = unknown / not learned), ``binary``."""

    name: str
    describe: object
    weights: Path | None = None
    train_body: str | None = None
    binary: bool = False
    mflops: float | None = None

    @property
    def weights_sha(self) -> str | None:
        return None if self.weights is None else file_sha16(self.weights)


def _body_from_meta(meta: dict) -> str | None:
    """Training body from weights metadata (``train_body`` or the patch file's ``bodies`` attr / name)."""
    if meta.get("train_body"):
        return str(meta["train_body"])
    f = meta.get("train_file")
    if not f:
        return None
    if str(f).startswith("["):  # a mixture of patch files (the trainer stores the list's repr)
        import ast

        try:
            files = [str(x) for x in ast.literal_eval(str(f))]
        except (ValueError, SyntaxError):
            files = []
        bodies = {_body_from_meta({"train_file": x}) for x in files}
        return bodies.pop() if len(bodies) == 1 else ("all" if bodies else None)
    p = Path(str(f))
    if p.is_file():
        try:
            import h5py

            with h5py.File(p, "r") as h:
                b = h.attrs.get("bodies")
            if b is not None:
                b = json.loads(b) if isinstance(b, str) and b.startswith("[") else b
                b = list(np.atleast_1d(b))
                if len(b) == 1:
                    return str(b[0].decode() if isinstance(b[0], bytes) else b[0])
        except Exception:  # noqa: BLE001 - fall back to the file name
            pass
    return p.name.split("_")[0]


def dataset_body(ds) -> str:
    """The body of a patch dataset (``bodies`` attribute, else the file-name prefix)."""
    b = ds.attrs.get("bodies")
    if b is not None:
        if isinstance(b, (bytes, str)):
            b = b.decode() if isinstance(b, bytes) else b
            try:
                b = json.loads(b)
            except ValueError:
                b = [b]
        b = [x.decode() if isinstance(x, bytes) else str(x) for x in np.atleast_1d(b)]
        if len(b):
            return "+".join(dict.fromkeys(b))  # one entry per scene: a merged file repeats its body
    return ds.path.name.split("_")[0]


def simhash(desc: np.ndarray, bits: int = SIMHASH_BITS, seed: int = 0) -> np.ndarray:
    """SimHash (Charikar 2002) of float descriptors (N, D): sign(desc · G) ∈ {−1, +1} (N, bits),
    G a (D, bits) standard Gaussian matrix drawn with ``seed``. No training: the baseline any
    trained binary descriptor must beat."""
    from ..models.zoo import simhash_matrix

    g = simhash_matrix(desc.shape[1], bits, seed)
    return np.where(np.asarray(desc, np.float32) @ g >= 0, 1.0, -1.0).astype(np.float32)


def load_patch_model(
    name: str, weights=None, weights_dir=None, train_body: str | None = None, backend: str | None = None
) -> PatchModel:
    """``sift``, ``simhash`` or a zoo model with weights (``weights`` file, else ``weights_dir/<name>.pt``).

    ``simhash``: :func:`simhash` (256 bits, seed 0) of the float ``didymosnet`` descriptors of
    the same weights directory (or of ``weights``).

    ``backend``: "engine" (default for nets with binary layers: the deploy runtime, much
    faster on CPU) or "torch" (eval mode). UserError when a learned model has no weights:
    FPR95 of random weights is never reported.
    """
    if name == "sift":
        return PatchModel("sift", sift_describe_patches)
    if name == "simhash":
        base = load_patch_model("didymosnet", weights, weights_dir, train_body, backend)
        return PatchModel(
            "simhash",
            lambda p: simhash(np.asarray(base.describe(p), np.float32)),
            base.weights,
            base.train_body,
            True,
            base.mflops,
        )
    import os

    from ..extractors import load_describer
    from ..defaults import WEIGHTS_DIR, resolve_shipped

    from ..models import get_spec

    spec = get_spec(name)  # UserError listing the models on a bad name
    path = resolve_shipped(weights) if weights else Path(weights_dir or WEIGHTS_DIR) / f"{name}.pt"
    if not path.is_file():
        raise UserError(f"no weights for {name!r}: {path} not found (pass --weights or --weights-dir)")
    if backend in (None, "engine") and not spec.has_binary_layers:
        backend = "torch"  # the engine is for nets with binary layers
    d = load_describer(name, path, backend, threads=os.cpu_count() or 1, cache=False)
    if d.backend == "torch":
        import torch

        torch.set_num_threads(max(1, torch.get_num_threads()))
    return PatchModel(
        name, d.describe_pm1, path, train_body or _body_from_meta(d.meta), d.binary, _model_info(name).get("mflops")
    )


def _model_info(name: str) -> dict:
    """``binary`` and ``mflops`` of a zoo model (no weights needed); {} for an unknown name."""
    if name == "simhash":
        return {**_model_info("didymosnet"), "binary": True}
    try:
        from ..complexity import count
        from ..models import build_model, get_spec

        return {"binary": bool(get_spec(name).binary_descriptor), "mflops": float(count(build_model(name)).mflops)}
    except UserError:
        return {}


def eval_pairs(ds, n_pairs: int = 50_000, seed: int = 0, max_perspective: float | None = None):
    """The benchmark's pairs of one dataset → (i, j, label, limit °); see the module docstring."""
    from ..metrics import sample_eval_pairs

    lim = float(max_perspective if max_perspective is not None else ds.config.get("max_perspective", 60.0))
    i, j, lab = sample_eval_pairs(ds.track, n_pairs, seed, ds.perspective, lim)
    return i, j, lab, lim


def pair_distances_of(ds, model: PatchModel, i: np.ndarray, j: np.ndarray) -> np.ndarray:
    """Descriptor distances (len(i),) of patch pairs (i, j) of ``ds`` under ``model``."""
    from ..metrics import pair_distances

    uniq, inv = np.unique(np.concatenate([i, j]), return_inverse=True)
    desc = np.asarray(model.describe(ds[uniq]), np.float32)
    return pair_distances(desc, inv[: len(i)], inv[len(i) :])


def evaluate_dataset(ds, model: PatchModel, n_pairs: int = 50_000, seed: int = 0, max_perspective: float | None = None) -> dict:
    """FPR95 (percent) of ``model`` on one :class:`PatchDataset` (module docstring)."""
    i, j, lab, lim = eval_pairs(ds, n_pairs, seed, max_perspective)
    d = pair_distances_of(ds, model, i, j)
    return {
        "dataset": str(ds.path),
        "body": dataset_body(ds),
        "model": model.name,
        "fpr95": 100.0 * fpr95(d, lab),
        "n_pairs": int(len(lab)),
        "n_pos": int(lab.sum()),
        "n_neg": int(len(lab) - lab.sum()),
        "max_perspective": lim,
        "seed": seed,
        "weights": None if model.weights is None else str(model.weights),
        "weights_sha": model.weights_sha,
        "train_body": model.train_body,
        "binary": model.binary,
        "mflops": model.mflops,
    }


def evaluate_patches(
    datasets,
    models,
    weights=None,
    weights_dir=None,
    train_body=None,
    n_pairs: int = 50_000,
    seed: int = 0,
    max_perspective: float | None = None,
    cross_body: bool = True,
    log=None,
    backend: str | None = None,
) -> dict:
    """FPR95 of every model on every dataset → ``{"results": [...], "skipped": [...], "config", "machine"}``.

    ``weights`` (one file) only with a single learned model. With ``cross_body`` a learned
    model is not tested on its own training body (paper: "trained on one dataset and
    tested on the remaining"); such cells go to ``skipped`` with the reason.
    Models without weights are listed in ``unavailable`` and reported as such, never scored.
    ``backend``: see :func:`load_patch_model` (None = engine for nets with binary layers).
    """
    from ..patches import PatchDataset

    from ..models import get_spec

    learned = [m for m in models if m not in ("sift", "simhash")]
    if weights and len(learned) > 1:
        raise UserError("--weights names one file; use --weights-dir for several models")
    if weights and not learned and "simhash" not in models:
        raise UserError("--weights is for a learned model (or simhash's float net); sift has no weights")
    for m in learned:
        get_spec(m)  # an unknown name is an error, not an "n/a" row
    if weights_dir is not None and not Path(weights_dir).is_dir():
        raise UserError(f"--weights-dir {weights_dir} is not a folder")
    if not models:
        raise UserError("no models to evaluate")
    loaded, unavailable = [], []
    for m in models:
        try:
            loaded.append(load_patch_model(m, weights, weights_dir, train_body, backend=backend))
        except UserError as e:
            if weights or m == "sift":
                raise
            unavailable.append({"model": m, "available": False, "reason": str(e), **_model_info(m)})
    results, skipped = [], []
    for path in datasets:
        with PatchDataset(path) as ds:
            body = dataset_body(ds)
            for m in loaded:
                if cross_body and m.train_body is not None and m.train_body == body:
                    skipped.append({"dataset": str(path), "model": m.name, "reason": f"trained on {body}"})
                    continue
                r = evaluate_dataset(ds, m, n_pairs, seed, max_perspective)
                if log:
                    log(f"{Path(path).name} {m.name}: FPR95 {r['fpr95']:.2f} % ({r['n_pairs']} pairs)")
                results.append(r)
    config = {
        "datasets": [str(p) for p in datasets],
        "models": list(models),
        "n_pairs": n_pairs,
        "seed": seed,
        "max_perspective": max_perspective,
        "cross_body": cross_body,
        "train_body": train_body,
        "backend": backend or "default (engine for binary-layer nets)",
        "weights": None if weights is None else str(weights),
        "weights_dir": None if weights_dir is None else str(weights_dir),
    }
    return {"results": results, "skipped": skipped, "unavailable": unavailable, "config": config, "machine": machine()}


def machine() -> str:
    """One line naming the host CPU and library versions."""
    import cv2  # noqa: F401  (so its version is listed)

    from ..machine import machine_description

    return machine_description()


def format_table(res: dict, title: str | None = None) -> str:
    """Table 1 layout as Markdown: rows = models (full-precision, then binary), one column per
    (test body, training body), an MFLOPs column. ``—`` = not evaluated (own training body)."""
    rows = res["results"]
    bodies = sorted({r["body"] for r in rows})
    cols = []  # (test body, train body)
    for b in bodies:
        trains = sorted({r["train_body"] or "" for r in rows if r["body"] == b and r["model"] != "sift"})
        cols += [(b, t) for t in trains] or [(b, "")]
    models = sorted(
        {r["model"] for r in rows} | {u["model"] for u in res.get("unavailable", [])},
        key=lambda m: (FLOAT_MODELS.index(m) if m in FLOAT_MODELS else len(FLOAT_MODELS), m),
    )
    unavailable = {u["model"]: {**_model_info(u["model"]), **u} for u in res.get("unavailable", [])}
    binary = {r["model"]: r["binary"] for r in rows} | {m: u.get("binary", False) for m, u in unavailable.items()}
    mflops = {r["model"]: r["mflops"] for r in rows} | {m: u.get("mflops") for m, u in unavailable.items()}
    head = "| Model | " + " | ".join(f"{b}" + (f" (train {t})" if t else "") for b, t in cols) + " | MFLOPs |"
    lines = ([f"**{title}**", ""] if title else []) + [
        "FPR95 (%) per test body; the training body in parentheses. Lower is better.",
        "",
        head,
        "|" + "---|" * (len(cols) + 2),
    ]
    for group, flag in (("Full-precision descriptors", False), ("Binary descriptors", True)):
        ms = [m for m in models if binary[m] == flag]
        if not ms:
            continue
        lines.append(f"| **{group}** |" + " |" * (len(cols) + 1))
        for m in ms:
            cells = []
            for b, t in cols:
                if m in unavailable:
                    cells.append("n/a")
                    continue
                hit = [r for r in rows if r["model"] == m and r["body"] == b and (m == "sift" or (r["train_body"] or "") == t)]
                cells.append(f"{hit[0]['fpr95']:.2f}" if hit else "—")
            mf = mflops[m]
            lines.append(f"| {m} | " + " | ".join(cells) + f" | {'—' if mf is None else f'{mf:.2f}'} |")
    if res.get("unavailable"):
        lines += ["", "n/a: no weights available for " + ", ".join(u["model"] for u in res["unavailable"]) + "."]
    return "\n".join(lines) + "\n"


def main(datasets, models, json_out=None, table_out=None, **kw) -> dict:
    """Library entry point of ``didymosnet eval patches``: evaluate, write JSON / Markdown."""
    res = evaluate_patches(datasets, models, **kw)
    write_results(res, format_table, json_out, table_out)
    return res
