"""The ``.dnet`` deploy file: a compact, versioned, checksummed model for the engine (numpy only).

Layout (all integers little-endian)::

    offset  size  field
    0       8     magic  b"\\x89DNET\\r\\n\\x1a"  (PNG-style: catches text-mode and truncation damage)
    8       4     uint32 format version (:data:`VERSION`)
    12      4     uint32 H = length of the header in bytes
    16      8     uint64 P = length of the payload in bytes
    24      H     header: compact UTF-8 JSON (model name, layer table, tensor table)
    24+H    P     payload: the tensors, each 8-byte aligned, raw little-endian
    24+H+P  32    SHA-256 of bytes [0, 24+H+P)

The tensor table is ``[[name, dtype, shape, offset], ...]`` with ``offset`` into the
payload; dtypes are ``u1`` (bit-packed binary weights), ``f4`` and ``i4``. The
meaning of each layer and tensor is documented in docs/engine.md and
:mod:`didymosnet.engine.export`. Anything malformed raises :class:`UserError`
naming the problem; nothing is returned from a file that fails a check.
"""

from __future__ import annotations

import hashlib
import json
import struct
from pathlib import Path

import numpy as np

from ..errors import UserError

MAGIC = b"\x89DNET\r\n\x1a"
VERSION = 1
_PRE = struct.Struct("<8sIIQ")
_DIGEST = 32
_DTYPES = {"u1": np.uint8, "f4": np.float32, "i4": np.int32}


def _align8(n: int) -> int:
    return (n + 7) & ~7


def dumps(header: dict, tensors: dict[str, np.ndarray]) -> bytes:
    """Serialise ``header`` (JSON-able dict, without ``tensors``) and named arrays to bytes."""
    table, chunks, off = [], [], 0
    for name, arr in tensors.items():
        a = np.ascontiguousarray(arr)
        code = next((c for c, t in _DTYPES.items() if a.dtype == t), None)
        if code is None:
            raise ValueError(f"tensor {name!r}: dtype {a.dtype} not storable (use uint8, float32, int32)")
        a = a.astype(a.dtype.newbyteorder("<"), copy=False)
        pad = _align8(off) - off
        chunks.append(b"\0" * pad)
        off += pad
        table.append([name, code, list(a.shape), off])
        raw = a.tobytes()
        chunks.append(raw)
        off += len(raw)
    payload = b"".join(chunks)
    hdr = json.dumps({**header, "tensors": table}, separators=(",", ":")).encode()
    body = _PRE.pack(MAGIC, VERSION, len(hdr), len(payload)) + hdr + payload
    return body + hashlib.sha256(body).digest()


def write(path, header: dict, tensors: dict[str, np.ndarray]) -> Path:
    """Write a ``.dnet`` file atomically (tmp + rename); returns the path."""
    from ..outputs import atomic_output

    path = Path(path)
    data = dumps(header, tensors)
    with atomic_output(path, overwrite=True) as tmp:
        tmp.write_bytes(data)
    return path


def loads(data: bytes, source: str = "<bytes>") -> tuple[dict, dict[str, np.ndarray]]:
    """Parse and verify a ``.dnet`` blob → (header, {name: array}). Raises UserError if malformed."""
    if len(data) < _PRE.size:
        raise UserError(f"{source}: truncated model file ({len(data)} bytes, smaller than the header)")
    magic, version, hlen, plen = _PRE.unpack_from(data)
    if magic != MAGIC:
        raise UserError(f"{source}: not a didymosnet engine model (bad magic {magic!r})")
    if version != VERSION:
        raise UserError(f"{source}: engine model format version {version} is not supported (expected {VERSION})")
    end = _PRE.size + hlen + plen
    if len(data) != end + _DIGEST:
        raise UserError(f"{source}: truncated or padded model file ({len(data)} bytes, expected {end + _DIGEST})")
    if hashlib.sha256(data[:end]).digest() != data[end:]:
        raise UserError(f"{source}: checksum mismatch (corrupt model file)")
    try:
        header = json.loads(data[_PRE.size : _PRE.size + hlen].decode())
        payload = memoryview(data)[_PRE.size + hlen : end]
        tensors = {}
        for name, code, shape, off in header.pop("tensors"):
            dt = np.dtype(_DTYPES[code]).newbyteorder("<")
            n = int(np.prod(shape, dtype=np.int64))
            if off < 0 or off + n * dt.itemsize > plen:
                raise ValueError(f"tensor {name!r} runs past the payload")
            tensors[name] = np.frombuffer(payload, dt, n, off).astype(dt.newbyteorder("="), copy=True).reshape(shape)
    except (ValueError, KeyError, TypeError, UnicodeDecodeError) as e:
        raise UserError(f"{source}: malformed model header: {e}") from None
    return header, tensors


def read(path) -> tuple[dict, dict[str, np.ndarray]]:
    """Read and verify a ``.dnet`` file → (header, tensors)."""
    path = Path(path)
    if not path.is_file():
        raise UserError(f"engine model file not found: {path}")
    return loads(path.read_bytes(), str(path))
