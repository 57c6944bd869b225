"""didymosnet: learned, binary feature description for small-body navigation.

Implements Driver & Tsiotras, "Efficient Feature Description for Small Body
Relative Navigation using Binary Convolutional Neural Networks" (AAS GN&C 2023).

Stages (data flows left to right, a module imports only from its left):
``scenes`` → ``features`` → ``patches`` → ``nn``/``models`` → ``train`` → ``eval``;
``engine`` is the torch-free deploy runtime.

Importing this package does not import torch, so ``import didymosnet.engine``
works on a flight-like install without it.
"""

__version__ = "0.1.0"

__all__ = ["__version__", "load_model", "list_models", "UserError"]

from .errors import UserError


def __getattr__(name):
    # Lazy: keep `import didymosnet` (and so `didymosnet.engine`) torch-free.
    if name in ("load_model", "list_models"):
        from .models import zoo

        return getattr(zoo, name)
    raise AttributeError(f"module 'didymosnet' has no attribute {name!r}")
