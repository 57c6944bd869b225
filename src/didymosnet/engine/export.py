"""Export a zoo model to a ``.dnet`` engine file (needs torch; imported lazily inside the functions).

What is stored (names ``L{i}.*``, layer ``i`` of the header's ``layers`` list):

* ``frn`` (the input FRN(1)): ``gamma``, ``beta``, ``eps`` (ε₀+|ε_c| as torch computes it), f4.
* ``conv`` (a conv block, conv → FRN → TLU, or the ``head``):
  - full precision: ``w`` f4 (C_out, C_in, k, k), ``b`` f4 (C_out,) (zeros if the conv has no bias);
  - binary: ``w`` u1 (C_out, k·k·C_in/8): sign(ŵ) ≥ 0 as bits, numpy ``packbits`` order
    (MSB first) over the flattened (k_h, k_w, C_in) axes, 1 = +1 — exactly the weight
    that :meth:`BinaryConv2d.binary_weight` gives in eval mode; ``b`` f4 and, for the
    scaling ablations, ``sk`` (C_out,), ``si`` (H_out,), ``sj`` (W_out,);
  - blocks: ``gamma``, ``beta``, ``eps``, ``tau`` f4 (C_out,) of the FRN and TLU.
* head normalisation (BatchNorm2d, affine=False, eval) is folded:
  - full-precision head: ``w`` ← w·σ⁻¹, ``b`` ← (b − μ)·σ⁻¹ (``norm: "bn_folded"``);
  - binary head with a sign() descriptor: sign(BN(s + b)) is monotone in the integer
    XNOR dot product s, so it is stored as an integer threshold ``thr`` i4 and a polarity
    ``pol`` i4 (bit = s ≥ thr if pol = 1, s ≤ thr if pol = −1), found by running the torch
    head's own eval-mode arithmetic on every possible s (``norm: "bn_threshold"``). This
    makes the last bit decision identical to torch by construction.

Binary blocks cannot be folded to a fixed threshold: FRN's ν² is a per-sample statistic.
"""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np

from ..errors import UserError
from . import format as fmt

FORMAT_NAME = "didymosnet-engine"
#: FRN's ν² is summed in the order of torch's AVX2 cascade sum (8 lanes); see runtime.
SUM_LANES = 8


def _f4(t) -> np.ndarray:
    return t.detach().cpu().to(dtype=__import__("torch").float32).contiguous().numpy().copy()


def _frn_tensors(frn) -> dict[str, np.ndarray]:
    return {"gamma": _f4(frn.weight).reshape(-1), "beta": _f4(frn.bias).reshape(-1), "eps": _f4(frn.effective_eps()).reshape(-1)}


def _conv_layer(conv, cs, name: str, hin: int) -> tuple[dict, dict[str, np.ndarray]]:
    import torch

    from ..nn import BinaryConv2d

    binary = isinstance(conv, BinaryConv2d)
    hout = (hin + 2 * cs.padding - cs.kernel) // cs.stride + 1
    layer = {
        "op": "conv",
        "name": name,
        "binary": binary,
        "cin": cs.cin,
        "cout": cs.cout,
        "k": cs.kernel,
        "stride": cs.stride,
        "pad": cs.padding,
        "hin": hin,
        "hout": hout,
        "scaling": getattr(conv, "scaling", "none"),
    }
    t = {}
    if binary:
        with torch.no_grad():
            wb = conv.binary_weight()  # ±1 (C_out, C_in, k, k)
        bits = (wb >= 0).permute(0, 2, 3, 1).reshape(cs.cout, -1).numpy()
        t["w"] = np.packbits(bits, axis=1)
        if conv.scaling in ("k", "ijk"):
            t["sk"] = _f4(conv.scale_k).reshape(-1)
        if conv.scaling == "ijk":
            t["si"] = _f4(conv.scale_i).reshape(-1)
            t["sj"] = _f4(conv.scale_j).reshape(-1)
    else:
        t["w"] = _f4(conv.weight)
    t["b"] = _f4(conv.bias) if conv.bias is not None else np.zeros(cs.cout, np.float32)
    layer["has_bias"] = conv.bias is not None
    return layer, t


