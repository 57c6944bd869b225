"""Patch dataset files (HDF5) and fast reading for training.

File layout (one file per dataset; N patches, M images, E pairwise correspondences)::

    /patches        (N, 32, 32) uint8   chunked (512, 32, 32)
    /track          (N,) int64          track id: one 3-D surface point, >= 2 patches
    /image_index    (N,) int32          row of /images the patch was cut from
    /scene          (N,) int16          index into attrs["scenes"]
    /image_id       (N,) int32          image id within its scene
    /xy             (N, 2) float32      keypoint, pixels (OpenCV: top-left pixel centre (0,0))
    /scale          (N,) float32        η (SIFT σ, or FAST octave scale); patch side 16η / 31η
    /angle          (N,) float32        keypoint orientation, radians, math convention
    /gsd            (N,) float32        ground sample distance at the keypoint, scene units/px
    /images/scene, /images/image_id (M,), /images/R (M, 3, 3) body→camera rotation,
    /images/center (M, 3) camera centre in the body frame, /images/name (M,) str
    /edges/a, /edges/b (E,) int64 patch rows of each kept correspondence,
    /edges/residual (E,) float32 px (exact projection of a's keypoint to b's keypoint),
    /edges/perspective (E,) float32 degrees

    attrs: complete (bool), version, format, detector, seed, config (JSON),
           scenes (JSON list of scene folders), bodies (JSON), stats (JSON), build_seconds

A build writes ``FILE.partial`` (``complete=False``) and renames it to ``FILE`` at the
end; see :mod:`didymosnet.patches.build` for resuming.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from ..errors import UserError

FORMAT = "didymosnet-patches"
FORMAT_VERSION = 1
CHUNK = 512

_PATCH_FIELDS = {
    "track": (np.int64, ()),
    "image_index": (np.int32, ()),
    "scene": (np.int16, ()),
    "image_id": (np.int32, ()),
    "xy": (np.float32, (2,)),
    "scale": (np.float32, ()),
    "angle": (np.float32, ()),
    "gsd": (np.float32, ()),
}
_IMAGE_FIELDS = {"scene": (np.int16, ()), "image_id": (np.int32, ()), "R": (np.float64, (3, 3)), "center": (np.float64, (3,))}
_EDGE_FIELDS = {"a": (np.int64, ()), "b": (np.int64, ()), "residual": (np.float32, ()), "perspective": (np.float32, ())}


def _create(group, name, dtype, shape, chunk=CHUNK):
    return group.create_dataset(name, shape=(0, *shape), maxshape=(None, *shape), dtype=dtype, chunks=(chunk, *shape))


def _append(ds, arr):
    arr = np.asarray(arr, ds.dtype)
    n = ds.shape[0]
    ds.resize(n + len(arr), axis=0)
    if len(arr):
        ds[n:] = arr


class PatchWriter:
    """Appends patches scene by scene to an open ``h5py.File`` (see module layout)."""

    def __init__(self, f, create: bool, out: int = 32):
        import h5py

        self.f = f
        if create:
            _create(f, "patches", np.uint8, (out, out))
            for k, (dt, sh) in _PATCH_FIELDS.items():
                _create(f, k, dt, sh)
            g = f.create_group("images")
            for k, (dt, sh) in _IMAGE_FIELDS.items():
                _create(g, k, dt, sh, 256)
            g.create_dataset("name", shape=(0,), maxshape=(None,), dtype=h5py.string_dtype(), chunks=(256,))
            e = f.create_group("edges")
            for k, (dt, sh) in _EDGE_FIELDS.items():
                _create(e, k, dt, sh, 4096)

    @property
    def n_patches(self) -> int:
        return int(self.f["patches"].shape[0])

    @property
    def n_images(self) -> int:
        return int(self.f["images/image_id"].shape[0])

    def finish(
        self,
        *,
        source: str,
        builder_version: int,
        detector: str,
        conf: dict,
        scenes: list,
        bodies: list,
        scene_stats: list,
        n_edges: int,
        track_offset: int,
        stats: dict,
        seconds: float,
    ) -> None:
        """Write the attributes of a complete file built in one pass (the real-image sources)."""
        self.f.attrs.update(
            format=FORMAT,
            version=FORMAT_VERSION,
            builder_version=builder_version,
            source=source,
            complete=True,
            detector=detector,
            seed=conf["seed"],
            config=json.dumps(conf, sort_keys=True),
            scenes=json.dumps(scenes),
            bodies=json.dumps(bodies),
            scene_stats=json.dumps(scene_stats),
            n_patches=self.n_patches,
            n_images=self.n_images,
            n_edges=n_edges,
            track_offset=track_offset,
            stats=json.dumps(stats),
            build_seconds=seconds,
        )

    def truncate(self, n_patches: int, n_images: int, n_edges: int) -> None:
        """Cut every dataset back to the given lengths (undo a half-written scene)."""
        self.f["patches"].resize(n_patches, axis=0)
        for k in _PATCH_FIELDS:
            self.f[k].resize(n_patches, axis=0)
        for k in (*_IMAGE_FIELDS, "name"):
            self.f["images"][k].resize(n_images, axis=0)
        for k in _EDGE_FIELDS:
            self.f["edges"][k].resize(n_edges, axis=0)

    def add_images(self, scene: int, image_ids, R, center, names) -> int:
        """Append image rows; returns the row of the first one."""
        first = self.n_images
        g = self.f["images"]
        m = len(image_ids)
        _append(g["scene"], np.full(m, scene))
        _append(g["image_id"], image_ids)
        _append(g["R"], R)
        _append(g["center"], center)
        ds = g["name"]
        ds.resize(first + m, axis=0)
        if m:
            ds[first:] = list(names)
        return first

    def add_patches(self, patches, **fields) -> int:
        """Append patches with their per-patch fields; returns the row of the first one."""
        first = self.n_patches
        _append(self.f["patches"], patches)
        for k in _PATCH_FIELDS:
            _append(self.f[k], fields[k])
        return first

    def add_edges(self, **fields) -> None:
        for k in _EDGE_FIELDS:
            _append(self.f["edges"][k], fields[k])


def _read_attrs(f, path) -> dict:
    """All file attributes; text ones through :func:`didymosnet.features.h5files.get_texts` (a damaged
    variable-length string makes libhdf5 loop for ever; it is read in a child with a timeout)."""
    import h5py

    from ..features.h5files import get_texts

    out, text = {}, []
    for k in f.attrs:
        if h5py.check_string_dtype(f.attrs.get_id(k).dtype) is not None:
            text.append(k)
        else:
            out[k] = f.attrs[k]
    out.update(zip(text, get_texts([(f, k) for k in text], path)))
    return out


class PatchDataset:
    """A patch file opened for training/evaluation.

    ``in_memory=True`` (default) reads all patches into one (N, 32, 32) uint8 array once
    (a 500k-patch file is 512 MB); otherwise patches are read from the file on demand.
    Per-patch metadata is always loaded: ``track``, ``image_index``, ``scene``,
    ``image_id``, ``xy``, ``scale``, ``angle``, ``gsd``; images: ``image_R`` (M, 3, 3).
    """

    def __init__(self, path, in_memory: bool = True, allow_incomplete: bool = False):
        import h5py

        self.path = Path(path)
        if not self.path.is_file():
            raise UserError(f"patch file not found: {self.path}")
        try:
            self._f = h5py.File(self.path, "r")
        except OSError as e:
            raise UserError(f"cannot open patch file {self.path}: {e}") from None
        f = self._f
        try:
            self.attrs = _read_attrs(f, self.path)
            if self.attrs.get("format") != FORMAT:
                raise UserError(f"{self.path} is not a didymosnet patch file")
            if not bool(self.attrs.get("complete", False)) and not allow_incomplete:
                raise UserError(
                    f"{self.path} is incomplete (interrupted build); finish it with `didymosnet make-patches ... --resume`"
                )
            self._read(f, in_memory)
        except UserError:
            f.close()
            raise
        except (KeyError, OSError, ValueError, TypeError, IndexError) as e:
            f.close()
            first = (str(e).splitlines() or [""])[0][:120]
            raise UserError(f"{self.path}: damaged patch file ({type(e).__name__}: {first})") from None

    def _read(self, f, in_memory: bool) -> None:
        """Read and check the layout: every per-patch field has one row per patch, indices in range."""
        import h5py

        self.config = json.loads(self.attrs.get("config", "{}"))
        self.stats = json.loads(self.attrs.get("stats", "{}"))
        pds = f["patches"]
        if not isinstance(pds, h5py.Dataset) or pds.dtype != np.uint8 or pds.ndim != 3 or pds.shape[1] != pds.shape[2]:
            raise UserError(f"{self.path}: 'patches' must be (N, S, S) uint8, got {pds.shape} {pds.dtype}")
        n = pds.shape[0]
        for k, (dt, sh) in _PATCH_FIELDS.items():
            a = f[k][:]
            if a.shape != (n, *sh) or a.dtype.kind != np.dtype(dt).kind:
                raise UserError(f"{self.path}: field {k!r} is {a.dtype} {a.shape}, expected {np.dtype(dt)} {(n, *sh)}")
            setattr(self, k, a)
        self.image_R = f["images/R"][:]
        self.image_scene = f["images/scene"][:]
        self.image_ids = f["images/image_id"][:]
        m = len(self.image_R)
        if (
            self.image_R.shape != (m, 3, 3)
            or self.image_R.dtype.kind != "f"
            or len(self.image_scene) != m
            or len(self.image_ids) != m
        ):
            raise UserError(f"{self.path}: the image table is inconsistent")
        if n and (self.image_index.min() < 0 or self.image_index.max() >= m):
            raise UserError(f"{self.path}: image_index out of range (0..{m - 1})")
        if not np.isfinite(self.image_R).all() or not np.isfinite(self.xy).all():
            raise UserError(f"{self.path}: NaN or infinite poses or keypoints")
        self.edges = {k: f["edges"][k][:] for k in _EDGE_FIELDS}
        self.patches = pds[:] if in_memory else pds

    def __len__(self) -> int:
        return len(self.track)

    def __getitem__(self, idx) -> np.ndarray:
        """Patches (uint8) at integer indices (sorted internally when read from disk)."""
        if isinstance(self.patches, np.ndarray):
            return self.patches[idx]
        idx = np.asarray(idx)
        if idx.ndim == 0:
            return self.patches[int(idx)]
        uniq, inv = np.unique(idx, return_inverse=True)  # h5py needs increasing, unique indices
        return self.patches[uniq][inv]

    @property
    def n_tracks(self) -> int:
        return int(len(np.unique(self.track)))

    def perspective(self, i, j) -> np.ndarray:
        """Perspective change (degrees) between the images of patches i and j (arrays)."""
        Ri, Rj = self.image_R[self.image_index[i]], self.image_R[self.image_index[j]]
        tr = np.einsum("...ab,...ab->...", Ri, Rj)
        return np.degrees(np.arccos(np.clip((tr - 1.0) / 2.0, -1.0, 1.0)))

    def close(self) -> None:
        self._f.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


class ConcatPatches:
    """Several :class:`PatchDataset` s as one: rows concatenated in order, track ids offset so that
    no two sources share a track. ``source`` (N,) int: which dataset each row came from."""

    def __init__(self, datasets: list):
        self.datasets = list(datasets)
        sizes = [len(d) for d in self.datasets]
        self.offsets = np.r_[0, np.cumsum(sizes)].astype(np.int64)
        tr, off = [], 0
        for d in self.datasets:
            tr.append(d.track.astype(np.int64) + off)
            off += int(d.track.max()) + 1 if len(d) else 0
        self.track = np.concatenate(tr) if tr else np.zeros(0, np.int64)
        self.source = np.repeat(np.arange(len(sizes)), sizes)
        self.path = " + ".join(str(d.path) for d in self.datasets)

    def __len__(self) -> int:
        return int(self.offsets[-1])

    def _split(self, idx):
        idx = np.asarray(idx, np.int64)
        s = np.searchsorted(self.offsets, idx, side="right") - 1
        return s, idx - self.offsets[s]

    def __getitem__(self, idx) -> np.ndarray:
        idx = np.asarray(idx, np.int64)
        if idx.ndim == 0:
            s, j = self._split(idx)
            return self.datasets[int(s)][int(j)]
        s, j = self._split(idx)
        out = np.empty((len(idx), *self.datasets[0].patches.shape[1:]), np.uint8)
        for k in np.unique(s):
            m = s == k
            out[m] = self.datasets[k][j[m]]
        return out

    def perspective(self, i, j) -> np.ndarray:
        """Degrees between the images of rows i and j; NaN across sources (never a pair)."""
        si, ii = self._split(i)
        sj, jj = self._split(j)
        out = np.full(np.broadcast(si, sj).shape, np.nan)
        for k in np.unique(si):
            m = (si == k) & (sj == k)
            if m.any():
                out[m] = self.datasets[k].perspective(ii[m], jj[m])
        return out

    def close(self) -> None:
        for d in self.datasets:
            d.close()


def track_pairs(track: np.ndarray, perspective_fn, max_perspective: float = 60.0):
    """All within-track patch pairs (i < j) whose perspective change ≤ ``max_perspective``.

    Vectorised per track size. Returns (a (P,), b (P,), track id (P,)) sorted by track.
    """
    order = np.argsort(track, kind="stable")
    t = track[order]
    starts = np.flatnonzero(np.r_[True, t[1:] != t[:-1]]) if len(t) else np.zeros(0, np.int64)
    sizes = np.diff(np.r_[starts, len(t)])
    A, B = [], []
    for k in np.unique(sizes):
        if k < 2:
            continue
        st = starts[sizes == k]
        members = order[st[:, None] + np.arange(k)[None, :]]  # (n_k, k)
        iu, ju = np.triu_indices(k, 1)
        a, b = members[:, iu].ravel(), members[:, ju].ravel()
        ok = perspective_fn(a, b) <= max_perspective
        A.append(a[ok])
        B.append(b[ok])
    if not A:
        z = np.zeros(0, np.int64)
        return z, z, z
    a, b = np.concatenate(A), np.concatenate(B)
    tid = track[a]
    s = np.argsort(tid, kind="stable")
    return a[s], b[s], tid[s]


class PairSampler:
    """Batches of matching patch pairs for training with in-batch negatives.

    Each batch holds ``batch_pairs`` pairs (2·P patches) from P *distinct* tracks, so any
    two patches of different pairs show different surface points. Only pairs whose
    perspective change is ≤ ``max_perspective`` degrees are used (paper, "Training
    Details"). One epoch visits every track having such a pair once, in a random order; the
    pair of each track is drawn anew each epoch. Reproducible: epoch e uses
    ``np.random.default_rng([seed, e])``.
    """

    def __init__(
        self,
        dataset: PatchDataset,
        batch_pairs: int = 512,
        max_perspective: float = 60.0,
        seed: int = 0,
        drop_last: bool = True,
        source: np.ndarray | None = None,
        weights: list[float] | None = None,
    ):
        self.ds = dataset
        self.batch_pairs = int(batch_pairs)
        self.seed = int(seed)
        self.drop_last = drop_last
        self.epoch = 0
        a, b, tid = track_pairs(dataset.track, dataset.perspective, max_perspective)
        self._a, self._b = a, b
        self.tracks, self._start, self._count = np.unique(tid, return_index=True, return_counts=True)
        if len(self.tracks) < self.batch_pairs and drop_last:
            raise UserError(
                f"{dataset.path}: only {len(self.tracks)} tracks have a pair within "
                f"{max_perspective}°, fewer than batch_pairs={self.batch_pairs}"
            )
        self.per_source = None
        if weights is not None:
            self._init_mix(np.asarray(source), [float(w) for w in weights])

    def _init_mix(self, source: np.ndarray, weights: list[float]) -> None:
        """Fixed pairs per batch from each source: ``batch_pairs`` split by ``weights``
        (largest remainder). ``source`` (N,) is the source of every patch row."""
        w = np.asarray(weights, np.float64)
        if len(w) != int(source.max()) + 1 or np.any(w < 0) or w.sum() <= 0:
            raise UserError(f"data.weights must be {int(source.max()) + 1} non-negative numbers, not all 0; got {weights}")
        quota = w / w.sum() * self.batch_pairs
        n = np.floor(quota).astype(np.int64)
        n[np.argsort(-(quota - n), kind="stable")[: self.batch_pairs - n.sum()]] += 1
        track_src = source[self._a[self._start]]
        self.per_source = [(int(n[k]), np.flatnonzero(track_src == k)) for k in range(len(w))]
        for k, (nk, idx) in enumerate(self.per_source):
            if nk > len(idx):
                raise UserError(
                    f"source {k} of the training data has {len(idx)} tracks with a pair, fewer than "
                    f"its {nk} pairs per batch (weight {weights[k]}); lower its weight or the batch size"
                )

    @property
    def n_pairs(self) -> int:
        return len(self._a)

    def __len__(self) -> int:
        n = len(self.tracks)
        return n // self.batch_pairs if self.drop_last else -(-n // self.batch_pairs)

    def batches(self, epoch: int):
        """Yield (ia, ib) (P,) patch-index arrays for one epoch."""
        rng = np.random.default_rng([self.seed, int(epoch)])
        if self.per_source is not None:
            yield from self._mixed_batches(rng)
            return
        perm = rng.permutation(len(self.tracks))
        pick = self._start[perm] + (rng.random(len(perm)) * self._count[perm]).astype(np.int64)
        a, b = self._a[pick], self._b[pick]
        swap = rng.random(len(pick)) < 0.5
        a, b = np.where(swap, b, a), np.where(swap, a, b)
        P = self.batch_pairs
        for i in range(len(self)):
            yield a[i * P : (i + 1) * P], b[i * P : (i + 1) * P]

    def _mixed_batches(self, rng):
        """Batches of a weighted mix: each source walks its own permutation of its tracks (a fresh
        one when fewer tracks are left than its share of a batch), so tracks stay distinct within a batch."""
        streams = [[rng.permutation(idx), 0] for _, idx in self.per_source]
        P = self.batch_pairs
        for _ in range(len(self)):
            parts = []
            for k, (nk, idx) in enumerate(self.per_source):
                if nk == 0:
                    continue
                perm, pos = streams[k]
                if pos + nk > len(perm):
                    perm, pos = rng.permutation(idx), 0
                parts.append(perm[pos : pos + nk])
                streams[k] = [perm, pos + nk]
            t = np.concatenate(parts)
            pick = self._start[t] + (rng.random(len(t)) * self._count[t]).astype(np.int64)
            a, b = self._a[pick], self._b[pick]
            swap = rng.random(len(pick)) < 0.5
            yield np.where(swap, b, a)[:P], np.where(swap, a, b)[:P]

    def __iter__(self):
        yield from self.batches(self.epoch)
        self.epoch += 1

    def get(self, ia, ib) -> np.ndarray:
        """(2P, 32, 32) uint8: patches ia then ib (row k and P+k are a matching pair)."""
        return self.ds[np.concatenate([ia, ib])]
