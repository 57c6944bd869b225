"""One way from a zoo model name to a patch descriptor: :func:`load_describer`.

Every user of learned descriptors calls it: the ``dog+MODEL`` / ``fast+MODEL`` extractors, the
patch benchmark (Table 1) and the runtime table (Table 3). It resolves the weights (a file,
``pretrained:NAME`` for the shipped ``weights/NAME.pt``, or by default the user tools' shipped file,
:func:`didymosnet.defaults.tool_weights`; Table 1 passes the Bennu-only ``weights/<model>.pt``),
picks the backend (``engine``, the bit-packed runtime, for nets with binary layers; ``torch`` FP32
for the others) and, for the engine, keeps the exported ``.dnet`` of a weights file in a cache
(``$DIDYMOSNET_CACHE`` or ``~/.cache/didymosnet``), so that the next build imports neither torch nor
the zoo (issue #18, cold start).
"""

from __future__ import annotations

import hashlib
import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..errors import UserError
from ..outputs import file_sha16
from .base import Unavailable

from ..defaults import resolve_shipped, tool_weights  # the shipped weights, found without importing the torch-based zoo

BACKENDS = ("engine", "torch")


@dataclass
class Describer:
    """A patch descriptor: :meth:`describe` maps uint8 patches (N, 32, 32) to (N, dim) float32
    unit vectors, or for a binary descriptor to (N, dim/8) uint8 bit-packed (OpenCV Hamming order).

    ``weights``: the file loaded (None: random init, only with ``allow_random``); ``meta``: its
    metadata (empty when the engine came from the cache); ``net``: the torch module (None from
    the cache); ``engine``: the deploy engine (None for the torch backend)."""

    name: str
    binary: bool
    dim: int
    backend: str
    weights: Path | None = None
    meta: dict = field(default_factory=dict)
    net: object = None
    engine: object = None
    batch: int = 2048

    @property
    def version(self) -> str:
        """``model:<sha256[:16] of the weights>`` (or ``model:random``): stored with features."""
        return f"{self.name}:random" if self.weights is None else f"{self.name}:{file_sha16(self.weights)}"

    def describe(self, patches: np.ndarray) -> np.ndarray:
        if self.engine is not None:
            return self.engine.describe(patches)
        import torch

        from ..models import pack_binary, prepare_patches

        out = []
        with torch.inference_mode():
            for s in range(0, len(patches), self.batch):
                d = self.net(prepare_patches(patches[s : s + self.batch]))
                out.append(pack_binary(d) if self.binary else d.float().numpy())
        if not out:
            return np.zeros((0, self.dim // 8), np.uint8) if self.binary else np.zeros((0, self.dim), np.float32)
        return np.concatenate(out)

    def describe_pm1(self, patches: np.ndarray) -> np.ndarray:
        """Float (N, dim) descriptors; binary ones as ±1 (L2 between them is monotonic in Hamming)."""
        d = self.describe(patches)
        return np.unpackbits(d, axis=1).astype(np.float32) * 2.0 - 1.0 if self.binary else np.asarray(d, np.float32)


def _cache_file(model: str, weights: Path) -> Path:
    """Where the engine of ``weights`` is cached; the exporter's own code is part of the key."""
    from ..engine import format as dnet_format

    eng_dir = Path(dnet_format.__file__).parent
    code = hashlib.sha256(b"".join((eng_dir / f).read_bytes() for f in ("export.py", "format.py"))).hexdigest()[:8]
    root = Path(os.environ.get("DIDYMOSNET_CACHE") or Path.home() / ".cache" / "didymosnet")
    return root / "engines" / f"{model}-{file_sha16(weights)}-{code}.dnet"


def _from_cache(model: str, weights: Path, threads) -> Describer | None:
    p = _cache_file(model, weights)
    if not p.is_file():
        return None
    from ..engine.runtime import Engine

    try:
        eng = Engine.load(p, **({"threads": int(threads)} if threads else {}))
    except Exception:  # noqa: BLE001 - a damaged cache file is rebuilt
        return None
    if eng.name != model:
        return None
    return Describer(model, eng.binary, eng.dim, "engine", weights, engine=eng)


def _store(net, model: str, weights: Path) -> None:
    from ..errors import UserError

    try:
        from ..engine.export import export_model
        from ..outputs import atomic_output

        p = _cache_file(model, weights)
        p.parent.mkdir(parents=True, exist_ok=True)
        with atomic_output(p, overwrite=True) as tmp:
            export_model(net, tmp)
    except (OSError, UserError):  # a read-only home (the output check says so as a UserError): no cache, no harm
        pass


def load_describer(
    model: str,
    weights=None,
    backend: str | None = None,
    threads: int | None = None,
    allow_random: bool = False,
    cache: bool = True,
    batch: int = 2048,
) -> Describer:
    """The descriptor of zoo ``model`` with ``weights`` (a file or ``pretrained:NAME``; None: the shipped
    file of the user tools, :func:`didymosnet.defaults.tool_weights`: ``didymosnet_universal_v6.pt`` for
    ``didymosnet``, ``didymosnet_pmp_universal.pt`` for ``didymosnet_pmp``, else ``<model>.pt``).

    ``backend``: "engine" or "torch"; None picks the engine for nets with binary layers.
    ``threads``: engine threads (None: the engine's default). ``allow_random``: without
    shipped weights, a randomly initialised net (benchmarks only) instead of an error.
    ``cache``: use and fill the engine cache (module docstring). UserError on a bad name,
    backend or weights file; :class:`Unavailable` when no weights are shipped for ``model``.
    """
    if backend not in (None, *BACKENDS):
        raise UserError(f"unknown backend {backend!r}; valid: {', '.join(BACKENDS)}")
    if weights is None:
        p = tool_weights(model)
        weights = p if p.is_file() else None
    else:
        ref, weights = str(weights), resolve_shipped(weights)
        if not weights.is_file():
            raise Unavailable(f"weights not found: {ref}")
    if cache and weights is not None and backend in (None, "engine") and model.isidentifier():
        d = _from_cache(model, weights, threads)
        if d is not None:
            d.batch = batch
            return d
    from ..models import build_model, get_spec, load_weights

    spec = get_spec(model)  # UserError listing the models on a bad name
    if weights is None and not allow_random:
        raise Unavailable(
            f"no pretrained weights are shipped for {model!r}; pass a weights file (--weights) trained with `didymosnet train`"
        )
    net = build_model(model)
    meta = (load_weights(net, weights) or {}) if weights is not None else {}
    net.eval()
    backend = backend or ("engine" if spec.has_binary_layers else "torch")
    d = Describer(model, bool(spec.binary_descriptor), int(spec.dim), backend, weights, meta, net, batch=batch)
    if backend == "engine":
        from ..engine.export import to_engine

        d.engine = to_engine(net, **({"threads": int(threads)} if threads else {}))
        if cache and weights is not None and model.isidentifier():
            _store(net, model, weights)
    return d
