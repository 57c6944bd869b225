"""The deploy runtime: bit-packed XNOR/popcount inference of a ``.dnet`` model (numpy + numba, no torch).

``Engine.load(path).describe(patches)`` maps uint8 (N, 32, 32) patches to N×D float32 unit
descriptors (float models) or N×D/8 uint8 packed bits (DidymosNet±; numpy ``packbits``
order, MSB first, 1 = +1, the same as :func:`didymosnet.models.pack_binary`).

Pipeline per patch (``_kernels.run_trunk``, ``numba.prange`` over chunks of patches):
input FRN → FP 3×3 conv (FMA) → FRN → TLU → sign bits → [binary conv as im2col +
XNOR/popcount GEMM over uint32 words → FRN → TLU → sign bits]… The float tail (the
full-precision 2×2 convs and head of DidymosNet/DidymosNet±) runs batched with BLAS
(``numpy.matmul``) on blocks of ``tail_block`` patches, right after the trunk of each block;
DidymosNet±' has a binary head whose sign(BN(·)) is an integer
threshold, so its whole net runs in the bit domain.
"""

from __future__ import annotations

import ctypes
import os
import threading
from contextlib import contextmanager
from pathlib import Path

import numpy as np

from . import _kernels as K
from . import format as fmt
from ..errors import UserError

PATCH = 32


