"""numba cache hits without numba's target refresh (cold start, issue #18).

Before it loads a cached function, numba refreshes its CPU target: it imports and installs every
lowering registry (NumPy, math, random, typed containers, …), ~0.5 s per process on the 2-core VMs
here, although a cache hit only links machine code that is already compiled. :func:`fast_cache_loads`
makes the given ``@njit(cache=True)`` dispatchers load their cache entries without that refresh. A
miss is unchanged: numba's compiler refreshes the target itself before it compiles, so nothing can
compile against a half-initialised target. Bits are the same either way (the same cached code runs).
"""

from __future__ import annotations

import os
import types

#: numba versions this patches: those it was tested with (0.68.x); any other keeps numba's own path
TESTED = ((0, 68), (0, 69))


def _load_overload(cache, sig, target_context):
    """numba's ``Cache.load_overload`` without its ``target_context.refresh()``; numba's runtime (NRT:
    the allocator compiled code calls) is initialised, as that refresh would."""
    from numba.core.runtime import rtsys

    rtsys.initialize(target_context)
    with cache._guard_against_spurious_io_errors():
        return cache._load_overload(sig, target_context)


def fast_cache_loads(namespace: dict) -> int:
    """Patch every cached numba dispatcher in ``namespace`` (a module's ``globals()``); returns how many.
    Nothing is patched (0) with ``DIDYMOSNET_NUMBA_REFRESH=1``, outside the numba versions of
    :data:`TESTED`, or where numba lacks the private hooks used here."""
    import numba

    ver = tuple(int(x) for x in numba.__version__.split(".")[:2] if x.isdigit())
    if os.environ.get("DIDYMOSNET_NUMBA_REFRESH") == "1" or not TESTED[0] <= ver < TESTED[1]:
        return 0
    n = 0
    for obj in list(namespace.values()):
        cache = getattr(obj, "_cache", None)
        if cache is None or not hasattr(cache, "_load_overload") or not hasattr(cache, "_guard_against_spurious_io_errors"):
            continue
        if type(cache).__name__ == "NullCache":
            continue
        cache.load_overload = types.MethodType(_load_overload, cache)
        n += 1
    return n
