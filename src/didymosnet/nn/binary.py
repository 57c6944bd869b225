"""Binary layers (paper, "Binary Convolutional Neural Networks").

* :class:`BinaryQuantize` — Q(x) = sign(x) with sign(0) = +1 in the forward pass;
  in the backward pass the gradient of g_{t,k}(x) = k·tanh(t·x), i.e.
  k·t·(1 − tanh²(t·x)) (IR-Net's error decay estimator, EDE).
* :func:`ede_schedule` — t = T_min·10^{(i/n)·log10(T_max/T_min)}, k = max(1/t, 1).
* :class:`BinaryConv2d` — weight standardisation ŵ = (w − μ)/σ per output filter,
  sign() of weights and input activations, XNOR/popcount-equivalent convolution,
  optional explicit scaling γ (appendix): ``none``, ``k`` (λ_k) or ``ijk``
  (α_i·β_j·λ_k).

Padding convention (the deploy engine relies on it): the *binarised* input is
padded with **+1**, not 0. Since sign(0) = +1 this equals zero-padding the real
activations and then binarising, and one bit can hold it, so the bit-packed
engine needs no border correction.
"""

from __future__ import annotations

import math

import torch
import torch.nn.functional as F
from torch import nn

T_MIN = 0.1
T_MAX = 10.0


def ede_schedule(epoch: float, n_epochs: int, t_min: float = T_MIN, t_max: float = T_MAX) -> tuple[float, float]:
    """Return (k, t) of the EDE backward at epoch ``epoch`` (may be fractional) of ``n_epochs``.

    t = T_min·10^{(i/n)·log10(T_max/T_min)}, k = max(1/t, 1) (paper, Eq. for g_{t,k}).
    """
    if n_epochs <= 0:
        raise ValueError(f"n_epochs must be positive, got {n_epochs}")
    i = min(max(epoch, 0), n_epochs)
    t = t_min * 10.0 ** ((i / n_epochs) * math.log10(t_max / t_min))
    return max(1.0 / t, 1.0), t


class BinaryQuantize(torch.autograd.Function):
    """sign() forward (sign(0)=+1), EDE gradient k·t·(1−tanh²(t·x)) backward."""

    @staticmethod
    def forward(ctx, x: torch.Tensor, k: torch.Tensor, t: torch.Tensor) -> torch.Tensor:
        ctx.save_for_backward(x, k, t)
        return torch.where(x >= 0, 1.0, -1.0).to(x.dtype)

    @staticmethod
    def backward(ctx, grad_out: torch.Tensor):
        x, k, t = ctx.saved_tensors
        grad = grad_out * k * t * (1.0 - torch.tanh(t * x) ** 2)
        return grad, None, None


class EDEState(nn.Module):
    """Holds the (k, t) of the EDE backward as non-persistent buffers.

    Buffers move with ``.to(device)`` but are not saved: they are a function of
    the epoch, set by :meth:`set_epoch` once per epoch.
    """

    def __init__(self) -> None:
        super().__init__()
        k, t = ede_schedule(0, 1)
        self.register_buffer("k", torch.tensor(k), persistent=False)
        self.register_buffer("t", torch.tensor(t), persistent=False)

    def set_epoch(self, epoch: float, n_epochs: int) -> None:
        k, t = ede_schedule(epoch, n_epochs)
        self.k.fill_(k)
        self.t.fill_(t)

    def quantize(self, x: torch.Tensor) -> torch.Tensor:
        return BinaryQuantize.apply(x, self.k, self.t)


SCALINGS = ("none", "k", "ijk")


class BinaryConv2d(nn.Conv2d):
    """Convolution with binary weights and activations (paper Eq. z = γ·sign(ŵ)⊙sign(a)).

    Args:
        scaling: ``"none"`` (γ = 1; the paper's choice, the FRN affine does the
            scaling), ``"k"`` (γ = λ_k per output channel) or ``"ijk"``
            (γ = α_i·β_j·λ_k per output row, column and channel; needs ``out_hw``).
        out_hw: output (H, W), required for ``"ijk"``.

    Input (N, C_in, H, W) real activations; output (N, C_out, H', W') float.
    """

    def __init__(
        self,
        in_channels: int,
        out_channels: int,
        kernel_size: int,
        stride: int = 1,
        padding: int = 0,
        bias: bool = True,
        scaling: str = "none",
        out_hw: tuple[int, int] | None = None,
    ) -> None:
        super().__init__(in_channels, out_channels, kernel_size, stride=stride, padding=padding, bias=bias)
        if scaling not in SCALINGS:
            raise ValueError(f"unknown scaling {scaling!r}; valid: {', '.join(SCALINGS)}")
        self.scaling = scaling
        self.compute_dtype: torch.dtype | None = None  # e.g. bfloat16 for fast training, see below
        self.ede = EDEState()
        if scaling in ("k", "ijk"):
            self.scale_k = nn.Parameter(torch.ones(1, out_channels, 1, 1))
        if scaling == "ijk":
            if out_hw is None:
                raise ValueError("scaling='ijk' needs out_hw=(H_out, W_out)")
            self.scale_i = nn.Parameter(torch.ones(1, 1, out_hw[0], 1))
            self.scale_j = nn.Parameter(torch.ones(1, 1, 1, out_hw[1]))

    def standardized_weight(self) -> torch.Tensor:
        """ŵ = (w − μ)/σ with μ, σ over each output filter (C_in·k·k values)."""
        w = self.weight
        mu = w.mean(dim=(1, 2, 3), keepdim=True)
        sigma = w.std(dim=(1, 2, 3), keepdim=True, unbiased=False)
        return (w - mu) / (sigma + 1e-12)

    def binary_weight(self) -> torch.Tensor:
        """sign(ŵ) ∈ {−1, +1}, shape (C_out, C_in, k, k)."""
        return self.ede.quantize(self.standardized_weight())

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        xb = self.ede.quantize(x)
        p = self.padding[0]
        if p:
            xb = F.pad(xb, (p, p, p, p), value=1.0)  # +1 padding, see module docstring
        wb = self.binary_weight()
        if self.compute_dtype is not None and self.training:
            # ±1 operands are exact in bfloat16 (AMX/AVX-512-BF16 kernels); only the
            # output, an integer up to C_in·k², is rounded (rel. error ≤ 2⁻⁹). Eval is fp32.
            z = F.conv2d(xb.to(self.compute_dtype), wb.to(self.compute_dtype), None, self.stride, 0).to(x.dtype)
        else:
            z = F.conv2d(xb, wb, None, self.stride, 0)
        if self.scaling in ("k", "ijk"):
            z = z * self.scale_k
        if self.scaling == "ijk":
            z = z * self.scale_i * self.scale_j
        if self.bias is not None:
            z = z + self.bias.view(1, -1, 1, 1)
        return z

    def extra_repr(self) -> str:
        return super().extra_repr() + f", binary=True, scaling={self.scaling}"


def set_binary_compute_dtype(module: nn.Module, dtype: torch.dtype | None) -> None:
    """Run the training-mode convolutions of every BinaryConv2d in ``dtype`` (None: fp32)."""
    for m in module.modules():
        if isinstance(m, BinaryConv2d):
            m.compute_dtype = dtype


class BinarySign(nn.Module):
    """sign() of a descriptor with the EDE backward (DidymosNet± output b = sign(x))."""

    def __init__(self) -> None:
        super().__init__()
        self.ede = EDEState()

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.ede.quantize(x)
