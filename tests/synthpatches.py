"""A small, learnable patch file for trainer/eval tests, written in the real patch format.

Each track is one random location of a real OSIRIS-REx TAG frame (bundled);
its patches are views of it under random rotation (±20°), scale (±15 %),
sub-pixel shift, gain/offset and noise — a stand-in for multi-view patches.
"""

from __future__ import annotations

import json
from pathlib import Path

import cv2
import h5py
import numpy as np

from didymosnet.data import tag_frames
from didymosnet.patches.storage import FORMAT, FORMAT_VERSION, PatchWriter


def make_patch_file(path, n_tracks: int = 400, per_track: int = 3, seed: int = 0) -> Path:
    rng = np.random.default_rng(seed)
    frames = [cv2.imread(str(p), cv2.IMREAD_GRAYSCALE) for p in tag_frames()[:4]]
    patches, track, img_idx = [], [], []
    for t in range(n_tracks):
        fi = int(rng.integers(len(frames)))
        img = frames[fi]
        # avoid the sampling arm (lower left) and borders
        while True:
            x, y = rng.uniform(40, 360, size=2)
            if not (x < 170 and y > 60):
                break
        for k in range(per_track):
            ang = rng.uniform(-20, 20)
            s = 32 / 40 * rng.uniform(0.87, 1.15)
            M = cv2.getRotationMatrix2D((x + rng.normal(0, 0.3), y + rng.normal(0, 0.3)), ang, s)
            M[:, 2] += np.array([16.0, 16.0]) - np.array([x, y])
            p = cv2.warpAffine(img, M, (32, 32), flags=cv2.INTER_LINEAR, borderMode=cv2.BORDER_REFLECT)
            p = p.astype(np.float32) * rng.uniform(0.8, 1.2) + rng.uniform(-10, 10) + rng.normal(0, 3, p.shape)
            patches.append(np.clip(p, 0, 255).astype(np.uint8))
            track.append(t)
            img_idx.append(k)
    n = len(patches)
    path = Path(path)
    with h5py.File(path, "w") as f:
        w = PatchWriter(f, create=True)
        ang = np.radians(np.array([0.0, 10.0, 20.0]))
        R = np.stack([cv2.Rodrigues(np.array([0.0, a, 0.0]))[0] for a in ang])
        w.add_images(0, np.arange(3), R, np.zeros((3, 3)), [f"v{i}" for i in range(3)])
        w.add_patches(
            np.stack(patches),
            track=np.array(track),
            image_index=np.array(img_idx),
            scene=np.zeros(n),
            image_id=np.array(img_idx),
            xy=np.zeros((n, 2)),
            scale=np.ones(n),
            angle=np.zeros(n),
            gsd=np.ones(n),
        )
        f.attrs.update(
            format=FORMAT,
            version=FORMAT_VERSION,
            complete=True,
            detector="synthetic",
            seed=seed,
            config=json.dumps({"synthetic": True}),
            scenes=json.dumps([]),
            bodies=json.dumps(["tag"]),
            stats=json.dumps({}),
        )
    return path
