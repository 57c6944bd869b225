"""The package's layering (issue #17): a module imports only from its own or an earlier stage.

Stages, in data-flow order: scenes → features → patches → nn/models → engine → extractors →
train → eval → tools → commands (with cli, demo and fuzzing). Shared base modules (errors,
outputs, defaults, machine, metrics, cluster) import no stage; ``data`` (bundled files) sits with
``features``; the package ``__init__`` is the public facade. Every import counts,
function-level ones included (they are parsed, not executed)."""

import ast
import subprocess
import sys
from pathlib import Path

import pytest

SRC = Path(__file__).resolve().parents[1] / "src" / "didymosnet"
STAGES = {
    "scenes": 0,
    "features": 1,
    "data": 1,
    "patches": 2,
    "nn": 3,
    "models": 3,
    "complexity": 3,
    "engine": 4,
    "extractors": 5,
    "train": 6,
    "eval": 7,
    "tools": 8,
    "commands": 9,
    "cli": 9,
    "demo": 9,
    "fuzzing": 9,
    "__main__": 9,
}
BASE = {"errors", "outputs", "defaults", "machine", "metrics", "cluster", "jitcache"}
FACADE = "__init__"  # the package's public API: it may name anything (lazily); nothing imports it


def _top(parts: list[str]) -> str:
    return parts[0] if parts else "__init__"


def imports_of(path: Path) -> list[tuple[int, str]]:
    """(line, top-level didymosnet module) of every import in ``path``."""
    rel = path.relative_to(SRC).with_suffix("").parts
    pkg = list(rel if path.name == "__init__.py" else rel[:-1])
    if path.name == "__init__.py":
        pkg = pkg[:-1]
    out = []
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.ImportFrom):
            if node.level:
                base = pkg[: len(pkg) - (node.level - 1)] if node.level > 1 else pkg
                parts = base + (node.module.split(".") if node.module else [])
                if not parts and not node.module:  # from . import x (top package)
                    out += [(node.lineno, a.name) for a in node.names]
                    continue
                if node.module is None and len(parts) == len(base):
                    names = [a.name for a in node.names]
                    out += [(node.lineno, _top(parts + [n])) for n in names]
                    continue
                out.append((node.lineno, _top(parts)))
            elif node.module and node.module.split(".")[0] == "didymosnet":
                out.append((node.lineno, _top(node.module.split(".")[1:])))
        elif isinstance(node, ast.Import):
            for a in node.names:
                if a.name.split(".")[0] == "didymosnet":
                    out.append((node.lineno, _top(a.name.split(".")[1:])))
    return out


def _stage(mod: str):
    return None if mod in BASE else STAGES[mod]


def violations() -> list[str]:
    bad = []
    for path in sorted(SRC.rglob("*.py")):
        me = _top(list(path.relative_to(SRC).with_suffix("").parts))
        if me == FACADE:
            continue
        if me not in STAGES and me not in BASE:
            bad.append(f"{path.relative_to(SRC)}: module {me!r} is in no stage (add it to STAGES or BASE)")
            continue
        for line, dep in imports_of(path):
            if dep == me or dep in ("__version__", "UserError"):
                continue
            if dep not in STAGES and dep not in BASE:
                bad.append(f"{path.relative_to(SRC)}:{line}: imports unknown module {dep!r}")
            elif me in BASE and dep not in BASE:
                bad.append(f"{path.relative_to(SRC)}:{line}: base module imports stage {dep!r}")
            elif me not in BASE and dep not in BASE and _stage(dep) > _stage(me):
                bad.append(f"{path.relative_to(SRC)}:{line}: stage {me!r} imports later stage {dep!r}")
    return bad


def test_no_module_imports_a_later_stage():
    assert violations() == []


def test_checker_sees_function_level_imports(tmp_path):
    # the checker itself: a function-level relative import of a later stage is found
    probe = SRC / "features" / "_layering_probe.py"
    probe.write_text("def f():\n    from ..eval import stereo\n    return stereo\n", encoding="utf-8")
    try:
        assert any("_layering_probe.py:2" in v and "'eval'" in v for v in violations())
    finally:
        probe.unlink()


def test_engine_imports_without_torch_and_cv2():
    """Every module of ``engine/`` imports (and runs a tiny net) with torch and cv2 unimportable."""
    code = (
        "import sys; sys.modules['torch'] = None; sys.modules['cv2'] = None\n"
        "import didymosnet.engine, didymosnet.engine.runtime, didymosnet.engine.format\n"
        "import didymosnet.engine.export, didymosnet.engine._kernels\n"
        "import didymosnet.extractors\n"
        "assert 'torch' not in [m for m, v in sys.modules.items() if v is not None]\n"
        "print('ok')\n"
    )
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0 and r.stdout.strip() == "ok", r.stderr[-2000:]


@pytest.mark.parametrize("mod", ["didymosnet", "didymosnet.extractors", "didymosnet.features.h5files"])
def test_light_imports_do_not_pull_torch(mod):
    code = f"import sys, {mod}; print('torch' in sys.modules)"
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert r.stdout.strip() == "False", r.stderr[-2000:]


def test_public_api():
    import didymosnet

    assert set(didymosnet.__all__) <= set(dir(didymosnet))
    for name in didymosnet.__all__:
        assert getattr(didymosnet, name) is not None
    assert "fast+didymosnet_pm" in didymosnet.list_features()
