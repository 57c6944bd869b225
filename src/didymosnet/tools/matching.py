"""``match`` / ``match-images``: mutual nearest neighbours + OpenCV RANSAC verification.

Geometric verification: :func:`didymosnet.features.geometry.verify` (all pixel coordinates in the
OpenCV convention, original pixels). Fewer matches than needed → zero inliers (not an error).
"""

from __future__ import annotations

import itertools
import os
import sys
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..errors import UserError
from ..outputs import check_not_input, partial_path
from ..features.geometry import RANSAC_PX, verify
from ..features import h5files


def similarity(dist: np.ndarray, binary: bool, dim: int) -> np.ndarray:
    """Descriptor distance → score in [0, 1]: 1 − d/bits (Hamming), 1 − d²/4 (unit-L2 float)."""
    if binary:
        return (1.0 - dist / float(dim * 8)).astype(np.float32)
    return np.clip(1.0 - dist.astype(np.float32) ** 2 / 4.0, 0.0, 1.0)


@dataclass
class PairResult:
    matches: np.ndarray  # (M, 2) putative index pairs
    scores: np.ndarray  # (M,)
    inliers: np.ndarray | None  # (M,) bool, None when not verified
    model: np.ndarray | None = None

    @property
    def n_putative(self) -> int:
        return len(self.matches)

    @property
    def n_inliers(self) -> int:
        return -1 if self.inliers is None else int(self.inliers.sum())


def match_pair(kp0, d0, kp1, d1, ratio=None, verify_method=None, ransac_px=RANSAC_PX, K0=None, K1=None) -> PairResult:
    """Mutual-NN (+ ratio test) and optional RANSAC between two images' features."""
    from ..features.match import match_mutual_nn

    d0, d1 = np.asarray(d0), np.asarray(d1)
    if d0.dtype != d1.dtype or d0.shape[1:] != d1.shape[1:]:
        raise UserError(f"descriptors differ between images ({d0.dtype}{d0.shape[1:]} vs {d1.dtype}{d1.shape[1:]})")
    m, dist = match_mutual_nn(d0, d1, ratio)
    binary = d0.dtype == np.uint8
    sc = similarity(dist, binary, d0.shape[1])
    inl, model = None, None
    if verify_method:
        inl, model = verify(np.asarray(kp0)[m[:, 0]], np.asarray(kp1)[m[:, 1]], verify_method, ransac_px, K0, K1)
    return PairResult(m, sc, inl, model)


def make_pairs(names: list[str], sequential: int | None = None, exhaustive: bool = False) -> list[tuple[str, str]]:
    """Image pairs from sorted names: each with its next ``sequential`` images, or all pairs."""
    names = sorted(names)
    if exhaustive:
        return list(itertools.combinations(names, 2))
    if sequential:
        return [(names[i], names[j]) for i in range(len(names)) for j in range(i + 1, min(len(names), i + 1 + sequential))]
    raise UserError("give --pairs FILE, --sequential K or --exhaustive")


def read_pairs(path) -> list[tuple[str, str]]:
    """hloc pairs file: one ``name0 name1`` per line (blank lines and # comments skipped)."""
    path = Path(path)
    if not path.is_file():
        raise UserError(f"pairs file not found: {path}")
    pairs = []
    try:
        text = path.read_bytes().decode("utf-8")
    except UnicodeDecodeError as e:
        raise UserError(f"pairs file {path} is not UTF-8 text (byte {e.start})") from None
    for i, line in enumerate(text.splitlines(), 1):
        s = line.strip()
        if not s or s.startswith("#"):
            continue
        parts = s.split()
        if len(parts) != 2:
            raise UserError(f"{path}:{i}: expected 'name0 name1', got {s!r}")
        pairs.append((parts[0], parts[1]))
    return pairs


