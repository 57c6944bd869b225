"""Model zoo: every network of the paper by name (paper, "Network Architecture", appendix).

==================  =========================================================
``hynet``           HyNet (Tian et al. 2020): 7 convs, the last 8×8; 128-D float
``baseline``        HyNet with conv7 → 2·Conv(2,2)+Conv(2,1); full precision
``didymosnet``      baseline with conv2–conv6 binary (first and the 2×2 head FP)
``didymosnet_pm``   DidymosNet±: didymosnet with a 256-bit sign() descriptor
``didymosnet_pmp``  DidymosNet±': every conv binary except the first
``didymosnet_scale_k``    didymosnet with γ = λ_k (appendix ablation)
``didymosnet_scale_ijk``  didymosnet with γ = α_i·β_j·λ_k (appendix ablation)
==================  =========================================================

"Layers 2–6" are HyNet's conv2…conv6; the paper's MFLOPs (2.84 for
didymosnet, 1.49 for ±') fix that the three 2×2 head convs stay full precision
in DidymosNet and DidymosNet± and are binary in ±' (see docs/models.md).
The three 2×2 convs keep HyNet's ``bias=True`` of conv1–6 (HyNet's 8×8 conv7 has
none); with FRN's learned per-channel ε this reproduces the paper's model sizes.
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import replace
from pathlib import Path

import torch

from ..defaults import WEIGHTS_DIR, resolve_shipped  # the shipped weights
from ..errors import UserError
from .descriptor import ConvSpec, DescriptorNet, NetSpec

WEIGHTS_FORMAT = "didymosnet-weights"
WEIGHTS_VERSION = 1


def _trunk(binary: bool) -> tuple[ConvSpec, ...]:
    """HyNet conv1–conv6 (3×3); conv2–conv6 binary when ``binary``."""
    chans = [(1, 32, 1), (32, 32, 1), (32, 64, 2), (64, 64, 1), (64, 128, 2), (128, 128, 1)]
    return tuple(ConvSpec(ci, co, 3, s, 1, binary=binary and i > 0) for i, (ci, co, s) in enumerate(chans))


def _spec(
    conv7: str,
    trunk_binary: bool,
    head_binary: bool = False,
    dim: int = 128,
    binary_descriptor: bool = False,
    scaling: str = "none",
) -> NetSpec:
    blocks = _trunk(trunk_binary)
    if conv7 == "8x8":
        head = ConvSpec(128, dim, 8, 1, 0, bias=False)
    else:  # 2·Conv(2,2) + Conv(2,1)
        blocks += (ConvSpec(128, 128, 2, 2, 0, binary=head_binary), ConvSpec(128, 128, 2, 2, 0, binary=head_binary))
        head = ConvSpec(128, dim, 2, 1, 0, binary=head_binary)
    return NetSpec(blocks=blocks, head=head, binary_descriptor=binary_descriptor, scaling=scaling)


SPECS: dict[str, NetSpec] = {
    "hynet": _spec("8x8", trunk_binary=False),
    "baseline": _spec("2x2", trunk_binary=False),
    "didymosnet": _spec("2x2", trunk_binary=True),
    "didymosnet_pm": _spec("2x2", trunk_binary=True, dim=256, binary_descriptor=True),
    "didymosnet_pmp": _spec("2x2", trunk_binary=True, head_binary=True, dim=256, binary_descriptor=True),
    "didymosnet_scale_k": _spec("2x2", trunk_binary=True, scaling="k"),
    "didymosnet_scale_ijk": _spec("2x2", trunk_binary=True, scaling="ijk"),
}


def list_models() -> list[str]:
    """Names of all zoo models."""
    return list(SPECS)


def get_spec(name: str) -> NetSpec:
    try:
        return SPECS[name]
    except KeyError:
        raise UserError(f"unknown model {name!r}; valid models: {', '.join(SPECS)}") from None


def build_model(name: str, **overrides) -> DescriptorNet:
    """A freshly initialised (train-mode) model; ``overrides`` replace NetSpec fields (e.g. dropout)."""
    spec = get_spec(name)
    if overrides:
        bad = set(overrides) - set(NetSpec.__dataclass_fields__)
        if bad:
            raise UserError(f"unknown model option(s) {sorted(bad)} for {name!r}")
        spec = replace(spec, **overrides)
    return DescriptorNet(spec, name=name)


def _state_checksum(state_dict: dict) -> str:
    h = hashlib.sha256()
    for k in sorted(state_dict):
        v = state_dict[k]
        h.update(k.encode())
        h.update(str(v.dtype).encode())
        h.update(v.detach().cpu().contiguous().numpy().tobytes())
    return h.hexdigest()


def save_weights(model: DescriptorNet, path, meta: dict | None = None, half: bool = False) -> Path:
    """Write a versioned, checksummed weights file atomically (tmp + rename).

    ``half``: store floating-point tensors as float16 (half the size; :func:`load_weights`
    casts them back into the float32 model)."""
    path = Path(path)
    sd = {k: v.detach().cpu() for k, v in model.state_dict().items()}
    if half:
        sd = {k: v.half() if v.is_floating_point() else v for k, v in sd.items()}
        meta = {**(meta or {}), "stored_dtype": "float16"}
    blob = {
        "format": WEIGHTS_FORMAT,
        "version": WEIGHTS_VERSION,
        "model": model.name,
        "state_dict": sd,
        "checksum": _state_checksum(sd),
        "meta": dict(meta or {}),
    }
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + ".tmp")
    torch.save(blob, tmp)
    tmp.replace(path)
    return path


def read_weights(path) -> dict:
    """The verified blob of a weights file: ``format``, ``version``, ``model``, ``state_dict``, ``meta``.

    Raises UserError for a missing, truncated or corrupt file, another format or version,
    or a checksum mismatch."""
    path = Path(path)
    if not path.is_file():
        raise UserError(f"weights file not found: {path}")
    try:
        blob = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as e:  # truncated zip, pickle garbage, ...
        first = (str(e).splitlines() or [""])[0][:120]
        raise UserError(f"cannot read weights file {path}: {type(e).__name__}: {first}") from None
    if not isinstance(blob, dict) or blob.get("format") != WEIGHTS_FORMAT:
        raise UserError(f"{path} is not a didymosnet weights file")
    if blob.get("version") != WEIGHTS_VERSION:
        raise UserError(f"{path}: weights format version {blob.get('version')} is not supported (expected {WEIGHTS_VERSION})")
    sd = blob.get("state_dict")
    if (
        not isinstance(sd, dict)
        or not all(isinstance(v, torch.Tensor) for v in sd.values())
        or _state_checksum(sd) != blob.get("checksum")
    ):
        raise UserError(f"{path}: checksum mismatch (corrupt weights file)")
    return blob


def load_weights(model: DescriptorNet, path) -> dict:
    """Load a weights file into ``model`` (strict); returns its metadata.

    Raises UserError for a truncated/corrupt file, another format or version,
    another model's weights, or a checksum mismatch. Never loads partially.
    """
    blob = read_weights(path)
    if blob.get("model") != model.name:
        raise UserError(f"{path} holds weights for model {blob.get('model')!r}, not {model.name!r}")
    try:
        model.load_state_dict(blob["state_dict"], strict=True)
    except RuntimeError as e:
        raise UserError(f"{path}: weights do not fit model {model.name!r}: {str(e).splitlines()[0][:160]}") from None
    return dict(blob.get("meta", {}))


HEAD_PREFIXES = ("head.", "head_norm.")


def resolve_weights_path(ref) -> Path:
    """``"pretrained:NAME"`` → the shipped file ``NAME.pt`` (NAME: a zoo model, or a second shipped
    set of a model's weights such as ``didymosnet_universal``); anything else is a path."""
    ref = str(ref)
    if ref.startswith("pretrained:"):
        name = ref.split(":", 1)[1]
        p = resolve_shipped(ref)
        if not p.is_file():
            get_spec(name)  # UserError listing the models on a bad name
        return p
    return Path(ref)


def simhash_matrix(dim: int, bits: int, seed: int = 0):
    """The (dim, bits) float32 standard Gaussian projection of SimHash (Charikar 2002), fixed by ``seed``."""
    import numpy as np

    return np.random.default_rng([seed, 1013]).standard_normal((dim, bits)).astype(np.float32)


def _simhash_head(model: DescriptorNet, src: dict, seed: int = 0) -> list[str]:
    """Set a binary-descriptor model's float head so that, in eval mode, sign(BN(head(x))) equals
    SimHash (seed ``seed``) of the source float model's descriptor.

    The source descriptor is BN(W·x + b)/‖·‖ with BN(z) = (z − μ)/σ per channel; its SimHash is
    sign(Gᵀ(W·x + b − μ)/σ). With A = Gᵀ·diag(1/σ): head weights A·W, bias A·b and BN running
    mean A·μ give the same sign (BN's division by a positive scale does not change it)."""
    if model.spec.head.binary or not model.binary_descriptor:
        raise UserError(
            f"init.head: simhash needs a binary-descriptor model with a full-precision head (didymosnet_pm), not {model.name!r}"
        )
    w, b = src["head.weight"].double(), src.get("head.bias")
    mu, var = src["head_norm.running_mean"].double(), src["head_norm.running_var"].double()
    if w.shape[1:] != model.head.weight.shape[1:]:
        raise UserError(f"init.head: simhash: source head {tuple(w.shape)} does not fit {tuple(model.head.weight.shape)}")
    bits = model.head.weight.shape[0]
    g = torch.from_numpy(simhash_matrix(w.shape[0], bits, seed)).double()
    A = g.t() / torch.sqrt(var + model.head_norm.eps)[None]
    with torch.no_grad():
        model.head.weight.copy_(torch.einsum("jk,kchw->jchw", A, w).float())
        if model.head.bias is not None:
            model.head.bias.copy_((A @ (b.double() if b is not None else torch.zeros(w.shape[0]))).float())
        model.head_norm.running_mean.copy_((A @ mu).float())
        model.head_norm.running_var.copy_(((A**2) @ var).float())
    return ["head.weight", "head.bias", "head_norm.running_mean", "head_norm.running_var"]


def warm_start(model: DescriptorNet, ref, head: str = "fresh", seed: int = 0) -> dict:
    """Initialise ``model`` from another zoo model's weights file (``ref``: path or ``pretrained:NAME``).

    Every tensor is copied by name. Only the descriptor head (``head.*``, ``head_norm.*``) may
    differ in shape (e.g. DidymosNet's 128-D head → DidymosNet±'s 256 bits); it then keeps its
    fresh initialisation. A TLU that feeds a binary conv in ``model`` but a full-precision one in
    the source (DidymosNet → ±′: the 2×2 head convs) gets τ = min(τ, −1): for such a TLU only
    sign(τ) matters in the forward pass, and τ ≥ 0 would make its channel a constant +1 (see
    :data:`~didymosnet.models.descriptor.BINARY_INPUT_TAU_INIT`).
    ``head="simhash"`` (DidymosNet → DidymosNet±): the 256-bit head starts as SimHash (seed
    ``seed``) of the source's float descriptor (:func:`_simhash_head`), so the warm-started net
    scores exactly the SimHash baseline before training.
    Returns {"source": model name, "copied": [...], "kept": [...], "tau_reset": n, "head": ...}.
    Raises UserError naming the first layer whose shape does not fit.
    """
    if head not in ("fresh", "simhash"):
        raise UserError(f"unknown init.head {head!r}; valid: fresh, simhash")
    path = resolve_weights_path(ref)
    blob = read_weights(path)
    src = blob["state_dict"]
    own = model.state_dict()
    copied, kept = [], []
    for k, v in own.items():
        is_head = k.startswith(HEAD_PREFIXES)
        if k not in src:
            if is_head:
                kept.append(k)
                continue
            raise UserError(f"{path}: no layer {k!r} for {model.name!r} (weights of {blob.get('model')!r})")
        if tuple(src[k].shape) != tuple(v.shape):
            if is_head:
                kept.append(k)
                continue
            raise UserError(f"{path}: layer {k!r} has shape {tuple(src[k].shape)}, {model.name!r} needs {tuple(v.shape)}")
        copied.append(k)
    extra = sorted(set(src) - set(own))
    if extra:
        raise UserError(f"{path}: layer {extra[0]!r} of {blob.get('model')!r} has no place in {model.name!r}")
    with torch.no_grad():
        for k in copied:
            own[k].copy_(src[k].to(own[k].dtype))
    try:
        src_spec = get_spec(str(blob.get("model")))
        src_binary = [c.binary for c in (*src_spec.blocks, src_spec.head)]
    except UserError:
        src_binary = None
    n_reset = _reset_binary_input_tau(model, src_binary)
    if head == "simhash":
        set_ = _simhash_head(model, src, seed)
        kept = [k for k in kept if k not in set_]
        copied += set_
    return {"source": blob.get("model"), "path": str(path), "copied": copied, "kept": kept, "tau_reset": n_reset, "head": head}


def _reset_binary_input_tau(model: DescriptorNet, src_binary: list[bool] | None = None) -> int:
    """τ := min(τ, −1) for each TLU that feeds a binary conv in ``model`` but fed a full-precision
    one in the source (``src_binary``: binary flag per conv of the source; None = all FP). Where the
    source conv was binary too, τ is kept: the source was trained with those channels as they are."""
    from ..nn import BinaryConv2d
    from .descriptor import BINARY_INPUT_TAU_INIT

    convs = [b[0] for b in model.blocks] + [model.head]
    n = 0
    with torch.no_grad():
        for i, block in enumerate(model.blocks):
            was_binary = src_binary is not None and i + 1 < len(src_binary) and src_binary[i + 1]
            if isinstance(convs[i + 1], BinaryConv2d) and not was_binary:
                tau = block[2].tau
                n += int((tau > BINARY_INPUT_TAU_INIT).sum())
                tau.clamp_(max=BINARY_INPUT_TAU_INIT)
    return n


def pretrained_path(name: str) -> Path:
    return WEIGHTS_DIR / f"{name}.pt"


def load_model(name: str, pretrained: bool = False, weights=None, device=None) -> DescriptorNet:
    """A zoo model in eval mode; ``pretrained`` loads the shipped weights, ``weights`` a file."""
    model = build_model(name)
    if weights is not None:
        load_weights(model, weights)
    elif pretrained:
        p = pretrained_path(name)
        if not p.is_file():
            raise UserError(f"no pretrained weights are shipped for {name!r} (expected {p})")
        load_weights(model, p)
    if device is not None:
        model = model.to(device)
    return model.eval()


def interpolate_weights(a, b, alpha: float, out) -> Path:
    """Write the weight-space interpolation (1 − alpha)·A + alpha·B of two weights files of one model.

    WiSE-FT (Wortsman et al., CVPR 2022): between a net and its fine-tuned copy, the interpolated
    weights keep most of the fine-tuning gain on the new data and more of the start net's accuracy
    on the old. Floating-point tensors are interpolated; integer buffers are copied from B.
    ``alpha`` in [0, 1]; ``out`` is written atomically with both sources' checksums in its metadata.
    Raises UserError for files of different models or shapes."""
    if isinstance(alpha, bool) or not isinstance(alpha, (int, float)) or not 0.0 <= alpha <= 1.0:
        raise UserError(f"interpolation alpha must be a number in [0, 1], got {alpha!r}")
    pa, pb = resolve_weights_path(a), resolve_weights_path(b)
    ba, bb = read_weights(pa), read_weights(pb)
    if ba["model"] != bb["model"]:
        raise UserError(f"cannot interpolate {ba['model']!r} weights ({pa}) with {bb['model']!r} weights ({pb})")
    sa, sb = ba["state_dict"], bb["state_dict"]
    if sa.keys() != sb.keys():
        raise UserError(f"{pa} and {pb} hold different tensors: {sorted(set(sa) ^ set(sb))[:3]}")
    state = {}
    for k, vb in sb.items():
        va = sa[k]
        if va.shape != vb.shape:
            raise UserError(f"layer {k}: shape {tuple(va.shape)} in {pa} but {tuple(vb.shape)} in {pb}")
        state[k] = torch.lerp(va.float(), vb.float(), float(alpha)) if vb.is_floating_point() else vb.clone()
    model = build_model(ba["model"])
    model.load_state_dict(state, strict=True)
    meta = {
        "interpolated": {
            "a": str(pa),
            "b": str(pb),
            "alpha": float(alpha),
            "a_checksum": ba["checksum"],
            "b_checksum": bb["checksum"],
        },
        "a_meta": json.dumps(ba.get("meta", {}), sort_keys=True, default=str),
        "b_meta": json.dumps(bb.get("meta", {}), sort_keys=True, default=str),
    }
    return save_weights(model.eval(), out, meta=meta)
