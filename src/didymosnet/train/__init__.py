"""Training: losses (hybrid triplet, SOS, L2) and the trainer (paper, "Training Details")."""

from .config import DEFAULTS, load_config, resolve_config
from .losses import hybrid_triplet_loss, l2_regularizer, sos_regularizer, total_loss

__all__ = [
    "DEFAULTS",
    "load_config",
    "resolve_config",
    "hybrid_triplet_loss",
    "sos_regularizer",
    "l2_regularizer",
    "total_loss",
    "train",
    "Trainer",
]


def __getattr__(name):
    if name in ("train", "Trainer"):
        from . import trainer

        return getattr(trainer, name)
    raise AttributeError(name)
