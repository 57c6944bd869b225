"""Cache hits without numba's registry refresh (didymosnet.jitcache, issue #18 cold start)."""

import json
import os
import subprocess
import sys

SCRIPT = r"""
import json, sys
import numpy as np
from didymosnet.features.match import match_mutual_nn
from numba.core.registry import cpu_target
rng = np.random.default_rng(0)
a, b = rng.integers(0, 256, (300, 32), dtype=np.uint8), rng.integers(0, 256, (280, 32), dtype=np.uint8)
fa, fb = rng.standard_normal((300, 128), dtype=np.float32), rng.standard_normal((280, 128), dtype=np.float32)
mb, db = match_mutual_nn(a, b)
mf, df = match_mutual_nn(fa, fb)
print(json.dumps({"refreshed": len(cpu_target.target_context._registries) > 0,
                  "m": [mb.tolist(), db.tolist(), mf.tolist(), df.round(4).tolist()]}))
"""


def _run(env):
    r = subprocess.run([sys.executable, "-c", SCRIPT], env=env, capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr[-2000:]
    return json.loads(r.stdout.strip().splitlines()[-1])


def test_cache_hits_skip_the_refresh_and_give_the_same_results(tmp_path):
    env = dict(os.environ, NUMBA_CACHE_DIR=str(tmp_path / "numba"))
    env.pop("DIDYMOSNET_NUMBA_REFRESH", None)
    first = _run(env)  # empty cache: numba compiles (and refreshes its target itself)
    assert first["refreshed"]
    second = _run(env)  # cache hits: loaded without the refresh, same matches
    assert not second["refreshed"] and second["m"] == first["m"]
    third = _run(dict(env, DIDYMOSNET_NUMBA_REFRESH="1"))  # numba's own path, same matches
    assert third["refreshed"] and third["m"] == first["m"]
