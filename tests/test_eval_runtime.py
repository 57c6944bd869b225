"""The runtime benchmark's structure on a tiny configuration (the real table: benchmarks/runtime_table.py)."""

import json

import pytest

pytest.importorskip("torch")

from didymosnet.eval.runtime import format_markdown, ratios, run_benchmark  # noqa: E402


def test_benchmark_structure(tmp_path):
    res = run_benchmark(threads=1, repeats=1, ns=(40, 80), rows=["dog+hynet", "dog+didymosnet", "fast+didymosnet_pmp"])
    assert res["machine"] and "1024" in res["image"]
    rows = {r["feature"]: r for r in res["results"]}
    assert set(rows) == {"dog+hynet", "dog+didymosnet", "fast+didymosnet_pmp"}
    for r in rows.values():
        assert r["threads"] == 1 and r["ms_per_desc"] > 0 and r["size_kb"] > 0
        assert set(r["per_n"]) == {"40", "80"}
        for p in r["per_n"].values():
            assert set(p) == {"detect_ms", "extract_ms", "describe_ms", "match_ms", "n"}
            assert p["n"] > 0 and all(p[k] >= 0 for k in ("detect_ms", "extract_ms", "describe_ms", "match_ms"))
    assert rows["fast+didymosnet_pmp"]["file_kb"] < 100
    rat = ratios(res)
    assert "hynet/dog+didymosnet ms_per_desc" in rat
    md = format_markdown(res)
    assert md.count("\n") == 4 and "dog+didymosnet" in md
    json.dumps(res)


def test_bench_cli_rejects_unknown_row():
    from didymosnet.cli import main

    assert main(["bench", "--rows", "nosuchrow", "--repeats", "5"]) == 2
