"""engine: the torch-free deploy runtime (bit-packed XNOR/popcount inference, paper "Runtime Analysis").

* :mod:`.format` — the ``.dnet`` file (magic, version, JSON layer table, packed tensors, SHA-256);
* :mod:`.runtime` — :class:`Engine` (numpy + numba);
* :mod:`.export` — zoo model → ``.dnet`` (imports torch lazily, only when called);
* the runtime table (paper Table 3) lives in :mod:`didymosnet.eval.runtime`; ``engine`` imports only
  numpy and numba (tests/test_layering.py).

Importing this package imports neither torch nor numba kernels' compiled code.
"""

from .format import MAGIC, VERSION
from .runtime import Engine, load

__all__ = ["Engine", "load", "MAGIC", "VERSION"]
