"""Complexity accounting of the zoo models (paper Table 1 "MFLOPs", Table 3 "Model Size").

Counted by walking the real modules with forward hooks on one 1×1×32×32 patch,
never from a table. Conventions (documented in docs/models.md):

* **FLOPs per descriptor**: 1 FLOP per full-precision multiply-accumulate,
  1/64 FLOP per binary multiply-accumulate (the paper's 1 BOP = 1/64 FLOP,
  after Liu et al. 2018 and Rastegari et al. 2016), 4 FLOPs per element for an
  FRN (square, mean, normalise, affine) and 1 per element for a TLU, so 5 per
  FRN+TLU pair. The final BatchNorm (affine=False) folds into the head conv's
  bias or the sign() threshold at deploy time and costs 0; bias adds are
  ignored, as is customary.
* **Size**: full-precision parameters and persistent buffers at 32 bits, binary
  conv weights at 1 bit; KiB = 1024 bytes.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import torch
from torch import nn

from .models import PATCH_SIZE, build_model, list_models
from .nn import FRN, TLU, BinaryConv2d

BOP_PER_FLOP = 64
FRN_FLOPS_PER_ELEMENT = 4
TLU_FLOPS_PER_ELEMENT = 1


@dataclass
class Complexity:
    name: str
    params: int
    binary_params: int
    size_kb: float
    mflops: float
    descriptor: str
    fp_macs: int
    binary_macs: int
    norm_flops: int


def count(model: nn.Module, name: str | None = None) -> Complexity:
    """Count parameters, size and FLOPs of ``model`` for one 32×32 patch."""
    fp_macs = bin_macs = norm_flops = 0
    hooks = []

    def conv_hook(mod, inp, out):
        nonlocal fp_macs, bin_macs
        macs = out.numel() * (mod.in_channels // mod.groups) * mod.kernel_size[0] * mod.kernel_size[1]
        if isinstance(mod, BinaryConv2d):
            bin_macs += macs
        else:
            fp_macs += macs

    def norm_hook(mod, inp, out):
        nonlocal norm_flops
        norm_flops += out.numel() * (FRN_FLOPS_PER_ELEMENT if isinstance(mod, FRN) else TLU_FLOPS_PER_ELEMENT)

    for m in model.modules():
        if isinstance(m, nn.Conv2d):
            hooks.append(m.register_forward_hook(conv_hook))
        elif isinstance(m, (FRN, TLU)):
            hooks.append(m.register_forward_hook(norm_hook))
    was_training = model.training
    model.eval()
    try:
        with torch.no_grad():
            p = next(model.parameters())
            out = model(torch.rand(1, 1, PATCH_SIZE, PATCH_SIZE, device=p.device, dtype=p.dtype))
    finally:
        for h in hooks:
            h.remove()
        model.train(was_training)

    binary_weight_ids = {id(m.weight) for m in model.modules() if isinstance(m, BinaryConv2d)}
    params = binary_params = 0
    bits = 0
    for prm in model.parameters():
        n = prm.numel()
        params += n
        if id(prm) in binary_weight_ids:
            binary_params += n
            bits += n
        else:
            bits += 32 * n
    for mod in model.modules():
        for bname, buf in mod.named_buffers(recurse=False):
            if bname not in mod._non_persistent_buffers_set:
                bits += 32 * buf.numel()
    flops = fp_macs + bin_macs / BOP_PER_FLOP + norm_flops
    binary = bool(getattr(model, "binary_descriptor", False))
    return Complexity(
        name=name or getattr(model, "name", type(model).__name__),
        params=params,
        binary_params=binary_params,
        size_kb=bits / 8 / 1024,
        mflops=flops / 1e6,
        descriptor=f"binary{out.shape[1]}" if binary else f"float{out.shape[1]}",
        fp_macs=fp_macs,
        binary_macs=bin_macs,
        norm_flops=norm_flops,
    )


def zoo_complexity(names: list[str] | None = None) -> list[Complexity]:
    """:func:`count` for every zoo model (or ``names``)."""
    return [count(build_model(n), n) for n in (names or list_models())]


def to_records(rows: list[Complexity], full: bool = False) -> list[dict]:
    keys = ("name", "params", "binary_params", "size_kb", "mflops", "descriptor")
    out = []
    for r in rows:
        d = asdict(r)
        if not full:
            d = {k: d[k] for k in keys}
        d["size_kb"] = round(d["size_kb"], 2)
        d["mflops"] = round(d["mflops"], 4)
        out.append(d)
    return out


def format_table(rows: list[Complexity]) -> str:
    head = f"{'model':<22}{'params':>10}{'binary':>10}{'size KiB':>10}{'MFLOPs':>9}  descriptor"
    lines = [head, "-" * len(head)]
    for r in rows:
        lines.append(f"{r.name:<22}{r.params:>10,}{r.binary_params:>10,}{r.size_kb:>10.1f}{r.mflops:>9.2f}  {r.descriptor}")
    return "\n".join(lines)
