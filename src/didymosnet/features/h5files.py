"""hloc-style HDF5 feature and match files, written crash-safely one image at a time.

Features file (``extract``), file attributes ``feature`` (e.g. "dog+didymosnet"),
``version`` (model name + weights hash), ``conf`` (JSON), ``keypoint_convention``;
one group per image keyed by its name (path relative to the image root)::

    <name>/keypoints    (N, 2) float32  x, y in ORIGINAL pixels, OpenCV convention:
                                        centre of the top-left pixel = (0, 0)
    <name>/descriptors  (D, N) as hloc:  (128, N) float32 (unit L2) or (32, N) uint8 (256
                                        packed bits per column, OpenCV NORM_HAMMING layout
                                        once transposed)
    <name>/scores       (N,) float32    detector response
    <name>/scales       (N,) float32    detector scale in original pixels
    <name>/image_size   (2,) int64      (width, height) of the original image
    <name>/angles       (N,) float32    optional: keypoint orientation, radians (features.detect)
    <name>/octaves      (N,) int64      optional: detector octave

Descriptors are stored (D, N), as hloc does (file attribute ``descriptor_layout = "D,N"``), so
hloc's matchers read our files directly; :func:`read_image_features` returns them (N, D) like
OpenCV. Files written before this layout (no attribute) hold (N, D) and are still read.

Matches file (``match``), file attributes ``feature``, ``version``, ``features_file``;
one group per pair ``pair_key(name0, name1)`` = ``name0/name1`` with ``/`` inside a name
replaced by ``-`` (as hloc's ``names_to_pair``)::

    <pair>/matches0          (N0,) int32   index into name1's keypoints, −1 = unmatched
    <pair>/matching_scores0  (N0,) float32 similarity in [0, 1] (0 where unmatched):
                                           1 − d²/4 for unit float descriptors (L2 d),
                                           1 − d/bits for binary (Hamming d)
    <pair>/scores0           alias (hard link) of matching_scores0
    attrs: name0, name1, n_putative, n_inliers (−1 when not verified), verify, ransac_px

Text attributes are written as fixed-length UTF-8 strings (:func:`set_text`), stored inside the
object header: a variable-length string points into the file's global heap, and libhdf5 can loop
for ever reading one whose heap is damaged. Variable-length ones (older files, other tools) are
still read, in a forked child with a timeout (:func:`get_texts`).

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
DESCRIPTOR_LAYOUT = "D,N"  # hloc's; files without the attribute are the older (N, D)
TMP = "_tmp"


def set_text(attrs, key: str, value) -> None:
    """Store ``value`` (str) as a fixed-length UTF-8 string attribute (inline, no heap)."""
    import h5py

    b = str(value).encode("utf-8")
    attrs.create(key, np.array(b or b"\0", dtype=f"S{max(1, len(b))}"), dtype=h5py.string_dtype("utf-8", max(1, len(b))))


def _text(v) -> str:
    if isinstance(v, np.ndarray) and v.shape == ():
        v = v[()]
    if isinstance(v, (bytes, np.bytes_)):
        return bytes(v).rstrip(b"\0").decode("utf-8", "replace")
    return str(v)


def _is_vlen(obj, key) -> bool:
    import h5py

    info = h5py.check_string_dtype(obj.attrs.get_id(key).dtype)
    return info is not None and info.length is None


VLEN_TIMEOUT_S = 10.0


def get_texts(items, path, timeout: float = VLEN_TIMEOUT_S) -> list:
    """Text values of attributes ``items`` [(h5py object, key)]: None where absent.

    Fixed-length strings and numbers are read here. Variable-length strings are read all
    together in a forked child that must answer within ``timeout`` seconds; otherwise the file
    is reported as damaged (one UserError line) instead of hanging in libhdf5."""
    out, slow = [], []
    for i, (obj, key) in enumerate(items):
        try:
            if key not in obj.attrs:
                out.append(None)
                continue
            if _is_vlen(obj, key):
                out.append(None)
                slow.append(i)
                continue
            out.append(_text(obj.attrs[key]))
        except (RuntimeError, OSError, KeyError, ValueError, TypeError) as e:
            raise UserError(f"{path}: damaged attribute {key!r} ({type(e).__name__})") from None
    if slow:
        vals = _read_in_child([items[i] for i in slow], path, timeout)
        for i, v in zip(slow, vals):
            out[i] = v
    return out


def get_text(obj, key: str, path, default=None):
    """One text attribute (see :func:`get_texts`); ``default`` when absent."""
    v = get_texts([(obj, key)], path)[0]
    return default if v is None else v


def _read_in_child(items, path, timeout: float) -> list:
    import os
    import select
    import signal

    if not hasattr(os, "fork"):  # no fork (Windows): read directly
        return [_text(obj.attrs[key]) for obj, key in items]
    r, w = os.pipe()
    pid = os.fork()
    if pid == 0:  # child: read, answer, exit without cleanup
        try:
            os.close(r)
            data = json.dumps([_text(obj.attrs[key]) for obj, key in items]).encode()
        except BaseException as e:  # noqa: BLE001
            data = ("\0" + type(e).__name__).encode()
        try:
            while data:
                data = data[os.write(w, data) :]
        finally:
            os._exit(0)
    os.close(w)
    import time

    chunks, deadline = [], time.monotonic() + timeout
    try:
        while True:
            left = deadline - time.monotonic()
            if left <= 0 or not select.select([r], [], [], left)[0]:
                os.kill(pid, signal.SIGKILL)
                raise UserError(f"{path}: damaged HDF5 file (a string attribute did not read in {timeout:g} s)")
            b = os.read(r, 65536)
            if not b:
                break
            chunks.append(b)
    finally:
        os.close(r)
        os.waitpid(pid, 0)
    data = b"".join(chunks)
    if not data or data.startswith(b"\0"):
        raise UserError(f"{path}: damaged string attribute ({data[1:].decode(errors='replace') or 'no answer'})")
    return json.loads(data)


def open_h5(path, mode="r"):
    """Open an HDF5 file, turning a damaged/not-HDF5 file into one UserError line."""
    import h5py

    try:
        return h5py.File(path, mode)
    except FileNotFoundError:
        raise UserError(f"file not found: {path}") from None
    except OSError as e:
        raise UserError(
            f"cannot open HDF5 file {path} ({str(e).splitlines()[0][:120]})"
            + ("; delete it or pass a different --out" if mode != "r" else "; not an intact HDF5 file")
        ) from None


def visit_items(f, fn) -> None:
    """``f.visititems(fn)``, with a damaged file's HDF5 errors as one UserError line."""
    try:
        f.visititems(fn)
    except UserError:
        raise
    except (RuntimeError, OSError, KeyError, ValueError) as e:
        first = (str(e).splitlines() or [""])[0][:120]
        raise UserError(f"{f.filename}: damaged HDF5 file ({type(e).__name__}: {first})") from None