def _head_threshold(model, layer: dict) -> dict[str, np.ndarray]:
    """Integer thresholds of sign(BN(conv)) for a binary head, from torch's own arithmetic."""
    import torch

    conv, bn = model.head, model.head_norm
    kk = layer["k"] * layer["k"] * layer["cin"]
    s = torch.arange(-kk, kk + 1, 2, dtype=torch.float32)  # s ≡ K (mod 2)
    z = s.view(-1, 1, 1, 1).expand(-1, layer["cout"], 1, 1).contiguous()
    with torch.no_grad():
        if conv.scaling in ("k", "ijk"):
            z = z * conv.scale_k
        if conv.scaling == "ijk":
            z = z * conv.scale_i * conv.scale_j
        if conv.bias is not None:
            z = z + conv.bias.view(1, -1, 1, 1)
        bit = (bn.eval()(z) >= 0).view(len(s), -1).numpy()
    sv = s.numpy().astype(np.int64)
    thr = np.empty(layer["cout"], np.int32)
    pol = np.empty(layer["cout"], np.int32)
    for c in range(layer["cout"]):
        col = bit[:, c].astype(np.int8)
        d = np.diff(col)
        if (d >= 0).all():  # bit = s >= thr
            pol[c], on = 1, np.flatnonzero(col)
            thr[c] = sv[on[0]] if len(on) else kk + 2
        elif (d <= 0).all():  # bit = s <= thr
            pol[c], on = -1, np.flatnonzero(col)
            thr[c] = sv[on[-1]] if len(on) else -kk - 2
        else:
            raise UserError(f"head channel {c}: sign(BN(conv)) is not monotone in the dot product")
    return {"thr": thr, "pol": pol}


def _fma_chain(xp: np.ndarray, w: np.ndarray, b: np.ndarray, bias_first: bool) -> np.ndarray:
    """A 3×3 conv of padded (N, 34, 34) f4 images by (C, 3, 3) f4 weights as an FMA chain over
    (kh, kw), from the bias or from 0 and + bias; each FMA emulated in float64 (the product is exact)."""
    n, hp, _ = xp.shape
    h = hp - 2
    acc = np.broadcast_to(b[None, :, None, None] if bias_first else np.float32(0), (n, len(w), h, h)).astype(np.float32)
    for kh in range(3):
        for kw in range(3):
            prod = xp[:, None, kh : kh + h, kw : kw + h].astype(np.float64) * w[None, :, kh, kw, None, None]
            acc = (prod + acc).astype(np.float32)
    return acc if bias_first else acc + b[None, :, None, None]


def _conv0_bias_order(conv) -> str:
    """Where this machine's torch adds the first conv's bias: ``"first"`` (its FMA chain starts from the
    bias: oneDNN's jit:avx2 kernel) or ``"last"`` (after the chain: jit:avx512). Probed on random
    patches, so that the engine reproduces the exporting machine's torch bit for bit (docs/engine.md)."""
    import torch
    import torch.nn.functional as F

    if conv.bias is None:
        return "last"
    x = torch.randn(16, 1, 32, 32, generator=torch.Generator().manual_seed(0))
    w, b = conv.weight.detach().float(), conv.bias.detach().float()
    with torch.no_grad():
        z = F.conv2d(x, w, b, 1, 1).numpy()
    xp = np.pad(x.numpy()[:, 0], ((0, 0), (1, 1), (1, 1)))
    w_, b_ = w.numpy()[:, 0], b.numpy()
    miss = {o: int((_fma_chain(xp, w_, b_, o == "first") != z).sum()) for o in ("last", "first")}
    return min(miss, key=miss.get)


