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
        "train": None,          # patch HDF5 file (didymosnet make-patches)
        "val": None,            # separate validation file; None: split val tracks off `train`
        "val_fraction": 0.05,   # fraction of tracks held out for validation when val is None
        "val_pairs": 5000,      # positive and as many negative pairs for the per-epoch FPR95
        "max_perspective": 60.0,  # degrees; pairs beyond are excluded (paper, "Training Details")
        "max_patches": None,    # use only the first N tracks' patches (budgeted runs)
    },
    "train": {
        "epochs": 200,
        "batch_pairs": 512,     # 512 pairs = batch of 1024 patches
        "lr": 0.01,
        "lr_decay": "linear",   # HyNet: linear decay to 0 over all steps; or "none"
        "optimizer": "adam",
        "weight_decay": 0.0,
        "seed": 0,
        "threads": None,        # torch intra-op threads; None: all cores
        "device": "auto",       # auto: cuda if available, else cpu
        "channels_last": True,
        "bf16_binary": True,    # binary convs in bfloat16 while training (±1 exact; CPU AMX / GPU)
        "compile": False,       # torch.compile the forward (≈2–3× on CPU, ~1 min to compile)
        "max_steps_per_epoch": None,  # budgeted runs: cap the steps of an epoch
    },
    "loss": {"margin": 1.2, "alpha": 2.0, "sos_k": 8, "gamma": 0.1},
}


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
    return _merge(DEFAULTS, _merge(c, overrides)) if overrides else c


def load_config(path) -> dict:
    path = Path(path)
    if not path.is_file():
        raise UserError(f"config file not found: {path}")
    try:
        data = yaml.safe_load(path.read_text()) or {}
    except yaml.YAMLError as e:
        raise UserError(f"cannot parse config {path}: {str(e).splitlines()[0]}") from None
    if not isinstance(data, dict):
        raise UserError(f"config {path} must be a YAML mapping")
    conf = resolve_config(data)
    base = path.parent
    for k in ("train", "val"):
        v = conf["data"][k]
        if v is not None and not Path(v).is_absolute() and (base / v).exists():
            conf["data"][k] = str((base / v).resolve())
    return conf
