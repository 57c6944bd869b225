"""``track``: frame-to-frame feature tracking with persistent track ids.

Each frame is matched to the previous one (mutual NN + optional ratio test), the matches
are verified with a fundamental-matrix RANSAC, and every inlier keypoint inherits the
track id of its match in the previous frame; every other keypoint starts a new track.
A track therefore has no gaps: it ends the first time it is not matched.

Tracks file layout (h5), file attributes ``feature``, ``version``, ``n_frames`` and the
statistics of :func:`track_stats` (JSON in ``stats``)::

    frame_names          (F,) str      frame names (path relative to the root, or GIF/0000)
    frames/<f:04d>/keypoints   (N_f, 2) float32  OpenCV pixel convention, original pixels
    frames/<f:04d>/track_ids   (N_f,) int64      track id of each keypoint
    frames/<f:04d>/n_putative, n_inliers (attrs)  matching to frame f−1 (−1 for frame 0)
    observations/track_id    (M,) int64   all observations of tracks seen in >= 2 frames,
    observations/frame       (M,) int32   sorted by (track_id, frame)
    observations/xy          (M, 2) float32
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field

import numpy as np

from ..errors import UserError
from ..features.masks import load_mask
from .images import collect_images
from .matching import RANSAC_PX, match_pair


@dataclass
class Tracks:
    frame_names: list[str]
    keypoints: list[np.ndarray]  # per frame (N_f, 2)
    track_ids: list[np.ndarray]  # per frame (N_f,)
    n_putative: list[int] = field(default_factory=list)
    n_inliers: list[int] = field(default_factory=list)
    feature: str = ""
    version: str = ""

    def lengths(self) -> np.ndarray:
        """Length in frames of every track (including length-1 'tracks' of unmatched keypoints)."""
        if not self.track_ids:
            return np.zeros(0, np.int64)
        ids = np.concatenate(self.track_ids)
        return np.bincount(ids) if len(ids) else np.zeros(0, np.int64)

    def observations(self, min_length: int = 2):
        """(track_id, frame, xy) of tracks seen in at least ``min_length`` frames."""
        lens = self.lengths()
        tid, fr, xy = [], [], []
        for f, (k, t) in enumerate(zip(self.keypoints, self.track_ids)):
            keep = lens[t] >= min_length if len(t) else np.zeros(0, bool)
            tid.append(t[keep])
            fr.append(np.full(int(keep.sum()), f, np.int32))
            xy.append(k[keep])
        if not tid:
            return np.zeros(0, np.int64), np.zeros(0, np.int32), np.zeros((0, 2), np.float32)
        tid, fr, xy = np.concatenate(tid), np.concatenate(fr), np.concatenate(xy).reshape(-1, 2)
        o = np.lexsort((fr, tid))
        return tid[o].astype(np.int64), fr[o], xy[o].astype(np.float32)


def track_stats(tr: Tracks) -> dict:
    """Track-length statistics over tracks seen in >= 2 frames (lengths in frames)."""
    lens = tr.lengths()
    long = lens[lens >= 2]
    return {
        "n_frames": len(tr.frame_names),
        "n_tracks": int(len(long)),
        "mean_length": float(long.mean()) if len(long) else 0.0,
        "median_length": float(np.median(long)) if len(long) else 0.0,
        "max_length": int(long.max()) if len(long) else 0,
        "n_tracks_ge5": int((long >= 5).sum()),
        "mean_keypoints": float(np.mean([len(k) for k in tr.keypoints])) if tr.keypoints else 0.0,
        "mean_inliers": float(np.mean(tr.n_inliers[1:])) if len(tr.n_inliers) > 1 else 0.0,
    }


def track_sequence(
    inputs,
    extractor,
    mask=None,
    ratio=None,
    ransac_px=RANSAC_PX,
    progress=True,
    frames: list[np.ndarray] | None = None,
    skipped: list | None = None,
) -> tuple[Tracks, list[np.ndarray]]:
    """Track features through a sequence → (Tracks, frames as uint8 images).

    ``inputs``: a folder, glob, list, GIF or video (frames in name order); or pass ``frames``.
    ``mask``: None, "tag" or a mask image file (nonzero = use). Unreadable frames are reported on
    stderr, appended to ``skipped`` as (name, reason) and left out.
    """
    skipped = skipped if skipped is not None else []
    from tqdm import tqdm

    from .extract import extract_image

    if frames is None:
        import sys

        items, _ = collect_images(inputs)
        if len(items) < 2:
            if len(items) == 1:
                items[0].load()  # an unreadable GIF or video counts as one frame: give its own error first
            raise UserError(f"need at least 2 frames to track, got {len(items)}")
        names, frames = [], []
        for it in tqdm(items, desc="read", unit="frame", disable=not progress):
            try:
                frames.append(it.load())
                names.append(it.name)
            except UserError as e:  # a corrupt frame is skipped (tracks then bridge it), reported once
                skipped.append((it.name, str(e)))
                print(f"didymosnet track: skipped {it.name}: {e}", file=sys.stderr)
    else:
        names = [f"{i:04d}" for i in range(len(frames))]
    if len(frames) < 2:
        raise UserError(f"need at least 2 frames to track, got {len(frames)}")
    masks = {}
    feats = []
    for img in tqdm(frames, desc=f"track {extractor.name}", unit="frame", disable=not progress):
        if img.shape not in masks:
            masks[img.shape] = load_mask(mask, img.shape)
        feats.append(extract_image(extractor, img, masks[img.shape]))
    tr = link_tracks(names, feats, ratio, ransac_px)
    tr.feature, tr.version = extractor.name, extractor.version
    return tr, frames


def link_tracks(names, feats, ratio=None, ransac_px=RANSAC_PX, pairs=None) -> Tracks:
    """Chain per-frame features (dicts with ``keypoints``, ``descriptors``) into tracks.

    ``pairs``: optional precomputed verified :class:`~.matching.PairResult` for frames
    (f−1, f), f = 1..F−1; otherwise frames are matched here.
    """
    tr = Tracks(list(names), [], [])
    next_id = 0
    for f, d in enumerate(feats):
        n = len(d["keypoints"])
        ids = np.full(n, -1, np.int64)
        if f == 0:
            tr.n_putative.append(-1)
            tr.n_inliers.append(-1)
        else:
            prev = feats[f - 1]
            r = (
                pairs[f - 1]
                if pairs is not None
                else match_pair(
                    prev["keypoints"], prev["descriptors"], d["keypoints"], d["descriptors"], ratio, "fundamental", ransac_px
                )
            )
            good = r.matches[r.inliers]
            ids[good[:, 1]] = tr.track_ids[-1][good[:, 0]]
            tr.n_putative.append(r.n_putative)
            tr.n_inliers.append(r.n_inliers)
        new = ids < 0
        ids[new] = np.arange(next_id, next_id + int(new.sum()))
        next_id += int(new.sum())
        tr.keypoints.append(np.asarray(d["keypoints"], np.float32).reshape(-1, 2))
        tr.track_ids.append(ids)
    return tr


def write_tracks(tr: Tracks, out, overwrite: bool = False) -> None:
    """Write the tracks file (layout in the module docstring) atomically; an existing ``out`` is
    replaced only with ``overwrite`` (UserError otherwise)."""
    import h5py

    from ..outputs import atomic_output

    from ..features.h5files import set_text

    with atomic_output(out, overwrite=overwrite) as tmp, h5py.File(tmp, "w") as f:
        set_text(f.attrs, "feature", tr.feature)
        set_text(f.attrs, "version", tr.version)
        f.attrs["n_frames"] = len(tr.frame_names)
        set_text(f.attrs, "stats", json.dumps(track_stats(tr)))
        names = [n.encode("utf-8") for n in tr.frame_names]  # fixed-length: no global heap to damage
        f.create_dataset("frame_names", data=np.array(names, dtype=f"S{max([1, *map(len, names)])}"))
        for i, (k, t) in enumerate(zip(tr.keypoints, tr.track_ids)):
            g = f.create_group(f"frames/{i:04d}")
            g.create_dataset("keypoints", data=k.astype(np.float32))
            g.create_dataset("track_ids", data=t.astype(np.int64))
            g.attrs["n_putative"] = tr.n_putative[i]
            g.attrs["n_inliers"] = tr.n_inliers[i]
        tid, fr, xy = tr.observations()
        g = f.create_group("observations")
        g.create_dataset("track_id", data=tid)
        g.create_dataset("frame", data=fr)
        g.create_dataset("xy", data=xy)


def read_tracks(path) -> Tracks:
    from ..features import h5files

    with h5files.open_h5(path) as f:
        names = [h5files._text(x) for x in f["frame_names"][()]]
        kps, ids, npu, nin = [], [], [], []
        for i in range(len(names)):
            g = f[f"frames/{i:04d}"]
            kps.append(g["keypoints"][()])
            ids.append(g["track_ids"][()])
            npu.append(int(g.attrs["n_putative"]))
            nin.append(int(g.attrs["n_inliers"]))
        feature, version = h5files.get_texts([(f, "feature"), (f, "version")], path)
        return Tracks(names, kps, ids, npu, nin, feature or "", version or "")