def _pack_weight_bits(packed: np.ndarray, cout: int, k: int, cin: int) -> tuple[np.ndarray, int]:
    """File bits (C_out, k·k·C_in/8, packbits over (k_h, k_w, C_in)) → engine layout: flat
    (C_out, kw) uint32 words (kw = k·k·C_in/32, bit c % 32 of word c // 32, LSB first) and kw."""
    bits = np.unpackbits(packed, axis=1, count=k * k * cin).reshape(cout, k * k, cin // 32, 32)
    words = (bits.astype(np.uint64) << np.arange(32, dtype=np.uint64)).sum(axis=3).astype(np.uint32)
    words = np.ascontiguousarray(words.reshape(cout, -1))
    return words.reshape(-1), words.shape[1]


def _blas_thread_funcs():
    """(setter, getter) ctypes functions of OpenBLAS's thread count, if the loaded BLAS exposes
    them (else (None, None))."""
    for prefix in ("scipy_openblas", "openblas"):
        for suffix in ("64_", ""):
            for lib in _loaded_libs():
                set_fn = getattr(lib, f"{prefix}_set_num_threads{suffix}", None)
                get_fn = getattr(lib, f"{prefix}_get_num_threads{suffix}", None)
                if set_fn is not None:
                    if get_fn is not None:
                        get_fn.restype = ctypes.c_int
                    return set_fn, get_fn
    return None, None


def _loaded_libs():
    """ctypes handles of the OpenBLAS libraries mapped into this process (Linux /proc; else none)."""
    try:
        with open("/proc/self/maps") as f:
            paths = {ln.split()[-1] for ln in f if "openblas" in ln.lower() and ".so" in ln}
    except OSError:
        paths = set()
    libs = []
    for p in sorted(paths):
        try:
            libs.append(ctypes.CDLL(p))
        except OSError:
            pass
    return libs


_BLAS = None  # (setter, getter) once looked up
_BLAS_LOCK = threading.Lock()


def _blas_funcs():
    """(setter, getter) of OpenBLAS's thread count, looked up once per process."""
    global _BLAS
    with _BLAS_LOCK:
        if _BLAS is None:
            _BLAS = _blas_thread_funcs()
    return _BLAS


@contextmanager
def _blas_threads(n: int):
    """OpenBLAS at ``n`` threads for the block, then back to its previous count (no-op when the
    loaded BLAS has no setter)."""
    set_fn, get_fn = _blas_funcs()
    if set_fn is None:
        yield
        return
    old = get_fn() if get_fn is not None else os.cpu_count() or 1
    set_fn(ctypes.c_int(n))
    try:
        yield
    finally:
        set_fn(ctypes.c_int(old))


@contextmanager
def threads(n: int):
    """Run the block with ``n`` numba threads and ``n`` OpenBLAS threads (``n`` ≤ 0: every core numba
    may use, ``NUMBA_NUM_THREADS``); both are restored afterwards (to their previous values: a
    surrounding setting, e.g. a benchmark's, is kept)."""
    import numba

    top = numba.config.NUMBA_NUM_THREADS
    n = top if n <= 0 else min(n, top)
    old = numba.get_num_threads()
    numba.set_num_threads(n)
    try:
        with _blas_threads(n):
            yield
    finally:
        numba.set_num_threads(old)


_threads = threads  # the name used inside the engine (``describe`` has a ``threads`` argument)


def _blas_single():
    """OpenBLAS at 1 thread for the block (restored after). The float tail's sgemms are small;
    OpenBLAS's own threads next to numba's OpenMP pool (which spins after each parallel
    region) made 2-thread describing slower than 1 thread (measured: 0.27–0.29 vs 0.23–0.25
    ms per descriptor for DidymosNet)."""
    return _blas_threads(1)


def _weight_matrix(w: np.ndarray) -> np.ndarray:
    """(C_out, C, k, k) conv weights → the (k·k·C, C_out) sgemm operand of channels-last im2col rows."""
    cout = w.shape[0]
    return np.ascontiguousarray(w.transpose(0, 2, 3, 1).reshape(cout, -1).T)


def _fp_conv(
    x: np.ndarray, w: np.ndarray, b: np.ndarray, stride: int, pad: int, blocked: bool = False, wm: np.ndarray | None = None
) -> np.ndarray:
    """Channels-last (N, H, W, C) f4 ⊛ (C_out, C, k, k) → (N, H', W', C_out), zero padding, one sgemm.

    The im2col rows are ordered (k_h, k_w, C), so each tap copies a contiguous run of C floats;
    for the non-overlapping 2×2/stride-2 convs of DidymosNet the gather is a plain reshape-transpose,
    and with ``blocked`` x is already in that order ((N, H/2, W/2, 2, 2, C) in (N, H, W, C)'s
    memory, as the trunk writes it), so it is a reshape. ``wm``: :func:`_weight_matrix` of w, if
    precomputed."""
    n, h, _, c = x.shape
    cout, _, k, _ = w.shape
    wm = _weight_matrix(w) if wm is None else wm
    if blocked:
        ho = h // k
        y = x.reshape(n * ho * ho, k * k * c) @ wm
        y += b
        return y.reshape(n, ho, ho, cout)
    if pad:
        x = np.pad(x, ((0, 0), (pad, pad), (pad, pad), (0, 0)))
        h += 2 * pad
    ho = (h - k) // stride + 1
    if k == stride and h == ho * k:
        cols = x.reshape(n, ho, k, ho, k, c).transpose(0, 1, 3, 2, 4, 5)
    else:
        win = np.lib.stride_tricks.sliding_window_view(x, (k, k), axis=(1, 2))[:, ::stride, ::stride]
        cols = win.transpose(0, 1, 2, 4, 5, 3)  # (N, H', W', k_h, k_w, C)
    cols = cols.reshape(n * ho * ho, k * k * c)
    y = cols @ wm
    y += b
    return y.reshape(n, ho, ho, cout)


def validate_model(header: dict, tensors: dict[str, np.ndarray]) -> None:
    """Check every header field against the layer table and every tensor's shape (UserError).

    The chain must be geometrically consistent (cin = previous cout, hin = previous hout,
    hout = (hin + 2·pad − k)/stride + 1, the head's output 1×1 with ``dim`` channels) and each
    tensor must have exactly the shape its layer implies, so the compiled kernels never index
    past a buffer. Names follow :mod:`didymosnet.engine.export`."""
    name = header.get("model", "?") if isinstance(header, dict) else "?"

    def bad(msg):
        raise UserError(f"model {name!r}: {msg}")

    def need_int(ly, key, lo, hi):
        v = ly.get(key)
        if not isinstance(v, int) or isinstance(v, bool) or not lo <= v <= hi:
            bad(f"layer {ly.get('name', '?')}: field {key!r} = {v!r} is not an integer in [{lo}, {hi}]")
        return v

    def shape(key, want):
        a = tensors.get(key)
        if a is None:
            bad(f"missing tensor {key}")
        if tuple(a.shape) != tuple(want):
            bad(f"tensor {key} has shape {tuple(a.shape)}, the layer table implies {tuple(want)}")
        if a.dtype.kind == "f" and not np.isfinite(a).all():
            bad(f"tensor {key} holds NaN or infinite values")

    if not isinstance(header, dict):
        bad("header is not a mapping")
    layers = header.get("layers")
    dim = header.get("dim")
    if not isinstance(dim, int) or isinstance(dim, bool) or not 8 <= dim <= 4096 or dim % 8:
        bad(f"descriptor dim {dim!r} is not a multiple of 8 in [8, 4096]")
    if not isinstance(layers, list) or len(layers) < 3 or not all(isinstance(ly, dict) for ly in layers):
        bad("layer table missing or too short")
    if layers[0].get("op") != "frn" or layers[0].get("hin") != PATCH:
        bad("the first layer must be the input FRN of a 32×32 patch")
    for k in ("gamma", "beta", "eps"):
        shape(f"L0.{k}", (1,))
    cprev, hprev = 1, PATCH
    for i, ly in enumerate(layers[1:], start=1):
        if ly.get("op") != "conv" or not isinstance(ly.get("binary"), bool):
            bad(f"layer {i}: expected a conv with a boolean 'binary'")
        cin, cout = need_int(ly, "cin", 1, 4096), need_int(ly, "cout", 1, 4096)
        k, st, pad = need_int(ly, "k", 1, 16), need_int(ly, "stride", 1, 16), need_int(ly, "pad", 0, 16)
        hin, hout = need_int(ly, "hin", 1, PATCH), need_int(ly, "hout", 1, PATCH)
        if cin != cprev or hin != hprev:
            bad(f"layer {ly.get('name', i)}: input {cin}×{hin}² does not follow the previous output {cprev}×{hprev}²")
        if hin + 2 * pad < k or hout != (hin + 2 * pad - k) // st + 1:
            bad(f"layer {ly.get('name', i)}: output side {hout} does not follow from k={k}, stride={st}, pad={pad}")
        if ly.get("scaling", "none") not in ("none", "k", "ijk"):
            bad(f"layer {ly.get('name', i)}: unknown scaling {ly.get('scaling')!r}")
        if ly.get("bias_order", "last") not in ("first", "last"):
            bad(f"layer {ly.get('name', i)}: bias_order must be 'first' or 'last', got {ly.get('bias_order')!r}")
        head = i == len(layers) - 1
        if head != (ly.get("name") == "head"):
            bad("the head must be the last layer, and only the last")
        if ly["binary"]:
            if (k * k * cin) % 8:
                bad(f"layer {ly.get('name', i)}: k·k·cin is not a multiple of 8")
            shape(f"L{i}.w", (cout, k * k * cin // 8))
            if tensors[f"L{i}.w"].dtype != np.uint8:
                bad(f"tensor L{i}.w must be uint8 bits")
        else:
            shape(f"L{i}.w", (cout, cin, k, k))
        if head:
            if hout != 1 or cout != dim:
                bad(f"head output {cout}×{hout}² is not the {dim}-D descriptor")
            if ly["binary"]:
                shape(f"L{i}.thr", (cout,))
                shape(f"L{i}.pol", (cout,))
                if not np.isin(tensors[f"L{i}.pol"], (-1, 1)).all():
                    bad("head polarity must be ±1")
            else:
                shape(f"L{i}.b", (cout,))
        else:
            for t in ("b", "gamma", "beta", "eps", "tau"):
                shape(f"L{i}.{t}", (cout,))
            if ly["binary"] and ly.get("scaling", "none") != "none":
                shape(f"L{i}.sk", (cout,))
                if ly["scaling"] == "ijk":
                    shape(f"L{i}.si", (hout,))
                    shape(f"L{i}.sj", (hout,))
        cprev, hprev = cout, hout
    if bool(header.get("binary_descriptor")) != bool(layers[-1]["binary"]) and layers[-1]["binary"]:
        bad("a binary head needs binary_descriptor = true")


def _frn_tlu(y: np.ndarray, g, be, eps, tau) -> np.ndarray:
    """FRN + TLU of channels-last (N, H, W, C) f4 (per-channel parameters (C,)), in place."""
    n, h, w, c = y.shape
    K.frn_tlu_cl(y.reshape(n, h * w, c), g, be, eps, tau)
    return y


class Engine:
    """A loaded ``.dnet`` model. Options: ``threads`` (worker threads for :meth:`describe`, numba +
    BLAS; 0, the default: every core, as OpenCV's SIFT uses them), ``chunk`` (patches per parallel
    work item of the binary trunk), ``tail_block`` (patches per block of the batched float tail)."""

    default_conf = {"threads": 0, "chunk": 16, "tail_block": 256}

    def __init__(self, header: dict, tensors: dict[str, np.ndarray], **conf) -> None:
        bad = set(conf) - set(self.default_conf)
        if bad:
            raise ValueError(f"unknown Engine option(s) {sorted(bad)}; valid: {sorted(self.default_conf)}")
        self.conf = {**self.default_conf, **conf}
        validate_model(header, tensors)
        self.header = header
        self.name = header.get("model", "?")
        self.dim = int(header["dim"])
        self.binary = bool(header["binary_descriptor"])
        if header.get("sum_lanes") != 8 or header.get("patch") != PATCH or header.get("input") != "uint8/255":
            raise UserError(f"model {self.name!r}: unsupported engine header settings")
        try:
            self._build(header["layers"], tensors)
        except (KeyError, TypeError, ValueError, IndexError) as e:
            if isinstance(e, UserError):
                raise
            raise UserError(f"model {self.name!r}: malformed layer table ({type(e).__name__}: {e})") from None

    @classmethod
    def load(cls, path, **conf) -> "Engine":
        """Read, verify and prepare a ``.dnet`` file (UserError if it is bad)."""
        header, tensors = fmt.read(path)
        return cls(header, tensors, **conf)

    # -- construction ------------------------------------------------------------------
    def _build(self, layers: list[dict], t: dict[str, np.ndarray]) -> None:
        if layers[0]["op"] != "frn" or layers[1]["op"] != "conv" or layers[1]["binary"]:
            raise UserError(f"model {self.name!r}: expected input FRN then a full-precision first conv")
        l1 = layers[1]
        if (l1["cin"], l1["k"], l1["stride"], l1["pad"], l1["hin"]) != (1, 3, 1, 1, PATCH) or l1["cout"] % 32:
            raise UserError(f"model {self.name!r}: first conv must be 1→32k, 3×3, stride 1, pad 1")
        # [γ, β, ε] of the input FRN, then 1 if the first conv's FMA chain starts from its bias (the
        # exporting torch's order, export._conv0_bias_order; files without the field: added last)
        first = float(l1.get("bias_order", "last") == "first")
        self.f0 = np.array([t["L0.gamma"][0], t["L0.beta"][0], t["L0.eps"][0], first], np.float32)
        self.w0 = np.ascontiguousarray(t["L1.w"].reshape(l1["cout"], 9), np.float32)
        self.fb0 = np.concatenate([t[f"L1.{k}"] for k in ("b", "gamma", "beta", "eps", "tau")]).astype(np.float32)
        run = [i for i in range(2, len(layers)) if layers[i]["binary"]]
        if not run or run != list(range(2, 2 + len(run))):
            raise UserError(f"model {self.name!r}: binary layers must follow the first conv in one run")
        self.npad0 = layers[2]["pad"]
        tabs, wparts, fparts = [], [], []
        woff = foff = 0
        self.trunk_out = None
        fblk = 0
        for i in run:
            ly = layers[i]
            cin, cout, k = ly["cin"], ly["cout"], ly["k"]
            if cin % 32 or cout % 32 and ly["name"] != "head":
                raise UserError(f"model {self.name!r}: layer {ly['name']}: channels must be multiples of 32")
            w, kw = _pack_weight_bits(t[f"L{i}.w"], cout, k, cin)
            is_head = ly["name"] == "head"
            nxt = layers[i + 1] if i + 1 < len(layers) else None
            if is_head:
                if ly.get("norm") != "bn_threshold":
                    raise UserError(f"model {self.name!r}: binary head needs norm 'bn_threshold'")
                mode, npad = K.MODE_HEAD, 0
                f = np.concatenate([t[f"L{i}.thr"], t[f"L{i}.pol"]]).astype(np.float32)
                if np.abs(t[f"L{i}.thr"]).max() > 2**24:
                    raise UserError(f"model {self.name!r}: head threshold out of range")
            else:
                if nxt is not None and nxt["binary"]:
                    mode, npad = K.MODE_BITS, nxt["pad"]
                else:
                    mode, npad = K.MODE_FLOAT, 0
                    self.trunk_out = (cout, ly["hout"])
                    # the float tail's first conv reads 2×2 blocks when it is 2×2/stride 2, unpadded
                    fblk = int(nxt is not None and (nxt["k"], nxt["stride"], nxt["pad"]) == (2, 2, 0) and ly["hout"] % 2 == 0)
                parts = [t[f"L{i}.{k}"] for k in ("b", "gamma", "beta", "eps", "tau")]
                scal = {"none": 0, "k": 1, "ijk": 2}[ly["scaling"]]
                if scal >= 1:
                    parts.append(t[f"L{i}.sk"])
                if scal == 2:
                    parts += [t[f"L{i}.si"], t[f"L{i}.sj"]]
                f = np.concatenate(parts).astype(np.float32)
            P = ly["hout"] ** 2
            fits = (
                cin // 32 * (ly["hin"] + 2 * ly["pad"]) ** 2 <= K.A_MAX
                and kw * P <= K.ROWS_MAX
                and max(4 * P, cout) <= K.ACC_MAX
                and cout * P <= K.Z_MAX
                and 32 * cout + 128 <= K.LEV_MAX
                and (cout // 32) * (ly["hout"] + 2 * npad) ** 2 <= K.A_MAX
            )
            if not fits:
                raise UserError(f"model {self.name!r}: layer {ly['name']} is larger than the engine's buffers")
            row = np.zeros(K.N_COLS, np.int64)
            row[[K.T_CIN, K.T_COUT, K.T_K, K.T_S, K.T_PAD, K.T_HIN, K.T_HOUT]] = (
                cin,
                cout,
                k,
                ly["stride"],
                ly["pad"],
                ly["hin"],
                ly["hout"],
            )
            row[K.T_CW], row[K.T_KW], row[K.T_WOFF], row[K.T_FOFF] = cin // 32, kw, woff, foff
            row[K.T_SCAL] = {"none": 0, "k": 1, "ijk": 2}[ly.get("scaling", "none")]
            row[K.T_MODE], row[K.T_NPAD], row[K.T_KK] = mode, npad, k * k * cin
            row[K.T_WTOFF] = row[K.T_WNOFF] = -1
            row[K.T_FBLK] = fblk if mode == K.MODE_FLOAT else 0
            if ly["hout"] ** 2 <= K.SMALL_P:  # + a transposed copy for the channel-vectorised GEMM
                row[K.T_WTOFF] = woff + len(w)
                w = np.concatenate([w, np.ascontiguousarray(w.reshape(cout, kw).T).reshape(-1)])
            elif K.TILE_NIBBLE:  # + the weights' nibbles for the AVX2 register tile
                row[K.T_WNOFF] = woff + len(w)
                w = np.concatenate([w, K.nibble_weights(w)])
            tabs.append(row)
            wparts.append(w)
            fparts.append(f)
            woff += len(w)
            foff += len(f)
        self.tabs = np.stack(tabs)
        self.tail_blocked = bool(self.tabs[:, K.T_FBLK].any())
        self.wbits = np.concatenate(wparts)
        self.fpar = np.concatenate(fparts)
        self.head_binary = layers[run[-1]]["name"] == "head"
        self.tail = []
        for i in range(run[-1] + 1, len(layers)):
            ly = layers[i]
            w = t[f"L{i}.w"].astype(np.float32)
            entry = {
                "w": w,
                "wm": _weight_matrix(w),
                "b": t[f"L{i}.b"].astype(np.float32),
                "stride": ly["stride"],
                "pad": ly["pad"],
                "head": ly["name"] == "head",
            }
            if not entry["head"]:
                entry.update({k: t[f"L{i}.{k}"].astype(np.float32) for k in ("gamma", "beta", "eps", "tau")})
            elif ly.get("norm") != "bn_folded":
                raise UserError(f"model {self.name!r}: float head needs norm 'bn_folded'")
            self.tail.append(entry)
        if self.head_binary != (not self.tail) or (self.head_binary and not self.binary):
            raise UserError(f"model {self.name!r}: inconsistent head")

    # -- inference ---------------------------------------------------------------------
    @property
    def out_shape(self) -> tuple[int, np.dtype]:
        """(columns, dtype) of :meth:`describe`'s output."""
        return (self.dim // 8, np.dtype(np.uint8)) if self.binary else (self.dim, np.dtype(np.float32))

    def _check(self, patches) -> np.ndarray:
        p = patches
        if not isinstance(p, np.ndarray):
            raise ValueError(f"expected a numpy uint8 array of patches (N, {PATCH}, {PATCH}), got {type(p).__name__}")
        if p.ndim == 4 and p.shape[1] == 1:
            p = p[:, 0]
        if p.ndim != 3 or p.shape[1:] != (PATCH, PATCH):
            raise ValueError(f"expected uint8 patches of shape (N, {PATCH}, {PATCH}) or (N, 1, {PATCH}, {PATCH}), got {p.shape}")
        if p.dtype != np.uint8:
            raise ValueError(f"expected uint8 patches (N, {PATCH}, {PATCH}), got dtype {p.dtype}")
        return np.ascontiguousarray(p)

    def describe(self, patches: np.ndarray, threads: int | None = None) -> np.ndarray:
        """uint8 (N, 32, 32) patches → (N, 128) float32 unit vectors or (N, 32) uint8 packed bits."""
        p = self._check(patches)
        cols, dt = self.out_shape
        n = len(p)
        if n == 0:
            return np.zeros((0, cols), dt)
        with _threads(int(self.conf["threads"] if threads is None else threads)):
            return self._describe(p)

    def _describe(self, p: np.ndarray) -> np.ndarray:
        n = len(p)
        chunk = int(self.conf["chunk"])
        if self.head_binary:
            out_bits = np.zeros((n, self.dim // 8), np.uint8)
            K.run_trunk(
                p,
                self.f0,
                self.w0,
                self.fb0,
                self.npad0,
                self.tabs,
                self.wbits,
                self.fpar,
                np.zeros((n, 1), np.float32),
                out_bits,
                chunk,
            )
            return out_bits
        # trunk then float tail, block by block: the trunk's float output (32 KB per patch) is
        # consumed while still in cache, and the tail's im2col copies and BLAS calls stay
        # cache-sized (one tail call on 5000 patches, a 164 MB array, ran 3× slower per patch)
        c, h = self.trunk_out
        step = int(self.conf["tail_block"])
        out = np.empty((n, self.dim), np.float32)
        trunk = np.empty((min(n, step), c * h * h), np.float32)
        no_bits = np.zeros((min(n, step), 1), np.uint8)
        for i in range(0, n, step):
            m = min(step, n - i)
            K.run_trunk(
                p[i : i + m],
                self.f0,
                self.w0,
                self.fb0,
                self.npad0,
                self.tabs,
                self.wbits,
                self.fpar,
                trunk[:m],
                no_bits[:m],
                chunk,
            )
            with _blas_single():
                out[i : i + m] = self._tail(trunk[:m].reshape(m, h, h, c))
        if self.binary:
            return np.packbits(out >= 0, axis=1)
        return out

    def _tail(self, x: np.ndarray) -> np.ndarray:
        """Float tail of channels-last trunk output (B, H, W, C) → (B, D) (unit vectors for float models)."""
        for i, e in enumerate(self.tail):
            x = _fp_conv(x, e["w"], e["b"], e["stride"], e["pad"], blocked=i == 0 and self.tail_blocked, wm=e["wm"])
            if not e["head"]:
                x = _frn_tlu(x, e["gamma"], e["beta"], e["eps"], e["tau"])
        x = x.transpose(0, 3, 1, 2).reshape(len(x), -1)  # torch's (C, H, W) flatten order
        if self.binary:
            return x
        norm = np.sqrt(np.einsum("ij,ij->i", x, x))[:, None]
        return x / np.maximum(norm, 1e-12)

    def warmup(self) -> None:
        """Compile and touch every kernel once (first call JIT-compiles, cached on disk)."""
        self.describe(np.zeros((2, PATCH, PATCH), np.uint8))

    def __repr__(self) -> str:
        return f"Engine({self.name!r}, dim={self.dim}, binary={self.binary}, threads={self.conf['threads']})"


def load(path, **conf) -> Engine:
    """Shorthand for :meth:`Engine.load`."""
    return Engine.load(Path(path), **conf)
