"""engine: the torch-free deploy runtime (bit-packed XNOR/popcount inference, paper "Runtime Analysis").

* :mod:`.format` — the ``.dnet`` file (magic, version, JSON layer table, packed tensors, SHA-256);
* :mod:`.runtime` — :class:`Engine` (numpy + numba);
* :mod:`.export` — zoo model → ``.dnet`` (imports torch lazily, only when called);
* :mod:`.bench` — the runtime table (paper Table 3).

Importing this package imports neither torch nor numba kernels' compiled code.
"""

from .format import MAGIC, VERSION
from .runtime import Engine, load

__all__ = ["Engine", "load", "MAGIC", "VERSION"]
