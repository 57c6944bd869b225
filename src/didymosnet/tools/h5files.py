"""hloc-style HDF5 feature and match files, written crash-safely one image at a time.

Features file (``extract``), file attributes ``feature`` (e.g. "dog+didymosnet"),
``version`` (model name + weights hash), ``conf`` (JSON), ``keypoint_convention``;
one group per image keyed by its name (path relative to the image root)::

    <name>/keypoints    (N, 2) float32  x, y in ORIGINAL pixels, OpenCV convention:
                                        centre of the top-left pixel = (0, 0)
    <name>/descriptors  (N, 128) float32 (unit L2) or (N, 32) uint8 (256 packed bits,
                                        OpenCV NORM_HAMMING layout)
    <name>/scores       (N,) float32    detector response
    <name>/scales       (N,) float32    detector scale in original pixels
    <name>/image_size   (2,) int64      (width, height) of the original image

hloc stores descriptors transposed, (D, N); ours are (N, D) like OpenCV.

Matches file (``match``), file attributes ``feature``, ``version``, ``features_file``;
one group per pair ``pair_key(name0, name1)`` = ``name0/name1`` with ``/`` inside a name
replaced by ``-`` (as hloc's ``names_to_pair``)::

    <pair>/matches0          (N0,) int32   index into name1's keypoints, −1 = unmatched
    <pair>/matching_scores0  (N0,) float32 similarity in [0, 1] (0 where unmatched):
                                           1 − d²/4 for unit float descriptors (L2 d),
                                           1 − d/bits for binary (Hamming d)
    <pair>/scores0           alias (hard link) of matching_scores0
    attrs: name0, name1, n_putative, n_inliers (−1 when not verified), verify, ransac_px

Crash safety: every group is written under a temporary key (``_tmp/...``) and renamed when
complete, and the file is closed after each image, so a killed run leaves a readable file
whose groups are all complete; a rerun deletes leftovers and continues.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from ..errors import UserError

KEYPOINT_CONVENTION = "opencv: top-left pixel centre at (0, 0), x right, y down, original pixels"
TMP = "_tmp"


def open_h5(path, mode="r"):
    """Open an HDF5 file, turning a damaged/not-HDF5 file into one UserError line."""
    import h5py

    try:
        return h5py.File(path, mode)
    except FileNotFoundError:
        raise UserError(f"file not found: {path}") from None
    except OSError as e:
        raise UserError(f"cannot open HDF5 file {path} ({str(e).splitlines()[0][:120]}); "
                        "delete it or pass a different --out") from None


def list_groups(f) -> list[str]:
    """Names of all complete image groups (those holding ``keypoints``), nested names joined by ``/``."""
    import h5py

    names = []

    def visit(name, obj):
        if isinstance(obj, h5py.Group) and "keypoints" in obj and not name.startswith(TMP):
            names.append(name)

    f.visititems(visit)
    return sorted(names)


def _commit_group(f, key: str, data: dict, attrs: dict | None = None, links: dict | None = None) -> None:
    tmp = f"{TMP}/{key.replace('/', '|')}"
    if tmp in f:
        del f[tmp]
    g = f.create_group(tmp)
    for k, v in data.items():
        g.create_dataset(k, data=v)
    for a, b in (links or {}).items():
        g[a] = g[b]
    for k, v in (attrs or {}).items():
        g.attrs[k] = v
    if key in f:
        del f[key]
    parent = key.rpartition("/")[0]
    if parent and parent not in f:
        f.create_group(parent)
    f.move(tmp, key)
    if TMP in f and len(f[TMP]) == 0:
        del f[TMP]


def cleanup(f) -> None:
    """Delete groups left half written by a killed run."""
    if TMP in f:
        del f[TMP]


def check_header(f, path, feature: str, version: str, what="features") -> None:
    """Refuse to mix files of different features/models (one clear line)."""
    have_f, have_v = f.attrs.get("feature"), f.attrs.get("version")
    if have_f is None:
        return
    if str(have_f) != feature or str(have_v) != version:
        raise UserError(f"{path} holds {what} of {have_f} ({have_v}), not {feature} ({version}); "
                        "use another --out or --overwrite")


def write_features(f, name: str, kp_xy, scales, scores, descriptors, image_size) -> None:
    """Write one image group completely (see module docstring for shapes)."""
    _commit_group(f, name, {
        "keypoints": np.asarray(kp_xy, np.float32).reshape(-1, 2),
        "descriptors": np.asarray(descriptors),
        "scales": np.asarray(scales, np.float32),
        "scores": np.asarray(scores, np.float32),
        "image_size": np.asarray(image_size, np.int64),
    })


def read_features(path) -> dict:
    """Whole features file → {"feature", "version", "images": {name: {dataset: array}}}."""
    with open_h5(path) as f:
        out = {"feature": str(f.attrs.get("feature", "")), "version": str(f.attrs.get("version", "")),
               "images": {}}
        for n in list_groups(f):
            out["images"][n] = {k: f[n][k][()] for k in f[n]}
    return out


def pair_key(name0: str, name1: str) -> str:
    return f"{name0.replace('/', '-')}/{name1.replace('/', '-')}"


def write_matches(f, name0, name1, matches0, scores0, attrs: dict) -> None:
    _commit_group(f, pair_key(name0, name1),
                  {"matches0": np.asarray(matches0, np.int32), "matching_scores0": np.asarray(scores0, np.float32)},
                  attrs={"name0": name0, "name1": name1, **attrs}, links={"scores0": "matching_scores0"})


def read_matches(path) -> dict:
    """Matches file → {(name0, name1): {"matches0", "matching_scores0", attrs...}}."""
    import h5py

    out = {}
    with open_h5(path) as f:
        def visit(name, obj):
            if isinstance(obj, h5py.Group) and "matches0" in obj and not name.startswith(TMP):
                d = {k: obj[k][()] for k in ("matches0", "matching_scores0")}
                d.update({k: (v.item() if hasattr(v, "item") else v) for k, v in obj.attrs.items()})
                out[(str(obj.attrs["name0"]), str(obj.attrs["name1"]))] = d
        f.visititems(visit)
    return out


def matches_to_pairs(matches0: np.ndarray) -> np.ndarray:
    """(N0,) matches0 → (M, 2) int64 index pairs."""
    i = np.flatnonzero(matches0 >= 0)
    return np.stack([i, matches0[i]], axis=1).astype(np.int64)


def write_header(f, feature: str, version: str, **extra) -> None:
    f.attrs["feature"] = feature
    f.attrs["version"] = version
    f.attrs["keypoint_convention"] = KEYPOINT_CONVENTION
    for k, v in extra.items():
        f.attrs[k] = v if isinstance(v, (str, int, float)) else json.dumps(v)


def resolve_out(path: Path, overwrite: bool) -> None:
    path = Path(path)
    if path.exists() and path.is_dir():
        raise UserError(f"--out {path} is a folder; give an .h5 file name")
    path.parent.mkdir(parents=True, exist_ok=True)
