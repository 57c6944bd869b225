"""The trainer (paper, "Training Details"): Adam, lr 0.01, 512 pairs per batch, HyNet's
linear lr decay, the EDE k/t schedule stepped every epoch, pairs > 60° excluded.

A run directory holds ``config.yaml`` (resolved), ``metrics.csv`` and
``metrics.jsonl`` (one row per epoch: loss terms, validation FPR95, patches/s),
``checkpoint.pt`` (written atomically at every epoch end) and ``model.pt``
(versioned weights of the best validation FPR95, loadable with
:func:`didymosnet.models.load_weights`); with ``train.keep_epochs``, also
``epoch_NNN.pt``, the weights after every epoch, for selection on another set.

Determinism: epoch e draws its batches from ``rng([seed, e])`` and seeds torch
with (seed, e), so a run resumed from an epoch checkpoint reproduces the
uninterrupted run exactly (same thread count, same device).
"""

from __future__ import annotations

import csv
import json
import os
import time
from pathlib import Path

import numpy as np
import torch
import yaml
from tqdm import tqdm

from ..errors import UserError
from ..machine import machine_description
from ..models import build_model, prepare_patches, save_weights
from ..models.zoo import load_model, resolve_weights_path, warm_start
from ..nn.binary import set_binary_compute_dtype
from ..patches import PairSampler, PatchDataset
from ..patches.storage import ConcatPatches
from .config import resolve_config
from .losses import distillation_loss, total_loss
from ..metrics import sample_eval_pairs
from .validation import describe, validate

CHECKPOINT = "checkpoint.pt"
EPOCH_FILE = "epoch_{:03d}.pt"  # train.keep_epochs: the weights after each epoch (1-based)
METRIC_KEYS = [
    "epoch",
    "step",
    "lr",
    "loss",
    "triplet",
    "sos",
    "l2",
    "distill",
    "val_loss",
    "val_fpr95",
    "val_distinct",
    "val_bit_balance",
    "collapsed",
    "patches_per_s",
    "epoch_s",
    "wall_s",
]


class _TrackSubset:
    """The patches of a subset of tracks of a :class:`PatchDataset`, re-indexed 0..n−1."""

    def __init__(self, ds: PatchDataset, keep: np.ndarray):
        self.ds = ds
        self.index = np.flatnonzero(keep)
        self.track = ds.track[self.index]
        self.path = ds.path

    def perspective(self, i, j):
        return self.ds.perspective(self.index[i], self.index[j])

    def __getitem__(self, idx):
        return self.ds[self.index[np.asarray(idx)]]

    def __len__(self):
        return len(self.index)


def _device(name) -> torch.device:
    """``auto`` (CUDA when available, else CPU), ``cpu``, ``cuda`` or ``cuda:N``; UserError otherwise."""
    if name == "auto":
        return torch.device("cuda" if torch.cuda.is_available() else "cpu")
    try:
        dev = torch.device(str(name))
    except (RuntimeError, ValueError):
        raise UserError(f"unknown train.device {name!r}; valid: auto, cpu, cuda, cuda:N") from None
    if dev.type not in ("cpu", "cuda"):
        raise UserError(f"unsupported train.device {name!r}; valid: auto, cpu, cuda, cuda:N")
    if dev.type == "cuda" and not torch.cuda.is_available():
        raise UserError(f"train.device {name!r}: no CUDA device on this machine (use auto or cpu)")
    return dev


def _atomic_torch_save(obj, path: Path) -> None:
    tmp = path.with_name(path.name + ".tmp")
    torch.save(obj, tmp)
    os.replace(tmp, path)


def _split_tracks(track: np.ndarray, fraction: float, seed: int) -> np.ndarray:
    """Boolean mask of validation patches: whole tracks, a ``fraction`` of them."""
    uniq = np.unique(track)
    rng = np.random.default_rng([seed, 7919])
    val_tracks = uniq[rng.random(len(uniq)) < fraction]
    return np.isin(track, val_tracks)


def use_bf16(setting, device) -> bool:
    """Whether binary convs train in bfloat16: ``setting`` True/False, or "auto" = on CUDA, or on a
    CPU with native bf16 (AVX512-BF16 or AMX); emulated bf16 convolutions are far slower than fp32."""
    if setting not in (True, False, "auto"):
        raise UserError(f"config train.bf16_binary must be true, false or auto, got {setting!r}")
    if setting != "auto":
        return bool(setting)
    if torch.device(device).type == "cuda":
        return True
    cpu = getattr(torch, "cpu", None)
    if cpu is None:
        return False
    native = (getattr(cpu, name, lambda: False)() for name in ("_is_avx512_bf16_supported", "_is_amx_tile_supported"))
    return any(native)