def list_groups(f) -> list[str]:
    """Names of all complete image groups (those holding ``keypoints``), nested names joined by ``/``."""
    import h5py

    names = []

    def visit(name, obj):
        if isinstance(obj, h5py.Group) and "keypoints" in obj and not name.startswith(TMP):
            names.append(name)

    visit_items(f, visit)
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
        _set_attr(g.attrs, k, v)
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
    have_f, have_v = get_texts([(f, "feature"), (f, "version")], path)
    if have_f is None:
        return
    if have_f != feature or have_v != version:
        raise UserError(
            f"{path} holds {what} of {have_f} ({have_v}), not {feature} ({version}); use another --out or --overwrite"
        )


def write_features(
    f, name: str, kp_xy, scales, scores, descriptors, image_size, angles=None, octaves=None, attrs: dict | None = None
) -> None:
    """Write one image group completely (see module docstring for shapes); ``angles`` (N,)
    radians and ``octaves`` (N,) are optional extra datasets (the stereo benchmark's cache)."""
    if get_text(f, "descriptor_layout", f.filename, "") != DESCRIPTOR_LAYOUT:
        raise UserError(f"{f.filename}: write_header first (descriptor layout)")
    data = {
        "keypoints": np.asarray(kp_xy, np.float32).reshape(-1, 2),
        "descriptors": np.ascontiguousarray(np.asarray(descriptors).T),
        "scales": np.asarray(scales, np.float32),
        "scores": np.asarray(scores, np.float32),
        "image_size": np.asarray(image_size, np.int64),
    }
    if angles is not None:
        data["angles"] = np.asarray(angles, np.float32)
    if octaves is not None:
        data["octaves"] = np.asarray(octaves, np.int64)
    _commit_group(f, name, data, attrs)


FEATURE_KEYS = ("keypoints", "descriptors", "scales", "scores", "image_size")
MAX_KEYPOINTS = 1 << 22  # per image