def model_to_dnet(model) -> tuple[dict, dict[str, np.ndarray]]:
    """(header, tensors) of an eval-mode DescriptorNet; raises UserError for an unsupported net."""
    from ..models.descriptor import PATCH_SIZE

    spec = model.spec
    bins = [cs.binary for cs in spec.blocks]
    if not bins or bins[0] or spec.blocks[0].cin != 1 or not any(bins):
        raise UserError(
            f"model {model.name!r}: the engine runs nets with a full-precision 1-channel first "
            "conv followed by binary convs (didymosnet family); it has no binary layers to pack"
        )
    first_fp_after = next((i for i in range(1, len(bins)) if not bins[i]), len(bins))
    if any(bins[first_fp_after:]) or (spec.head.binary and first_fp_after != len(bins)):
        raise UserError(f"model {model.name!r}: binary layers must form one run after the first conv")
    if spec.head.binary and not spec.binary_descriptor:
        raise UserError(f"model {model.name!r}: a binary head with a float descriptor is not supported")
    model = model.eval()
    tensors: dict[str, np.ndarray] = {}
    layers = [{"op": "frn", "name": "input_norm", "hin": PATCH_SIZE, "cout": 1}]
    for k, v in _frn_tensors(model.input_norm).items():
        tensors[f"L0.{k}"] = v
    size = PATCH_SIZE
    for bi, (cs, block) in enumerate(zip(spec.blocks, model.blocks)):
        conv, frn, tlu = block
        layer, t = _conv_layer(conv, cs, f"blocks.{bi}", size)
        layer["norm"] = "frn_tlu"
        if bi == 0:
            layer["bias_order"] = _conv0_bias_order(conv)
        t.update(_frn_tensors(frn))
        t["tau"] = _f4(tlu.tau).reshape(-1)
        i = len(layers)
        layers.append(layer)
        tensors.update({f"L{i}.{k}": v for k, v in t.items()})
        size = layer["hout"]
    layer, t = _conv_layer(model.head, spec.head, "head", size)
    i = len(layers)
    bn = model.head_norm
    mean = bn.running_mean.detach().double().numpy()
    inv = 1.0 / np.sqrt(bn.running_var.detach().double().numpy() + bn.eps)
    if layer["binary"]:
        layer["norm"] = "bn_threshold"
        t.update(_head_threshold(model, layer))
        for k in ("b", "sk", "si", "sj"):
            t.pop(k, None)
    else:
        layer["norm"] = "bn_folded"
        t["w"] = (t["w"].astype(np.float64) * inv[:, None, None, None]).astype(np.float32)
        t["b"] = ((t["b"].astype(np.float64) - mean) * inv).astype(np.float32)
    layers.append(layer)
    tensors.update({f"L{i}.{k}": v for k, v in t.items()})
    header = {
        "format": FORMAT_NAME,
        "model": model.name,
        "dim": spec.dim,
        "binary_descriptor": spec.binary_descriptor,
        "patch": PATCH_SIZE,
        "input": "uint8/255",
        "sum_lanes": SUM_LANES,
        "layers": layers,
    }
    return header, tensors


def export_model(model, out) -> Path:
    """Write ``model`` (a DescriptorNet; put in eval mode) to the ``.dnet`` file ``out``."""
    header, tensors = model_to_dnet(model)
    return fmt.write(out, header, tensors)


def to_engine(model, **conf):
    """An :class:`~didymosnet.engine.runtime.Engine` for ``model`` (eval mode), through a temporary
    ``.dnet`` file, so it runs exactly what a deployed file would; ``conf``: Engine options."""
    import tempfile

    from .runtime import Engine

    with tempfile.TemporaryDirectory() as tmp:
        return Engine.load(export_model(model, Path(tmp) / f"{model.name}.dnet"), **conf)


def export(name: str, out, weights=None) -> Path:
    """Export zoo model ``name`` with ``weights`` (a weights file; None → random init, with a warning)."""
    from ..models import build_model, load_model

    if weights is None:
        warnings.warn(f"no --weights given: exporting a randomly initialised {name!r} (for benchmarking only)", stacklevel=2)
        model = build_model(name).eval()
    else:
        model = load_model(name, weights=weights)
    return export_model(model, out)
