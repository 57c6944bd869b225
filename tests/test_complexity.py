"""Complexity accounting reproduces the paper's Table 1 MFLOPs and Table 3 model sizes."""

import json

import pytest

from didymosnet.cli import main
from didymosnet.complexity import count, zoo_complexity
from didymosnet.models import build_model

PAPER_MFLOPS = {"hynet": 39.67, "didymosnet": 2.84, "didymosnet_pm": 2.91, "didymosnet_pmp": 1.49}
PAPER_SIZE_KB = {"hynet": 5223, "didymosnet": 820, "didymosnet_pm": 1077, "didymosnet_pmp": 85}


@pytest.mark.parametrize("name", list(PAPER_MFLOPS))
def test_mflops_within_2_percent(name):
    c = count(build_model(name), name)
    assert c.mflops == pytest.approx(PAPER_MFLOPS[name], rel=0.02)


@pytest.mark.parametrize("name", list(PAPER_SIZE_KB))
def test_size_within_3_percent(name):
    c = count(build_model(name), name)
    assert c.size_kb == pytest.approx(PAPER_SIZE_KB[name], rel=0.03)


def test_binary_params_and_descriptor_kind():
    rows = {r.name: r for r in zoo_complexity()}
    assert rows["hynet"].binary_params == 0 and rows["baseline"].binary_params == 0
    # conv2..conv6 binary: 32·32·9 + 32·64·9 + 64·64·9 + 64·128·9 + 128·128·9
    assert rows["didymosnet"].binary_params == 285696
    assert rows["didymosnet_pmp"].binary_params == 285696 + 2 * 128 * 128 * 4 + 128 * 256 * 4
    assert rows["didymosnet_pm"].descriptor == "binary256"
    assert rows["didymosnet"].descriptor == "float128"
    # the baseline's three 2x2 convs are cheaper than HyNet's 8x8 conv in parameters
    assert rows["baseline"].params < rows["hynet"].params / 2


def test_models_json_cli(capsys):
    assert main(["models", "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    names = [d["name"] for d in data]
    assert "didymosnet_pmp" in names
    for d in data:
        assert set(d) == {"name", "params", "binary_params", "size_kb", "mflops", "descriptor"}
    assert main(["models"]) == 0
    assert "didymosnet_pmp" in capsys.readouterr().out
