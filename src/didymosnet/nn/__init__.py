"""Layers: binary quantisation, binary convolution, FRN and TLU."""

from .binary import SCALINGS, BinaryConv2d, BinaryQuantize, BinarySign, EDEState, ede_schedule
from .norm import FRN, TLU

__all__ = ["BinaryQuantize", "BinaryConv2d", "BinarySign", "EDEState", "ede_schedule", "SCALINGS", "FRN", "TLU"]


def set_epoch(module, epoch: int, n_epochs: int) -> None:
    """Update the EDE (k, t) of every binary layer in ``module`` for ``epoch`` of ``n_epochs``."""
    for m in module.modules():
        if isinstance(m, EDEState):
            m.set_epoch(epoch, n_epochs)
