"""didymosnet: learned, binary feature description for small-body navigation.

Implements Driver & Tsiotras, "Efficient Feature Description for Small Body
Relative Navigation using Binary Convolutional Neural Networks" (AAS GN&C 2023).

Stages (data flows left to right; a module imports only from its own stage, from its left and
from the base modules errors, outputs, defaults, machine, metrics, cluster; tests/test_layering.py):
``scenes`` → ``features`` → ``patches`` → ``nn``/``models`` → ``engine`` (the torch-free deploy
runtime) → ``extractors`` → ``train`` → ``eval`` → ``tools`` → ``commands``.

Importing this package does not import torch, so ``import didymosnet.engine``
works on a flight-like install without it.
"""

__version__ = "0.1.0"

__all__ = [
    "__version__",
    "UserError",
    "load_model",
    "list_models",
    "get_extractor",
    "make_extractor",
    "list_features",
    "load_describer",
    "Features",
]

from .errors import UserError

_LAZY = {
    "load_model": "models.zoo",
    "list_models": "models.zoo",
    "get_extractor": "extractors",
    "make_extractor": "extractors",
    "list_features": "extractors",
    "load_describer": "extractors",
    "Features": "extractors",
}


def __getattr__(name):
    # Lazy: keep `import didymosnet` (and so `didymosnet.engine`) torch-free.
    if name in _LAZY:
        import importlib

        return getattr(importlib.import_module(f".{_LAZY[name]}", __name__), name)
    raise AttributeError(f"module 'didymosnet' has no attribute {name!r}")


def __dir__():
    return sorted(set(globals()) | set(__all__))
