"""Training configuration: paper defaults (paper, "Training Details"), merged with a YAML file.

Unknown keys are rejected with the list of valid ones, so a typo never runs
silently with a default.
"""

from __future__ import annotations

import copy
from pathlib import Path

import yaml

from ..errors import UserError

DEFAULTS: dict = {
    "model": "didymosnet",
    "data": {
        "train": None,  # patch HDF5 file (didymosnet make-patches), or a list of them
        "weights": None,  # with a list: share of each file in every batch (None: by track count)
        "val": None,  # separate validation file; None: split val tracks off `train`
        "val_fraction": 0.05,  # fraction of tracks held out for validation when val is None
        "val_pairs": 5000,  # positive and as many negative pairs for the per-epoch FPR95
        "max_perspective": 60.0,  # degrees; pairs beyond are excluded (paper, "Training Details")
        "max_patches": None,  # use only the first N tracks' patches (budgeted runs)
    },
    "train": {
        "epochs": 200,
        "batch_pairs": 512,  # 512 pairs = batch of 1024 patches
        "lr": 0.01,
        "lr_decay": "linear",  # HyNet: linear decay to 0 over all steps; or "none"
        "optimizer": "adam",
        "weight_decay": 0.0,
        "seed": 0,
        "threads": None,  # torch intra-op threads; None: all cores
        "device": "auto",  # auto: cuda if available, else cpu
        "channels_last": True,
        # binary convs in bfloat16 while training (±1 exact): "auto" = on a GPU or a CPU with bf16
        # instructions (AVX512-BF16 / AMX); a CPU without them emulates bf16 convs, far slower than fp32
        "bf16_binary": "auto",
        "compile": False,  # torch.compile the forward (≈2–3× on CPU, ~1 min to compile)
        "max_steps_per_epoch": None,  # budgeted runs: cap the steps of an epoch
        # where the EDE (k, t) schedule starts, as a fraction of its course: 0 = the paper's soft start
        # (t = 0.1); a fine-tuning run may start later so that its first gradients match a trained net's
        "ede_from": 0.0,
        # stop after this many epochs of the `epochs`-long lr / EDE schedule (None: run all of it); a
        # short run then follows exactly the first epochs of a longer one (leave-one-body-out runs)
        "stop_after": None,
        # also write every epoch's weights as RUN/epoch_NNN.pt (with that epoch's validation in the metadata),
        # so that a run can be selected afterwards on another validation set
        "keep_epochs": False,
    },
    "loss": {"margin": 1.2, "alpha": 2.0, "sos_k": 8, "gamma": 0.1},
    # Warm start (docs/training.md, "Binary nets"): copy every layer of a trained weights file
    # into the new model, except the descriptor head when its shape differs (DidymosNet's 128-D
    # head into DidymosNet±'s 256-bit one). "pretrained:NAME" is a shipped file.
    # head: "fresh" (random init) or "simhash" (± only: start as SimHash of the source's descriptor).
    "init": {"weights": None, "head": "fresh"},
    # Distillation from a float teacher (docs/training.md): loss += weight · mean over the batch's
    # pairs of (student distance − SimHash-expected distance of the teacher)²; 0 disables it.
    "distill": {"weight": 0.0, "teacher": "didymosnet", "weights": "pretrained:didymosnet"},
}

# (section, key) -> (type, lowest allowed, whether the lowest is allowed)
_RANGES = {
    ("train", "epochs"): (int, 1, True),
    ("train", "batch_pairs"): (int, 2, True),
    ("train", "lr"): (float, 0.0, False),
    ("train", "weight_decay"): (float, 0.0, True),
    ("train", "threads"): (int, 1, True),
    ("train", "max_steps_per_epoch"): (int, 1, True),
    ("train", "ede_from"): (float, 0.0, True),
    ("train", "stop_after"): (int, 1, True),
    ("train", "seed"): (int, 0, True),
    ("data", "val_pairs"): (int, 1, True),
    ("data", "val_fraction"): (float, 0.0, False),
    ("data", "max_perspective"): (float, 0.0, False),
    ("data", "max_patches"): (int, 1, True),
    ("loss", "margin"): (float, 0.0, True),
    ("loss", "alpha"): (float, 0.0, True),
    ("loss", "sos_k"): (int, 1, True),
    ("loss", "gamma"): (float, 0.0, True),
    ("distill", "weight"): (float, 0.0, True),
}


# (section or None for the top level, key) -> the values allowed (a type: any value of it)
_CHOICES = {
    (None, "model"): str,
    ("train", "compile"): (True, False),
    ("train", "channels_last"): (True, False),
    ("train", "keep_epochs"): (True, False),
    ("train", "bf16_binary"): (True, False, "auto"),
    ("train", "lr_decay"): ("linear", "none"),
    ("train", "optimizer"): ("adam",),
    ("train", "device"): str,
    ("init", "head"): ("fresh", "simhash"),
    ("distill", "teacher"): str,
}


