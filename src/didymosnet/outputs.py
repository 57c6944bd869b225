"""Safe outputs: one rule for every command that writes a file or a folder.

* An existing output is replaced only with ``overwrite`` and only once the new one is
  complete: it is written under a temporary name beside the target
  (``.<name>.partial``), flushed to disk, then renamed over the target in one step.
* A failure (an exception, a kill) leaves the old output as it was; a stale temporary
  from a killed run is removed by the next run.
* A path whose parent is a file, or an output that is a folder where a file is expected
  (or the reverse), is one :class:`UserError` line.
* Missing output folders are created before the work; a command that fails removes those
  it created and left empty (:func:`remove_created_folders`, called by ``didymosnet.cli.main``).

:func:`atomic_output` is the context manager for files, :func:`atomic_dir` for folders;
:func:`check_output` only checks (for outputs that a command appends to and resumes, such as
``extract``'s features file).
"""

from __future__ import annotations

import os
import shutil
from contextlib import contextmanager
from pathlib import Path

from .errors import UserError


def partial_path(path) -> Path:
    """The temporary name beside ``path`` that a new output is written under."""
    path = Path(path)
    return path.with_name(f".{path.name}.partial")


#: folders that :func:`check_parent` created in this process, outermost first, so that a failed command
#: can remove the ones it left empty (:func:`remove_created_folders`)
_created: list[Path] = []


def check_parent(path) -> None:
    """Create the parent folders of ``path``; one UserError line if a parent is a file."""
    path = Path(path)
    missing = []
    for p in [path.parent, *path.parent.parents]:
        if p.exists():
            if not p.is_dir():
                raise UserError(f"cannot write {path}: {p} is a file, not a folder")
            break
        missing.append(p)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        raise UserError(f"cannot create the folder of {path}: {e.strerror}") from None
    _created.extend(reversed(missing))


def remove_created_folders() -> None:
    """Remove the folders that :func:`check_parent` created and that are still empty (innermost
    first): a command that fails leaves no empty output folder behind. Forgets them all."""
    for p in reversed(_created):
        try:
            p.rmdir()  # only an empty folder
        except OSError:
            pass
    forget_created_folders()


def forget_created_folders() -> None:
    """Keep the folders created so far (a command that succeeded)."""
    _created.clear()


def check_output(path, overwrite: bool, folder: bool = False, flag: str = "--overwrite") -> bool:
    """Check that ``path`` may be written; returns whether it exists.

    UserError if it exists and ``overwrite`` is false, if it is a folder where a file is
    expected (``folder=False``) or a file where a folder is, if its parent is a file, or if
    its folder accepts no new file (:func:`check_writable`).
    """
    path = Path(path)
    check_writable(path, folder)
    if path.exists() or path.is_symlink():
        if not overwrite:
            raise UserError(f"{path} exists; pass {flag} to replace it")
        return True
    return False


def check_writable(path, folder: bool = False) -> None:
    """Before the work: ``path``'s folder exists (created if need be) and accepts a new file, and
    ``path`` is not a folder where a file is expected (or the reverse). One UserError line otherwise,
    so that a bad output path fails before a long computation, not after it."""
    import tempfile

    from .defaults import WEIGHTS_DIR

    path = Path(path)
    if path.resolve() == WEIGHTS_DIR or WEIGHTS_DIR in path.resolve().parents:
        raise UserError(f"{path} is in the package's shipped weights folder; write it elsewhere")
    check_parent(path)
    if path.exists():
        if folder and not path.is_dir():
            raise UserError(f"{path} is a file; give a folder name")
        if not folder and path.is_dir():
            raise UserError(f"{path} is a folder; give a file name")
    where = path if folder and path.is_dir() else path.parent
    try:
        with tempfile.NamedTemporaryFile(dir=where, prefix=".didymosnet-probe-"):
            pass
    except OSError as e:
        raise UserError(f"cannot write {path}: {e.strerror or e}") from None


def check_not_input(
    outputs,
    inputs,
    suffixes=(".png", ".jpg", ".jpeg", ".tif", ".tiff", ".bmp", ".fits", ".fit", ".gif", ".npy"),
    replaced_folders=False,
) -> None:
    """UserError when an output path (None: not given) is one of the command's inputs, or an
    existing image (``suffixes``) directly inside an input folder, or one that an input glob matches:
    the run would replace what it reads. ``replaced_folders``: the outputs are folders that the run
    replaces as a whole (``atomic_dir``), so an input anywhere inside one is refused too."""
    import glob

    ins = []
    for i in inputs:
        if i is None:
            continue
        if any(c in str(i) for c in "*?[") and not Path(i).exists():
            ins += [Path(g).resolve() for g in glob.glob(str(i))]
        else:
            ins.append(Path(i).resolve())
    for o in outputs:
        if o is None:
            continue
        r = Path(o).resolve()
        for i in ins:
            if r == i or (i.is_dir() and r.parent == i and r.is_file() and r.suffix.lower() in suffixes):
                raise UserError(f"the output {o} is also an input; give another output name")
            if replaced_folders and r.is_dir() and r in i.parents:
                raise UserError(f"the output folder {o} holds the input {i}, and would replace it; give another output")


def _fsync(path: Path) -> None:
    try:
        fd = os.open(path, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


def _remove(p: Path) -> None:
    if p.is_dir() and not p.is_symlink():
        shutil.rmtree(p, ignore_errors=True)
    elif p.exists() or p.is_symlink():
        p.unlink(missing_ok=True)


@contextmanager
def atomic_output(path, overwrite: bool = False, checked: bool = False, flag: str = "--overwrite"):
    """Yield a temporary path to write ``path``'s new content to; rename it over ``path`` on success.

    ``checked``: the caller has already applied :func:`check_output` (e.g. to refuse before a
    long computation). On an exception the temporary is removed and ``path`` is untouched.
    """
    path = Path(path)
    if not checked:
        check_output(path, overwrite, flag=flag)
    tmp = partial_path(path)
    _remove(tmp)
    try:
        yield tmp
        if not tmp.exists():
            raise RuntimeError(f"nothing was written to {tmp}")
        _fsync(tmp)
        os.replace(tmp, path)
        _fsync(path.parent)
    finally:
        _remove(tmp)


@contextmanager
def atomic_dir(path, overwrite: bool = False, checked: bool = False, flag: str = "--overwrite"):
    """Like :func:`atomic_output` for a folder: yield an empty temporary folder, then swap it in.

    The old folder is moved aside, the new one renamed into place, then the old one removed,
    so at every moment ``path`` is either the complete old or the complete new folder (or,
    between the two renames, absent with the old one kept as ``.<name>.old``).
    """
    path = Path(path)
    if not checked:
        check_output(path, overwrite, folder=True, flag=flag)
    tmp = partial_path(path)
    old = path.with_name(f".{path.name}.old")
    _remove(tmp)
    tmp.mkdir(parents=True)
    try:
        yield tmp
        if path.exists():
            _remove(old)
            os.replace(path, old)
        os.replace(tmp, path)
        _remove(old)
    finally:
        _remove(tmp)


def write_text(path, text: str, overwrite: bool = True) -> Path:
    """Write a small text file atomically (default: replacing an existing one)."""
    with atomic_output(path, overwrite=overwrite) as tmp:
        Path(tmp).write_text(text)
    return Path(path)


def file_sha16(path) -> str:
    """The first 16 hex digits of a file's SHA-256: how weights files are named in versions and tables."""
    import hashlib

    return hashlib.sha256(Path(path).read_bytes()).hexdigest()[:16]