def _read_checked(g, key: str, where: str, shape_ok, dtypes) -> np.ndarray:
    """One dataset of a group, read only after its shape and dtype were checked (h5py metadata)."""
    import h5py

    try:
        ds = g.get(key)
        kind, shp = (ds.dtype.kind, ds.shape) if isinstance(ds, h5py.Dataset) else (None, None)
    except (RuntimeError, OSError, KeyError, ValueError, TypeError) as e:
        raise UserError(f"{where}/{key}: damaged ({type(e).__name__})") from None
    if not isinstance(ds, h5py.Dataset):
        raise UserError(f"{where}: no dataset {key!r}")
    if ds.dtype.kind not in dtypes or not shape_ok(ds.shape):
        raise UserError(f"{where}/{key}: unexpected shape {ds.shape} or dtype {ds.dtype}")
    try:
        return ds[()]
    except Exception as e:  # noqa: BLE001 - damaged chunk or filter: one line
        raise UserError(f"{where}/{key}: cannot read ({type(e).__name__})") from None


def read_image_features(f, name: str, path, keys=FEATURE_KEYS) -> dict:
    """The datasets ``keys`` of image group ``name`` of an open features file, validated.

    keypoints (N, 2) finite float; descriptors (N, D) float (finite) or uint8; scales and
    scores (N,); image_size (2,) positive. UserError (one line) on anything else, so a damaged
    file never reaches the matchers' compiled kernels with a wrong shape."""
    where = f"{path}: {name}"
    try:
        g = f.get(name)
    except (RuntimeError, OSError, KeyError, ValueError) as e:
        raise UserError(f"{where}: damaged group ({type(e).__name__})") from None
    if g is None:
        raise UserError(f"{where}: no such image group")
    dn = get_text(f, "descriptor_layout", path, "") == DESCRIPTOR_LAYOUT
    out = {}
    n = None
    for k in keys:
        if k == "keypoints":
            a = _read_checked(g, k, where, lambda s: len(s) == 2 and s[1] == 2 and s[0] <= MAX_KEYPOINTS, "f")
        elif k == "descriptors":
            if dn:  # hloc layout (D, N) → (N, D)
                a = np.ascontiguousarray(
                    _read_checked(g, k, where, lambda s: len(s) == 2 and 0 < s[0] <= 4096 and s[1] <= MAX_KEYPOINTS, "fu").T
                )
            else:
                a = _read_checked(g, k, where, lambda s: len(s) == 2 and 0 < s[1] <= 4096 and s[0] <= MAX_KEYPOINTS, "fu")
            if a.dtype.kind == "u" and a.dtype != np.uint8:
                raise UserError(f"{where}/descriptors: binary descriptors must be uint8, got {a.dtype}")
        elif k in ("scales", "scores", "angles"):
            a = _read_checked(g, k, where, lambda s: len(s) == 1 and s[0] <= MAX_KEYPOINTS, "f")
        elif k == "octaves":
            a = _read_checked(g, k, where, lambda s: len(s) == 1 and s[0] <= MAX_KEYPOINTS, "iu")
        elif k == "image_size":
            a = _read_checked(g, k, where, lambda s: s == (2,), "iu")
            if (a <= 0).any():
                raise UserError(f"{where}/image_size: {a.tolist()} is not a valid size")
        else:
            a = g[k][()]
        if k != "image_size":
            if n is None:
                n = len(a)
            elif len(a) != n:
                raise UserError(f"{where}: {k} has {len(a)} rows, keypoints/descriptors have {n}")
        if a.dtype.kind == "f" and not np.isfinite(a).all():
            raise UserError(f"{where}/{k}: holds NaN or infinite values")
        out[k] = a
    return out


def read_features(path) -> dict:
    """Whole features file → {"feature", "version", "images": {name: {dataset: array}}} (validated)."""
    with open_h5(path) as f:
        feature, version = get_texts([(f, "feature"), (f, "version")], path)
        out = {"feature": feature or "", "version": version or "", "images": {}}
        for n in list_groups(f):
            out["images"][n] = read_image_features(f, n, path)
    return out


def pair_key(name0: str, name1: str) -> str:
    return f"{name0.replace('/', '-')}/{name1.replace('/', '-')}"


def write_matches(f, name0, name1, matches0, scores0, attrs: dict) -> None:
    _commit_group(
        f,
        pair_key(name0, name1),
        {"matches0": np.asarray(matches0, np.int32), "matching_scores0": np.asarray(scores0, np.float32)},
        attrs={"name0": name0, "name1": name1, **attrs},
        links={"scores0": "matching_scores0"},
    )


def _set_attr(attrs, k, v) -> None:
    if isinstance(v, str):
        set_text(attrs, k, v)
    else:
        attrs[k] = v