def read_intrinsics(camera_dir=None, fx=None, fy=None, cx=None, cy=None):
    """→ function name → 3×3 K (pixels), or None. From a COLMAP model folder (per image, by name)
    or one pinhole K for all images (``fy`` defaults to ``fx``)."""
    if camera_dir is not None:
        from ..errors import optional_import

        pycolmap = optional_import("pycolmap", "--camera (a COLMAP model)")
        try:
            rec = pycolmap.Reconstruction(str(camera_dir))
        except Exception as e:  # pycolmap raises plain RuntimeError/ValueError on a bad folder
            raise UserError(f"cannot read COLMAP model {camera_dir}: {str(e).splitlines()[0][:120]}") from None
        # COLMAP's principal point has the top-left pixel centre at (0.5, 0.5); ours at (0, 0)
        shift = np.array([[0, 0, -0.5], [0, 0, -0.5], [0, 0, 0]])
        Ks = {im.name: np.asarray(rec.cameras[im.camera_id].calibration_matrix()) + shift for im in rec.images.values()}
        if not Ks:
            raise UserError(f"no images in COLMAP model {camera_dir}")

        def lookup(name):
            if name not in Ks:
                raise UserError(f"image {name} is not in the COLMAP model {camera_dir}")
            return Ks[name]

        return lookup
    if fx is None and any(v is not None for v in (fy, cx, cy)):
        raise UserError("--fy / --cx / --cy need --fx (pixels)")
    if fx is not None:
        if cx is None or cy is None:
            raise UserError("--fx needs --cx and --cy (pixels)")
        for k, v in (("fx", fx), ("fy", fy), ("cx", cx), ("cy", cy)):
            if v is not None and not np.isfinite(v):
                raise UserError(f"--{k} must be a finite number, got {v}")
        if not fx > 0 or (fy is not None and not fy > 0):
            raise UserError(f"--fx/--fy must be > 0 pixels, got {fx}/{fy}")
        K = np.array([[fx, 0, cx], [0, fy if fy is not None else fx, cy], [0, 0, 1]], float)
        return lambda name: K
    return None


@dataclass
class MatchResult:
    out: Path
    written: list = field(default_factory=list)
    skipped: list = field(default_factory=list)
    failed: list = field(default_factory=list)
    stats: dict = field(default_factory=dict)  # pair -> (n_putative, n_inliers)