def _check_choices(c: dict) -> None:
    for (sec, key), ok in _CHOICES.items():
        v = c[key] if sec is None else c[sec][key]
        where = key if sec is None else f"{sec}.{key}"
        if isinstance(ok, type):
            if not isinstance(v, ok) or not v:
                raise UserError(f"config {where} must be a name, got {v!r}")
        elif not any(v is o or (isinstance(o, str) and v == o) for o in ok):
            raise UserError(f"config {where} must be one of {', '.join(str(o).lower() for o in ok)}, got {v!r}")
    for sec in ("init", "distill"):
        w = c[sec]["weights"]
        if w is not None and not isinstance(w, (str, Path)):
            raise UserError(f"config {sec}.weights must be a file or pretrained:NAME, got {w!r}")


def _check_values(c: dict) -> None:
    """One-line UserError for a config value of the wrong type or out of range."""
    _check_choices(c)
    for (sec, key), (typ, lo, lo_ok) in _RANGES.items():
        v = c[sec][key]
        if v is None:
            continue
        if isinstance(v, bool) or not isinstance(v, (int, float)) or (typ is int and not float(v).is_integer()):
            raise UserError(f"config {sec}.{key} must be {'an integer' if typ is int else 'a number'}, got {v!r}")
        if v != v or v < lo or (v == lo and not lo_ok):
            raise UserError(f"config {sec}.{key} must be {'≥' if lo_ok else '>'} {lo}, got {v!r}")
    tr, w = c["data"]["train"], c["data"]["weights"]
    if isinstance(tr, (list, tuple)):
        if not tr or not all(isinstance(x, (str, Path)) for x in tr):
            raise UserError(f"config data.train must be a file or a non-empty list of files, got {tr!r}")
    elif tr is not None and not isinstance(tr, (str, Path)):
        raise UserError(f"config data.train must be a file or a list of files, got {tr!r}")
    if w is not None:
        n = len(tr) if isinstance(tr, (list, tuple)) else 1
        if (
            not isinstance(w, (list, tuple))
            or len(w) != n
            or not all(isinstance(x, (int, float)) and not isinstance(x, bool) and x >= 0 for x in w)
            or sum(w) <= 0
        ):
            raise UserError(
                f"config data.weights must be {n} non-negative numbers (one per data.train file), not all 0; got {w!r}"
            )
    if c["train"]["ede_from"] >= 1:
        raise UserError(f"config train.ede_from must be < 1, got {c['train']['ede_from']!r}")
    sa = c["train"]["stop_after"]
    if sa is not None and sa > c["train"]["epochs"]:
        raise UserError(f"config train.stop_after must be ≤ train.epochs ({c['train']['epochs']}), got {sa!r}")
    if c["data"]["val_fraction"] >= 1:
        raise UserError(f"config data.val_fraction must be < 1, got {c['data']['val_fraction']!r}")


def _merge(base: dict, over: dict, path: str = "") -> dict:
    out = copy.deepcopy(base)
    for k, v in (over or {}).items():
        if k not in base:
            where = path.rstrip(".") or "top level"
            raise UserError(f"unknown config key {path}{k!r} ({where}); valid: {', '.join(base)}")
        if isinstance(base[k], dict):
            if not isinstance(v, dict):
                raise UserError(f"config key {path}{k} must be a mapping")
            out[k] = _merge(base[k], v, f"{path}{k}.")
        else:
            out[k] = v
    return out


def resolve_config(conf: dict | None = None, **overrides) -> dict:
    """Paper defaults ← ``conf`` ← ``overrides`` (nested dicts)."""
    c = _merge(DEFAULTS, conf or {})
    c = _merge(DEFAULTS, _merge(c, overrides)) if overrides else c
    _check_values(c)
    return c


def load_config(path) -> dict:
    path = Path(path)
    if not path.is_file():
        raise UserError(f"config file not found: {path}")
    try:
        data = yaml.safe_load(path.read_bytes().decode("utf-8")) or {}
    except UnicodeDecodeError:
        raise UserError(f"config {path} is not UTF-8 text") from None
    except yaml.YAMLError as e:
        raise UserError(f"cannot parse config {path}: {str(e).splitlines()[0]}") from None
    if not isinstance(data, dict):
        raise UserError(f"config {path} must be a YAML mapping")
    conf = resolve_config(data)
    base = path.parent

    def rel(v):
        if isinstance(v, str) and not v.startswith("pretrained:") and not Path(v).is_absolute() and (base / v).exists():
            return str((base / v).resolve())
        return v

    for sec, k in (("data", "train"), ("data", "val"), ("init", "weights"), ("distill", "weights")):
        v = conf[sec][k]
        conf[sec][k] = [rel(x) for x in v] if isinstance(v, list) else rel(v)
    return conf
