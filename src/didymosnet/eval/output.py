"""Writing evaluation results: JSON plus a Markdown table, each next to its parent folder."""

from __future__ import annotations

import json
from pathlib import Path


def write_results(res: dict, format_table, json_out=None, table_out=None) -> None:
    """Write ``res`` as JSON to ``json_out`` and ``format_table(res)`` to ``table_out`` (either optional)."""
    if json_out:
        Path(json_out).parent.mkdir(parents=True, exist_ok=True)
        Path(json_out).write_text(json.dumps(res, indent=1) + "\n")
    if table_out:
        Path(table_out).parent.mkdir(parents=True, exist_ok=True)
        Path(table_out).write_text(format_table(res))
