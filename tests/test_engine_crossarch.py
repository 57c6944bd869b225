"""The cross-architecture bit check (benchmarks/engine_crossarch.py): a round trip here passes, a changed
reference output is reported with its differing bits and a non-zero exit status."""

import importlib.util
import json
from pathlib import Path

import numpy as np

SCRIPT = Path(__file__).resolve().parents[1] / "benchmarks" / "engine_crossarch.py"


def _load():
    spec = importlib.util.spec_from_file_location("engine_crossarch", SCRIPT)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_round_trip_identical_and_a_flipped_bit_is_caught(tmp_path, capsys):
    xa = _load()
    d = tmp_path / "ref"
    xa.write(d, 64)
    ref = json.loads((d / "reference.json").read_text())
    assert set(ref["nets"]) == set(xa.NETS) and ref["n"] == 64
    out = tmp_path / "res.json"
    assert xa.check(d, 1, out) == 0
    res = json.loads(out.read_text())
    assert all(r["identical"] and r["ok"] for r in res["rows"]) and res["kernel_target"]["cpu_name"]
    assert all(r["trunk_identical"] for r in res["rows"] if r["net"] != "didymosnet_pmp")  # float tails
    bits = np.load(d / "didymosnet_pm.npy")
    bits[5, 3] ^= 0b100  # one bit of one descriptor
    np.save(d / "didymosnet_pm.npy", bits)
    capsys.readouterr()
    assert xa.check(d, 1, None) == 1
    lines = capsys.readouterr().out.splitlines()
    assert "DIFFERENT (1 bits differ" in next(r for r in lines if r.startswith("didymosnet_pm "))
    assert "identical" in next(r for r in lines if r.startswith("didymosnet "))