class Trainer:
    """Train one zoo model on one patch dataset; see the module docstring for the run layout."""

    def __init__(self, conf: dict, run_dir, progress: bool = True):
        self.conf = resolve_config(conf)
        d = self.conf["data"]
        if isinstance(d["train"], (list, tuple)):
            d["train"] = [str(x) for x in d["train"]]
        elif d["train"] is not None:
            d["train"] = str(d["train"])
        if d["val"] is not None:
            d["val"] = str(d["val"])
        self.run_dir = Path(run_dir)
        self.progress = progress
        c, d = self.conf["train"], self.conf["data"]
        if not d["train"]:
            raise UserError("config has no data.train patch file")
        if c["threads"]:
            torch.set_num_threads(int(c["threads"]))
        self.device = _device(c["device"])
        files = d["train"] if isinstance(d["train"], list) else [d["train"]]
        self.ds = PatchDataset(files[0]) if len(files) == 1 else ConcatPatches([PatchDataset(f) for f in files])
        if d["val"]:
            self.train_set = _TrackSubset(self.ds, np.ones(len(self.ds), bool))
            self.val_ds = PatchDataset(d["val"])
            val_track, val_get, val_persp = self.val_ds.track, self.val_ds.__getitem__, self.val_ds.perspective
        else:
            is_val = _split_tracks(self.ds.track, d["val_fraction"], c["seed"])
            self.train_set = _TrackSubset(self.ds, ~is_val)
            vs = _TrackSubset(self.ds, is_val)
            val_track, val_get, val_persp = vs.track, vs.__getitem__, vs.perspective
        if d["max_patches"]:
            self.train_set = self._limit_tracks(int(d["max_patches"]), c["seed"])
        source = getattr(self.ds, "source", np.zeros(len(self.ds), np.int64))[self.train_set.index]
        self.sampler = PairSampler(
            self.train_set,
            batch_pairs=c["batch_pairs"],
            max_perspective=d["max_perspective"],
            seed=c["seed"],
            source=source,
            weights=d["weights"],
        )
        self.val_pairs = sample_eval_pairs(
            val_track, d["val_pairs"], seed=c["seed"], perspective_fn=val_persp, max_perspective=d["max_perspective"]
        )
        self.val_get = val_get
        self.val_track = val_track
        torch.manual_seed(c["seed"])
        self.model = build_model(self.conf["model"])
        self.init_report = None
        if self.conf["init"]["weights"]:
            self.init_report = warm_start(
                self.model, self.conf["init"]["weights"], head=self.conf["init"]["head"], seed=c["seed"]
            )
        self.model = self.model.to(self.device)
        self.teacher_desc = self._teacher_descriptors() if self.conf["distill"]["weight"] > 0 else None
        if c["channels_last"]:
            self.model = self.model.to(memory_format=torch.channels_last)
        self.bf16 = use_bf16(c["bf16_binary"], self.device)
        if self.bf16:
            set_binary_compute_dtype(self.model, torch.bfloat16)
        self._forward = torch.compile(self.model.forward_with_raw) if c["compile"] else self.model.forward_with_raw
        if c["optimizer"] != "adam":
            raise UserError(f"unknown optimizer {c['optimizer']!r}; valid: adam")
        self.opt = torch.optim.Adam(self.model.parameters(), lr=c["lr"], weight_decay=c["weight_decay"])
        self.steps_per_epoch = len(self.sampler)
        if c["max_steps_per_epoch"]:
            self.steps_per_epoch = min(self.steps_per_epoch, int(c["max_steps_per_epoch"]))
        if self.steps_per_epoch == 0:
            raise UserError(f"{d['train']}: not enough tracks for one batch of {c['batch_pairs']} pairs")
        total = self.steps_per_epoch * c["epochs"]
        decay = c["lr_decay"]
        if decay not in ("linear", "none"):
            raise UserError(f"unknown lr_decay {decay!r}; valid: linear, none")
        lam = (lambda s: max(0.0, 1.0 - s / total)) if decay == "linear" else (lambda s: 1.0)
        self.sched = torch.optim.lr_scheduler.LambdaLR(self.opt, lam)
        self.epoch = 0
        self.step = 0
        self.best = float("inf")
        self.wall = 0.0

    def _paper_loss(self, desc, raw, P: int) -> dict:
        """The paper's loss (triplet + SOS + L2, ``conf["loss"]``) of a batch whose first P rows are
        anchors and next P rows their positives."""
        lc = self.conf["loss"]
        return total_loss(
            desc[:P],
            desc[P:],
            raw[:P],
            raw[P:],
            binary=self.model.binary_descriptor,
            gamma=lc["gamma"],
            margin=lc["margin"],
            alpha=lc["alpha"],
            sos_k=lc["sos_k"],
        )

    def _teacher_descriptors(self) -> torch.Tensor:
        """Unit descriptors (N_train, Dt) of the frozen teacher for every training patch (computed once).

        A teacher with binary layers (DidymosNet) runs in the deploy engine (cosine ≥ 0.9999 to
        torch eval mode, tests/test_engine_equivalence.py; ~20× faster on CPU), others in torch."""
        dc = self.conf["distill"]
        from ..models import get_spec

        spec, w = get_spec(dc["teacher"]), resolve_weights_path(dc["weights"])
        if spec.binary_descriptor:
            raise UserError(f"distill.teacher must be a float-descriptor model, not {dc['teacher']!r}")
        if spec.has_binary_layers:  # the deploy engine, through the one describer layer
            from ..extractors import load_describer

            fn = load_describer(dc["teacher"], w, "engine", threads=max(1, torch.get_num_threads()), cache=False).describe
        else:
            teacher = load_model(dc["teacher"], weights=w).to(self.device)
            fn = lambda p: describe(teacher, p, device=self.device)
        idx = np.arange(len(self.train_set))
        out = [
            np.asarray(fn(self.train_set[idx[s : s + 8192]]), np.float32)
            for s in tqdm(range(0, len(idx), 8192), desc="teacher descriptors", disable=not self.progress, leave=False)
        ]
        return torch.from_numpy(np.concatenate(out)).to(self.device)

    def _limit_tracks(self, max_patches: int, seed: int) -> _TrackSubset:
        """A random subset of whole training tracks holding at most ``max_patches`` patches."""
        tr = self.train_set.track
        uniq, counts = np.unique(tr, return_counts=True)
        perm = np.random.default_rng([seed, 104729]).permutation(len(uniq))
        keep_tracks = uniq[perm][np.cumsum(counts[perm]) <= max_patches]
        keep = np.zeros(len(self.ds), bool)
        keep[self.train_set.index[np.isin(tr, keep_tracks)]] = True
        return _TrackSubset(self.ds, keep)

    # ---------------------------------------------------------------- state
    def state(self) -> dict:
        return {
            "model": self.model.state_dict(),
            "opt": self.opt.state_dict(),
            "sched": self.sched.state_dict(),
            "epoch": self.epoch,
            "step": self.step,
            "best": self.best,
            "wall": self.wall,
            "conf": json.dumps(self.conf, sort_keys=True),
        }

    def load_state(self, st: dict) -> None:
        if json.loads(st["conf"]) != json.loads(json.dumps(self.conf, sort_keys=True)):
            raise UserError(f"{self.run_dir}: the checkpoint was written with another config; use a new run directory")
        self.model.load_state_dict(st["model"], strict=True)
        self.opt.load_state_dict(st["opt"])
        self.sched.load_state_dict(st["sched"])
        self.epoch, self.step, self.best, self.wall = st["epoch"], st["step"], st["best"], st["wall"]

    def resume(self) -> bool:
        p = self.run_dir / CHECKPOINT
        if not p.is_file():
            return False
        try:
            st = torch.load(p, map_location=self.device, weights_only=True)
        except Exception as e:
            raise UserError(f"cannot read checkpoint {p}: {type(e).__name__}") from None
        keys = {"model", "opt", "sched", "epoch", "step", "best", "wall", "conf"}
        if not isinstance(st, dict) or not keys <= set(st):
            raise UserError(f"{p} is not a training checkpoint (a weights file? those load with --init)")
        try:
            self.load_state(st)
        except (RuntimeError, KeyError, ValueError, TypeError) as e:
            if isinstance(e, UserError):
                raise
            raise UserError(f"cannot resume from {p}: {type(e).__name__}: {str(e).splitlines()[0][:120]}") from None
        return True

    # ---------------------------------------------------------------- loop
    def _batch(self, ia, ib) -> torch.Tensor:
        x = prepare_patches(self.sampler.get(ia, ib)).to(self.device)
        if self.conf["train"]["channels_last"]:
            x = x.contiguous(memory_format=torch.channels_last)
        return x

    def train_epoch(self) -> dict:
        c = self.conf["train"]
        e, n = self.epoch, c["epochs"]
        torch.manual_seed(c["seed"] * 100003 + e)
        self.model.train()
        f = float(c["ede_from"])  # schedule position f + (1 − f)·e/n of its course
        self.model.set_epoch(f * n + (1.0 - f) * e, n)
        sums = {"loss": 0.0, "triplet": 0.0, "sos": 0.0, "l2": 0.0, "distill": 0.0}
        w_distill = float(self.conf["distill"]["weight"])
        t0 = time.perf_counter()
        P = c["batch_pairs"]
        it = self.sampler.batches(e)
        bar = tqdm(total=self.steps_per_epoch, desc=f"epoch {e + 1}/{n}", unit="step", disable=not self.progress, leave=False)
        k = 0
        for ia, ib in it:
            if k >= self.steps_per_epoch:
                break
            x = self._batch(ia, ib)
            desc, raw = self._forward(x)
            out = self._paper_loss(desc, raw, P)
            if self.teacher_desc is not None:
                t = self.teacher_desc[torch.from_numpy(np.concatenate([ia, ib])).to(self.device)]
                out["distill"] = distillation_loss(desc, t, binary=self.model.binary_descriptor)
                out["loss"] = out["loss"] + w_distill * out["distill"]
            else:
                out["distill"] = desc.new_zeros(())
            self.opt.zero_grad(set_to_none=True)
            out["loss"].backward()
            self.opt.step()
            self.sched.step()
            self.step += 1
            k += 1
            for key in sums:
                sums[key] += float(out[key].detach())
            el = time.perf_counter() - t0
            bar.update(1)
            bar.set_postfix(loss=f"{float(out['loss'].detach()):.3f}", pps=f"{k * 2 * P / el:.0f}")
        bar.close()
        dt = time.perf_counter() - t0
        row = {key: v / max(k, 1) for key, v in sums.items()}
        row.update(epoch=e + 1, step=self.step, lr=self.sched.get_last_lr()[0], patches_per_s=k * 2 * P / dt, epoch_s=dt)
        return row

    def validate(self) -> dict:
        """FPR95 (percent) and collapse statistics on the fixed validation pairs (see ``validation.validate``)."""
        i, j, lab = self.val_pairs
        return validate(self.model, self.val_get, i, j, lab, device=self.device)

    @torch.no_grad()
    def validation_loss(self, max_pairs: int = 512) -> float:
        """The training loss (eval mode) on a fixed batch of validation positive pairs."""
        i, j, lab = self.val_pairs
        pos = np.flatnonzero(lab == 1)[:max_pairs]
        # one pair per track, so in-batch negatives are true negatives
        _, first = np.unique(self.val_track[i[pos]], return_index=True)
        pos = pos[np.sort(first)]
        x = prepare_patches(np.concatenate([self.val_get(i[pos]), self.val_get(j[pos])])).to(self.device)
        was = self.model.training
        self.model.eval()
        desc, raw = self.model.forward_with_raw(x)
        self.model.train(was)
        P = len(pos)
        out = self._paper_loss(desc, raw, P)
        return float(out["loss"])

    def _log(self, row: dict) -> None:
        csv_path = self.run_dir / "metrics.csv"
        new = not csv_path.exists()
        with open(csv_path, "a", newline="") as f:
            w = csv.DictWriter(f, fieldnames=METRIC_KEYS)
            if new:
                w.writeheader()
            w.writerow({k: row.get(k) for k in METRIC_KEYS})
        with open(self.run_dir / "metrics.jsonl", "a") as f:
            f.write(json.dumps(row) + "\n")

    def _truncate_logs(self) -> None:
        """Drop log rows of epochs after the checkpoint (a killed run may have logged them)."""
        jl = self.run_dir / "metrics.jsonl"
        if not jl.exists():
            return
        rows = []
        for x in jl.read_text(errors="replace").splitlines():
            try:
                rows.append(json.loads(x))
            except ValueError:  # a line cut by the kill
                continue
        rows = [r for r in rows if isinstance(r, dict) and isinstance(r.get("epoch"), int) and r["epoch"] <= self.epoch]
        jl.write_text("".join(json.dumps(r) + "\n" for r in rows))
        csv_path = self.run_dir / "metrics.csv"
        with open(csv_path, "w", newline="") as f:
            w = csv.DictWriter(f, fieldnames=METRIC_KEYS)
            w.writeheader()
            for r in rows:
                w.writerow({k: r.get(k) for k in METRIC_KEYS})

    def fit(self, resume: bool = False) -> dict:
        """Train until the configured number of epochs; returns the last metrics row."""
        self.run_dir.mkdir(parents=True, exist_ok=True)
        ck = self.run_dir / CHECKPOINT
        if resume:
            self.resume()
            self._truncate_logs()  # also when killed before the first checkpoint
        elif ck.exists():
            raise UserError(f"{self.run_dir} already holds a run; pass --resume to continue it")
        else:
            for f in ("metrics.csv", "metrics.jsonl"):
                (self.run_dir / f).unlink(missing_ok=True)
        (self.run_dir / "config.yaml").write_text(yaml.safe_dump(self.conf, sort_keys=False))
        if self.init_report and self.progress and self.epoch == 0:
            r = self.init_report
            print(
                f"warm start from {r['source']} ({r['path']}): {len(r['copied'])} tensors copied, "
                f"{len(r['kept'])} head tensors kept fresh, {r['tau_reset']} TLU thresholds set to −1"
            )
        row = {}
        n = self.conf["train"]["epochs"]
        last = self.conf["train"]["stop_after"] or n
        while self.epoch < last:
            row = self.train_epoch()
            t = time.perf_counter()
            v = self.validate()
            row.update(
                val_fpr95=v["fpr95"], val_distinct=v["distinct"], val_bit_balance=v["bit_balance"], collapsed=v["collapsed"]
            )
            row["val_loss"] = self.validation_loss()
            self.wall += row["epoch_s"] + (time.perf_counter() - t)
            row["wall_s"] = self.wall
            self.epoch += 1
            if not row["collapsed"] and row["val_fpr95"] <= self.best:  # a collapsed epoch is never kept
                self.best = row["val_fpr95"]
                self.save_model(self.run_dir / "model.pt")
            if self.conf["train"]["keep_epochs"]:
                val = {k: row[k] for k in ("val_fpr95", "val_distinct", "val_bit_balance", "collapsed")}
                self.save_model(self.run_dir / EPOCH_FILE.format(self.epoch), epoch_val=val)
            self._log(row)
            _atomic_torch_save(self.state(), ck)
            if self.progress:
                print(
                    f"epoch {self.epoch}/{n}  loss {row['loss']:.4f}  val FPR95 {row['val_fpr95']:.2f}%  "
                    f"distinct {row['val_distinct']:.3f}  {row['patches_per_s']:.0f} patches/s"
                )
            if row["collapsed"]:
                print(
                    f"warning: epoch {self.epoch} collapsed: only {100 * row['val_distinct']:.1f} % of the "
                    "validation descriptors are distinct (not kept as model.pt)"
                )
        return row

    def save_model(self, path, epoch_val: dict | None = None) -> Path:
        """Write the current weights with the run's budget; ``epoch_val``: this epoch's validation, for epoch files."""
        c = self.conf
        meta = {
            "epochs_done": self.epoch,
            "epochs": c["train"]["epochs"],
            "steps": self.step,
            "train_patches": int(len(self.train_set)),
            "train_file": str(c["data"]["train"]),
            "batch_pairs": c["train"]["batch_pairs"],
            "wall_s": round(self.wall, 1),
            "best_val_fpr95": self.best,
            "machine": machine_description(),
            "config": json.dumps(c, sort_keys=True),
        }
        if epoch_val is not None:
            meta["epoch_val"] = json.dumps(epoch_val, sort_keys=True)
        was = self.model.training
        m = self.model.to(memory_format=torch.contiguous_format)
        path = save_weights(m.eval(), path, meta=meta)
        m.train(was)
        if self.conf["train"]["channels_last"]:
            self.model = self.model.to(memory_format=torch.channels_last)
        return path


def train(conf: dict, run_dir, resume: bool = False, progress: bool = True) -> dict:
    """Library entry point of ``didymosnet train``: returns the last epoch's metrics."""
    return Trainer(conf, run_dir, progress=progress).fit(resume=resume)