def match_features(
    features,
    out,
    pairs=None,
    sequential=None,
    exhaustive=False,
    ratio=None,
    verify_method=None,
    ransac_px=RANSAC_PX,
    intrinsics=None,
    overwrite=False,
    progress=True,
    log=None,
) -> MatchResult:
    """Match the image pairs of a features file into a matches file (layout in :mod:`didymosnet.features.h5files`).

    A pair naming an image missing from the features file is reported through ``log`` and
    collected in ``result.failed``; the other pairs are still matched.
    """
    from tqdm import tqdm

    log = log or (lambda msg: print(msg, file=sys.stderr))
    out = Path(out)
    h5files.resolve_out(out, overwrite)
    check_not_input((out,), (features, pairs))
    if h5files.is_matches_file(features):
        raise UserError(f"{features} is a matches file; give the features file that `didymosnet extract` wrote")
    with h5files.open_h5(features) as ff:
        feature, version = (v or "" for v in h5files.get_texts([(ff, "feature"), (ff, "version")], features))
        names = h5files.list_groups(ff)
    if not feature:
        raise UserError(f"{features} is not a didymosnet features file (no 'feature' attribute)")
    plist = read_pairs(pairs) if pairs else make_pairs(names, sequential, exhaustive)
    if verify_method == "essential" and intrinsics is None:
        raise UserError("--verify essential needs intrinsics: --camera COLMAP_DIR or --fx --fy --cx --cy")
    res = MatchResult(out)
    # Into `out` itself when absent or a matches file of this feature/version (resume); another
    # model's matches or any other file only with `overwrite`, into a temporary file that replaces
    # `out` when complete.
    state = h5files.file_state(out, feature, version, "matches")
    if state == "other" and not overwrite:
        with h5files.open_h5(out) as f:
            h5files.check_header(f, out, feature, version, "matches")  # "holds matches of …, not …"
    if state == "foreign" and not overwrite:
        raise UserError(f"{out} exists and is not a didymosnet matches file; use another --out or --overwrite")
    target = out if state in ("absent", "same") else partial_path(out)
    if target != out:
        target.unlink(missing_ok=True)
    with h5files.open_h5(target, "a") as f:
        h5files.cleanup(f)
        h5files.write_header(f, feature, version, features_file=str(features))
        done = {k for k in _pair_keys(f)}
    nameset = set(names)
    cache: dict[str, dict] = {}

    def load(ff, n):
        if n not in cache:
            if len(cache) > 64:
                cache.clear()
            cache[n] = h5files.read_image_features(ff, n, features, keys=("keypoints", "descriptors"))
        return cache[n]

    with h5files.open_h5(features) as ff:
        for n0, n1 in tqdm(plist, desc="match", unit="pair", disable=not progress):
            missing = [n for n in (n0, n1) if n not in nameset]
            if missing:
                msg = f"pair {n0} {n1}: {', '.join(missing)} not in {features}"
                res.failed.append(((n0, n1), msg))
                log(f"didymosnet match: skipped {msg}")
                continue
            key = h5files.pair_key(n0, n1)
            if key in done and not overwrite:
                res.skipped.append((n0, n1))
                continue
            a, b = load(ff, n0), load(ff, n1)
            K0 = K1 = None
            if verify_method == "essential":
                K0, K1 = intrinsics(n0), intrinsics(n1)
            r = match_pair(
                a["keypoints"], a["descriptors"], b["keypoints"], b["descriptors"], ratio, verify_method, ransac_px, K0, K1
            )
            keep = r.matches if r.inliers is None else r.matches[r.inliers]
            ksc = r.scores if r.inliers is None else r.scores[r.inliers]
            m0 = np.full(len(a["keypoints"]), -1, np.int32)
            s0 = np.zeros(len(a["keypoints"]), np.float32)
            m0[keep[:, 0]] = keep[:, 1]
            s0[keep[:, 0]] = ksc
            with h5files.open_h5(target, "a") as f:
                h5files.write_matches(
                    f,
                    n0,
                    n1,
                    m0,
                    s0,
                    {
                        "n_putative": r.n_putative,
                        "n_inliers": r.n_inliers,
                        "verify": verify_method or "none",
                        "ransac_px": float(ransac_px),
                    },
                )
            res.written.append((n0, n1))
            res.stats[(n0, n1)] = (r.n_putative, r.n_inliers)
    if target != out:
        os.replace(target, out)
    return res


def _pair_keys(f):
    import h5py

    keys = []
    f.visititems(
        lambda n, o: keys.append(n) if isinstance(o, h5py.Group) and "matches0" in o and not n.startswith(h5files.TMP) else None
    )
    return keys


@dataclass
class ImagePairResult:
    feature: str
    img0: np.ndarray
    img1: np.ndarray
    kp0: np.ndarray
    kp1: np.ndarray
    pair: PairResult
    ms_extract: float  # mean wall ms per image


def match_image_pair(
    path0,
    path1,
    feature="sift",
    n_features=2000,
    weights=None,
    ratio=None,
    ransac_px=RANSAC_PX,
    mask=None,
    extractor=None,
    allow_random=False,
) -> ImagePairResult:
    """Extract, match and F-RANSAC-verify two image files."""
    import time

    from ..features.io import read_gray
    from ..extractors import make_extractor
    from .extract import extract_image
    from ..features.masks import load_mask

    ext = extractor or make_extractor(feature, n_features, weights, allow_random=allow_random)
    imgs = [read_gray(path0), read_gray(path1)]
    t = time.perf_counter()
    fs = [extract_image(ext, im, load_mask(mask, im.shape)) for im in imgs]
    ms = (time.perf_counter() - t) * 500.0
    r = match_pair(
        fs[0]["keypoints"], fs[0]["descriptors"], fs[1]["keypoints"], fs[1]["descriptors"], ratio, "fundamental", ransac_px
    )
    return ImagePairResult(feature, imgs[0], imgs[1], fs[0]["keypoints"], fs[1]["keypoints"], r, ms)
