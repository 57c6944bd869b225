"""Filter Response Normalisation and Thresholded Linear Unit (Singh & Krishnan, CVPR 2020).

FRN: ν² = mean over H×W of x², y = γ·x/√(ν² + ε) + β (per sample, per channel).
TLU: z = max(y, τ). Both act on (N, C, H, W) tensors; γ, β, τ have shape (1, C, 1, 1).

ε = ε₀ + |ε_c| with a learned ε_c per channel (the FRN paper's "learned ε",
which it recommends for small activation maps such as the 4×4 and 2×2 maps of
the DidymosNet head, where a fixed ε makes FRN degenerate to sign()).
"""

from __future__ import annotations

import torch
from torch import nn


class FRN(nn.Module):
    """Filter response normalisation with ε = ``eps`` + |ε_c| (ε_c learned per channel)."""

    def __init__(self, num_features: int, eps: float = 1e-6, eps_init: float = 1e-4) -> None:
        super().__init__()
        self.num_features = num_features
        self.eps = eps
        self.weight = nn.Parameter(torch.ones(1, num_features, 1, 1))
        self.bias = nn.Parameter(torch.zeros(1, num_features, 1, 1))
        self.eps_learned = nn.Parameter(torch.full((1, num_features, 1, 1), eps_init))

    def effective_eps(self) -> torch.Tensor:
        return self.eps + self.eps_learned.abs()

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        nu2 = x.pow(2).mean(dim=(2, 3), keepdim=True)
        return self.weight * (x * torch.rsqrt(nu2 + self.effective_eps())) + self.bias

    def extra_repr(self) -> str:
        return f"{self.num_features}, eps={self.eps}"


class TLU(nn.Module):
    """Thresholded linear unit max(x, τ) with a learned τ per channel."""

    def __init__(self, num_features: int, init: float = 0.0) -> None:
        super().__init__()
        self.num_features = num_features
        self.tau = nn.Parameter(torch.full((1, num_features, 1, 1), float(init)))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return torch.max(x, self.tau)

    def extra_repr(self) -> str:
        return f"{self.num_features}"
