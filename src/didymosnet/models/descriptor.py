"""Patch descriptor networks built from a layer spec (paper, "Network Architecture").

All zoo models share one structure: an input FRN, a stack of conv blocks
(conv → FRN → TLU), and a head conv → BatchNorm(affine=False). Each conv is
full precision or binary according to its :class:`ConvSpec`. Float models
L2-normalise the head output to unit 128-D descriptors; binary-descriptor
models (DidymosNet±) output b = sign(x) ∈ {−1, +1}^256 with the EDE backward.

Input: (N, 1, 32, 32) float patches (any affine intensity scale: the input FRN
normalises it; :func:`prepare_patches` maps uint8 to [0, 1]).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import torch
import torch.nn.functional as F
from torch import nn

from ..nn import FRN, TLU, BinaryConv2d, BinarySign, set_epoch

PATCH_SIZE = 32
BINARY_INPUT_TAU_INIT = -1.0


@dataclass(frozen=True)
class ConvSpec:
    """One convolution: channels, kernel, stride, padding, and whether it is binary."""

    cin: int
    cout: int
    kernel: int
    stride: int = 1
    padding: int = 0
    binary: bool = False
    bias: bool = True


@dataclass(frozen=True)
class NetSpec:
    """A descriptor network: conv blocks (each followed by FRN+TLU) and a head conv (followed by BN).

    ``dropout`` is applied before the head conv in training (HyNet: 0.3).
    ``binary_descriptor`` makes the output sign(x) instead of x/‖x‖.
    """

    blocks: tuple[ConvSpec, ...]
    head: ConvSpec
    binary_descriptor: bool = False
    scaling: str = "none"
    dropout: float = 0.3
    eps: float = 1e-6
    notes: str = field(default="", compare=False)

    @property
    def dim(self) -> int:
        return self.head.cout

    @property
    def has_binary_layers(self) -> bool:
        """Any binary conv (the deploy engine runs such nets bit-packed; the others stay in torch)."""
        return any(c.binary for c in (*self.blocks, self.head))


def out_size(size: int, spec: ConvSpec) -> int:
    return (size + 2 * spec.padding - spec.kernel) // spec.stride + 1


def prepare_patches(patches) -> torch.Tensor:
    """uint8 (N, 32, 32) or (N, 1, 32, 32) array/tensor → float32 (N, 1, 32, 32) in [0, 1]."""
    x = torch.as_tensor(np.asarray(patches) if not isinstance(patches, torch.Tensor) else patches)
    if x.ndim == 3:
        x = x[:, None]
    if x.dtype == torch.uint8:
        return x.float() / 255.0
    return x.float()


class DescriptorNet(nn.Module):
    """A patch descriptor network (HyNet / Baseline / DidymosNet family) from a :class:`NetSpec`."""

    def __init__(self, spec: NetSpec, name: str = "custom") -> None:
        super().__init__()
        self.spec = spec
        self.name = name
        self.input_norm = FRN(1, eps=spec.eps)
        self.blocks = nn.ModuleList()
        size = PATCH_SIZE
        convs = list(spec.blocks) + [spec.head]
        for i, cs in enumerate(spec.blocks):
            size = out_size(size, cs)
            conv = _make_conv(cs, spec.scaling, (size, size))
            # A TLU that feeds a binary conv starts at τ = −1, not 0: sign(max(y, τ)) is
            # +1 for any τ ≥ 0, so τ = 0 would make every binary activation constant.
            tau0 = BINARY_INPUT_TAU_INIT if convs[i + 1].binary else 0.0
            self.blocks.append(nn.Sequential(conv, FRN(cs.cout, eps=spec.eps), TLU(cs.cout, init=tau0)))
        self.dropout = nn.Dropout(spec.dropout)
        size = out_size(size, spec.head)
        if size != 1:
            raise ValueError(f"spec does not reduce a {PATCH_SIZE}x{PATCH_SIZE} patch to 1x1 (got {size})")
        self.head = _make_conv(spec.head, spec.scaling, (1, 1))
        self.head_norm = nn.BatchNorm2d(spec.head.cout, affine=False)
        self.sign = BinarySign() if spec.binary_descriptor else None

    @property
    def dim(self) -> int:
        return self.spec.dim

    @property
    def binary_descriptor(self) -> bool:
        return self.spec.binary_descriptor

    def set_epoch(self, epoch: int, n_epochs: int) -> None:
        """Update the EDE (k, t) of every binary layer; call once per epoch."""
        set_epoch(self, epoch, n_epochs)

    def forward_raw(self, x: torch.Tensor) -> torch.Tensor:
        """Pre-normalisation descriptor x (N, D), i.e. after the final BatchNorm."""
        check_input(x)
        x = self.input_norm(x)
        for block in self.blocks:
            x = block(x)
        x = self.head_norm(self.head(self.dropout(x)))
        return x.flatten(1)

    def forward_with_raw(self, x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """(descriptor, raw): descriptor is x/‖x‖ (float models) or sign(x) (± models)."""
        raw = self.forward_raw(x)
        if self.sign is not None:
            return self.sign(raw), raw
        return F.normalize(raw, p=2, dim=1), raw

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.forward_with_raw(x)[0]


def _make_conv(cs: ConvSpec, scaling: str, out_hw: tuple[int, int]) -> nn.Module:
    if cs.binary:
        return BinaryConv2d(cs.cin, cs.cout, cs.kernel, cs.stride, cs.padding, bias=cs.bias, scaling=scaling, out_hw=out_hw)
    return nn.Conv2d(cs.cin, cs.cout, cs.kernel, cs.stride, cs.padding, bias=cs.bias)


def check_input(x: torch.Tensor) -> None:
    if not isinstance(x, torch.Tensor) or x.ndim != 4 or tuple(x.shape[1:]) != (1, PATCH_SIZE, PATCH_SIZE):
        shape = tuple(x.shape) if hasattr(x, "shape") else type(x).__name__
        raise ValueError(f"expected patches of shape (N, 1, {PATCH_SIZE}, {PATCH_SIZE}), got {shape}")


def pack_binary(desc) -> np.ndarray:
    """{−1, +1} (N, D) descriptors → (N, D/8) uint8.

    Element 8j+b maps to bit (7−b) of byte j (numpy ``packbits`` order, MSB
    first), +1 → 1 and −1 → 0.
    The result works with OpenCV ``BFMatcher(cv2.NORM_HAMMING)``.
    """
    d = desc.detach().cpu().numpy() if isinstance(desc, torch.Tensor) else np.asarray(desc)
    if d.ndim != 2 or d.shape[1] % 8:
        raise ValueError(f"expected (N, D) with D a multiple of 8, got {d.shape}")
    return np.packbits(d >= 0, axis=1)


def unpack_binary(packed: np.ndarray, dim: int | None = None) -> np.ndarray:
    """(N, D/8) uint8 → (N, D) float32 in {−1, +1}; inverse of :func:`pack_binary`."""
    p = np.asarray(packed, dtype=np.uint8)
    bits = np.unpackbits(p, axis=1, count=dim)
    return bits.astype(np.float32) * 2.0 - 1.0
