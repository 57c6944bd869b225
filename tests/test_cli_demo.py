"""`didymosnet demo` end to end (the fast CI variant; the full demo is timed by hand, see docs/cli.md)."""

from __future__ import annotations

import json

from didymosnet.cli import main


def _cli(*argv):
    return main([str(a) for a in argv])


def test_demo_fast_end_to_end(tmp_path, capsys):
    out = tmp_path / "demo"
    assert _cli("demo", "--fast", "--out", out, "--random-weights", "--quiet") == 0
    text = capsys.readouterr().out
    assert "SIFT (OpenCV)" in text and "inliers" in text
    r = json.loads((out / "results.json").read_text())
    rows = {x["feature"]: x for x in r["rows"]}
    assert rows["sift"]["inliers"] > 50 and rows["sift"]["inliers"] <= rows["sift"]["putative"]
    assert "dog+didymosnet" in rows  # shipped weights or the labelled untrained fallback
    for f in ("demo_matches.png", "demo_tracks.png"):
        assert (out / f).stat().st_size > 20_000
