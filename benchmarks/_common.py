"""Helpers shared by the benchmark scripts (run as ``python benchmarks/<name>.py``)."""

from __future__ import annotations

import json
from pathlib import Path


def write_json(path: Path, res: dict) -> None:
    """Write ``res`` to ``path`` atomically (a temporary file, then a rename) and say so."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(".json.tmp")
    tmp.write_text(json.dumps(res, indent=1))
    tmp.replace(path)
    print(f"wrote {path}")


def write_results(path: Path, res: dict, md_lines: list[str]) -> None:
    """``res`` as JSON at ``path`` (atomically) and the Markdown table ``md_lines`` next to it (.md), and print it."""
    write_json(path, res)
    Path(path).with_suffix(".md").write_text("\n".join(md_lines) + "\n")
    print("\n".join(md_lines))
