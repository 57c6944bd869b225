"""``extract``: images → hloc-style features file (layout in :mod:`didymosnet.features.h5files`)."""

from __future__ import annotations

import json
import os
import sys
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..errors import UserError
from ..outputs import check_not_input, partial_path
from ..extractors import N_FEATURES, make_extractor
from ..features import h5files
from ..features.masks import check_mask, load_mask
from .images import MAX_SIDE, cap_size, collect_images, to_original


@dataclass
class ExtractResult:
    out: Path
    written: list[str] = field(default_factory=list)
    skipped: list[str] = field(default_factory=list)
    failed: list[tuple[str, str]] = field(default_factory=list)  # (name, one-line reason)
    n_keypoints: dict = field(default_factory=dict)


def extract_image(ext, img: np.ndarray, mask=None, max_side: int = MAX_SIDE) -> dict:
    """Features of one uint8 image as the h5 datasets; big images are downscaled to ``max_side``
    for detection and keypoints/scales mapped back to original pixels."""
    h, w = img.shape
    small, fac = cap_size(img, max_side)
    if mask is not None and fac != 1.0:
        mask, _ = cap_size(mask, max_side)
    f = ext(small, mask)
    kp = f.keypoints
    return {
        "keypoints": to_original(kp.xy, fac),
        "scales": kp.scale * np.float32(fac),
        "scores": kp.score,
        "angles": kp.angle,
        "descriptors": f.descriptors,
        "image_size": (w, h),
    }


def extract_features(
    inputs,
    out,
    feature="dog+didymosnet",
    n_features=N_FEATURES,
    weights=None,
    superpoint_weights=None,
    overwrite=False,
    progress=True,
    max_side=MAX_SIDE,
    mask=None,
    allow_random=False,
    log=None,
) -> ExtractResult:
    """Extract features of every input image into ``out`` (h5), resuming an existing file.

    Images already in the file are skipped unless ``overwrite``. A file written by another
    feature/model version is refused (UserError) unless ``overwrite`` (then it is replaced).
    Per-image failures (corrupt file, unreadable FITS) are reported through ``log`` and
    collected in ``result.failed``; the other images are still processed.
    """
    from tqdm import tqdm

    log = log or (lambda msg: print(msg, file=sys.stderr))
    out = Path(out)
    h5files.resolve_out(out, overwrite)
    check_mask(mask)
    items, root = collect_images(inputs)
    mask_file = [mask] if mask is not None and Path(mask).is_file() else []
    reads = [*([inputs] if isinstance(inputs, (str, Path)) else inputs), *{it.path for it in items}]
    reads += [*mask_file, weights, superpoint_weights]
    check_not_input((out,), reads)  # --overwrite would replace an input
    ext = make_extractor(feature, n_features, weights, superpoint_weights=superpoint_weights, allow_random=allow_random)
    version = ext.version
    res = ExtractResult(out)
    # Where to write: into `out` itself when it is absent or a features file of the same
    # feature and version (resume); otherwise (another model's features, another kind of file,
    # a damaged file) only with `overwrite`, into a temporary file that replaces `out` at the end.
    state = h5files.file_state(out, feature, version)
    if state in ("other", "old", "foreign") and not overwrite:
        raise UserError(h5files.refusal(out, state, feature, version))
    target = out if state in ("absent", "same") else partial_path(out)
    if target != out:
        if h5files.file_state(target, feature, version) != "same":  # a stale temporary
            target.unlink(missing_ok=True)
    elif state == "absent":
        target = partial_path(out)  # a new file appears under its name only when complete
        if h5files.file_state(target, feature, version) not in ("same", "absent"):
            target.unlink(missing_ok=True)
    conf = {"n_features": int(n_features), "max_side": max_side, "weights": str(weights) if weights else None, "root": str(root)}
    resumed = not overwrite and target.exists() and h5files.file_state(target, feature, version) == "same"
    if resumed:  # resuming `out` or a killed run's temporary: the images already there must be of the same options
        with h5files.open_h5(target) as f:
            old = h5files.get_text(f, "conf", target, None)
        try:
            old = json.loads(old) if old else {}
        except ValueError:
            old = {}
        diff = [k for k in ("n_features", "max_side") if k in old and old[k] != conf[k]]
        if diff:
            raise UserError(
                f"{out} holds features extracted with "
                + ", ".join(f"{k.replace('_', '-')} {old[k]}" for k in diff)
                + f" (this run: {', '.join(str(conf[k]) for k in diff)}); use the same options, another --out or --overwrite"
            )
    with h5files.open_h5(target, "a") as f:
        h5files.cleanup(f)
        h5files.write_header(f, feature, version, conf=json.dumps(conf))
        done = set(h5files.list_groups(f))
    mask_cache = {}
    for it in tqdm(items, desc=f"extract {feature}", unit="img", disable=not progress):
        if it.name in done and not overwrite:
            res.skipped.append(it.name)
            continue
        try:
            img = it.load()
            m = None
            if mask is not None:
                if img.shape not in mask_cache:
                    mask_cache[img.shape] = load_mask(mask, img.shape)
                m = mask_cache[img.shape]
            d = extract_image(ext, img, m, max_side)
        except UserError as e:
            res.failed.append((it.name, str(e)))
            log(f"didymosnet extract: skipped {it.name}: {e}")
            continue
        # open/close per image: the file on disk is consistent between images
        with h5files.open_h5(target, "a") as f:
            h5files.write_features(
                f, it.name, d["keypoints"], d["scales"], d["scores"], d["descriptors"], d["image_size"], angles=d["angles"]
            )
        res.written.append(it.name)
        res.n_keypoints[it.name] = len(d["keypoints"])
    if target != out:
        if res.written or res.skipped:
            os.replace(target, out)
        else:  # every image failed: no empty file appears, and a file already at `out` stays as it was
            target.unlink(missing_ok=True)
    return res