def read_matches(path) -> dict:
    """Matches file → {(name0, name1): {"matches0", "matching_scores0", attrs...}}."""
    import h5py

    groups = []
    with open_h5(path) as f:

        def visit(name, obj):
            if isinstance(obj, h5py.Group) and "matches0" in obj and not name.startswith(TMP):
                where = f"{path}: {name}"
                m0 = _read_checked(obj, "matches0", where, lambda s: len(s) == 1 and s[0] <= MAX_KEYPOINTS, "i")
                sc = _read_checked(obj, "matching_scores0", where, lambda s: s == m0.shape, "f")
                if len(m0) and m0.min() < -1:
                    raise UserError(f"{where}/matches0: index {int(m0.min())} < −1")
                if "name0" not in obj.attrs or "name1" not in obj.attrs:
                    raise UserError(f"{where}: no name0/name1 attributes")
                d = {"matches0": m0, "matching_scores0": sc}
                text = []
                for k in obj.attrs:
                    if h5py.check_string_dtype(obj.attrs.get_id(k).dtype) is not None:
                        text.append(k)
                    else:
                        v = obj.attrs[k]
                        d[k] = v.item() if hasattr(v, "item") else v
                groups.append((d, obj, text))

        visit_items(f, visit)
        vals = iter(get_texts([(obj, k) for _, obj, text in groups for k in text], path))
        out = {}
        for d, _, text in groups:
            d.update({k: next(vals) for k in text})
            out[(d["name0"], d["name1"])] = d
    return out


def matches_to_pairs(matches0: np.ndarray) -> np.ndarray:
    """(N0,) matches0 → (M, 2) int64 index pairs."""
    i = np.flatnonzero(matches0 >= 0)
    return np.stack([i, matches0[i]], axis=1).astype(np.int64)


def write_header(f, feature: str, version: str, **extra) -> None:
    set_text(f.attrs, "feature", feature)
    set_text(f.attrs, "version", version)
    set_text(f.attrs, "keypoint_convention", KEYPOINT_CONVENTION)
    if "descriptor_layout" not in f.attrs:
        if list_groups(f):  # an old (N, D) file being extended: keep its layout
            raise UserError(
                f"{f.filename} holds features in the old (N, D) descriptor layout; extract into a new file (or pass --overwrite)"
            )
        set_text(f.attrs, "descriptor_layout", DESCRIPTOR_LAYOUT)
    for k, v in extra.items():
        _set_attr(f.attrs, k, v if isinstance(v, (str, int, float)) else json.dumps(v))


def resolve_out(path: Path, overwrite: bool) -> None:
    """Check an output path: not a folder, parent folders creatable (one UserError line)."""
    from ..outputs import check_writable

    path = Path(path)
    if path.exists() and path.is_dir():
        raise UserError(f"--out {path} is a folder; give an .h5 file name")
    check_writable(path)


def file_state(path, feature: str, version: str, kind: str = "features") -> str:
    """What an existing output ``path`` holds: "absent"; "same" (a didymosnet ``kind`` file —
    "features" or "matches" — of this feature and version); "other" (one of another feature or
    version); "old" (features of this version in the old (N, D) descriptor layout, read but not
    extended); or "foreign" (anything else: another kind of HDF5 file, e.g. a patch dataset, a
    damaged file, not HDF5)."""
    import h5py

    path = Path(path)
    if not path.exists():
        return "absent"
    marker = "keypoint_convention" if kind == "features" else "features_file"
    try:
        with h5py.File(path, "r") as f:
            have_f, have_v, layout = get_texts([(f, "feature"), (f, "version"), (f, "descriptor_layout")], path)
            ours = have_f is not None and marker in f.attrs
            if kind == "features" and "features_file" in f.attrs:  # a matches file (its header is its features')
                ours = False
    except Exception:  # noqa: BLE001 - damaged or not HDF5: not ours
        return "foreign"
    if not ours:
        return "foreign"
    if (have_f, have_v) != (feature, version):
        return "other"
    if kind == "features" and layout != DESCRIPTOR_LAYOUT:
        return "old"
    return "same"


def is_matches_file(path) -> bool:
    """Whether ``path`` is a didymosnet matches file (``match`` writes ``features_file``)."""
    import h5py

    try:
        with h5py.File(path, "r") as f:
            return "features_file" in f.attrs
    except Exception:  # noqa: BLE001 - damaged or not HDF5
        return False


def refusal(path, state: str, feature: str, version: str, what: str = "features") -> str:
    """The one-line refusal for an existing output that is not ours to extend."""
    if state == "other":
        import h5py

        with h5py.File(path, "r") as f:
            have = "{} ({})".format(*get_texts([(f, "feature"), (f, "version")], path))
        return f"{path} holds {what} of {have}, not {feature} ({version}); use another --out or --overwrite"
    if state == "old":
        return f"{path} holds {what} in the old (N, D) descriptor layout; use another --out or --overwrite"
    return f"{path} exists and is not a didymosnet {what} file; use another --out or --overwrite"
