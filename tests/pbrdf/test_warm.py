"""`python -m pbrdf.warm` leaves every kernel a user call needs in the on-disk cache."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from tests.xdist_groups import CPU_BOUND

# After the warm step, a fresh process runs the public calls and an inversion, then reports
# each compiled dispatcher's cache misses (a miss = a compile on the user's path).
PROBE = r"""
import json
import numpy as np
from pbrdf import MATERIALS, MODELS, dolp, invert, mueller, kernels, stokes_out
from pbrdf.batch import Geometry
from pbrdf.zoo import kernels as zoo_kernels
p = MATERIALS["iron"]
rng = np.random.default_rng(1)
ti, tr, ph = rng.uniform(0, 80, 300_000), rng.uniform(0, 80, 300_000), rng.uniform(0, 360, 300_000)
dolp(ti, tr, ph, p); mueller(ti, tr, ph, p); dolp(30.0, 40.0, 180.0, p)
g = (np.array([30.0, 40, 50, 60, 45, 55, 35]), np.array([0.0, 10, 20, 30, 40, 50, 60]),
     np.array([0.0, 45, 90, 135, 180, 225, 270]))
truth = Geometry(*g).evaluate(p).dolp[0]
invert(*g, truth, seed=3)
for name in ("roughconductor", "priest-meier", "pplastic"):
    params = {n: hi for n, (_, hi) in MODELS[name].typical.items()}
    for distribution in ("beckmann", "ggx"):
        for call in (dolp, mueller, stokes_out):
            call(ti, tr, ph, params, model=name, distribution=distribution)
            call(30.0, 40.0, 180.0, params, model=name, distribution=distribution)
        rows = np.array([list(params.values())] * 400)
        forward = MODELS[name].forward(*g, {"distribution": distribution})
        forward(rows[:2]); forward(rows)
        MODELS[name].forward(ti, tr, ph, {"distribution": distribution})(rows[:2])
misses = {}
for module in (kernels, zoo_kernels):
    for name in dir(module):
        fn = getattr(module, name)
        if hasattr(fn, "stats") and hasattr(fn, "signatures") and fn.signatures:
            misses[module.__name__ + "." + name] = sum(fn.stats.cache_misses.values())
print(json.dumps(misses))
"""


@CPU_BOUND
@pytest.mark.slow
@pytest.mark.timeout(1200)  # its two steps' own 600 s bounds, not the suite's 300 s
def test_after_the_warm_step_a_fresh_process_compiles_nothing() -> None:
    # The cache the warm step keeps for the user (`pbrdf/__pycache__`, or NUMBA_CACHE_DIR if
    # the caller set one): after `make test`'s install it is warm already and this step only
    # checks it, instead of compiling every kernel again into a cache of the test's own.
    env = dict(os.environ)
    root = Path(__file__).resolve().parents[2]
    subprocess.run([sys.executable, "-m", "pbrdf.warm"], env=env, cwd=root, check=True,
                   capture_output=True, timeout=600)
    cache = Path(env.get("NUMBA_CACHE_DIR") or root / "pbrdf")
    assert any(cache.rglob("*.nbi"))  # numba's cache index files
    out = subprocess.run([sys.executable, "-c", PROBE], env=env, cwd=root, check=True,
                         capture_output=True, text=True, timeout=600).stdout
    misses = json.loads(out.strip().splitlines()[-1])
    assert {f"pbrdf.kernels.{name}" for name in (
        "prepare_geometry", "batch_serial", "dolp_serial", "dolp_parallel",
        "mueller_parallel")} <= set(misses)
    assert {f"pbrdf.zoo.kernels.{name}" for name in (
        "prepare_serial", "batch_serial", "batch_parallel", "dolp_serial", "dolp_parallel",
        "mueller_serial", "mueller_parallel")} <= set(misses)
    assert all(v == 0 for v in misses.values()), misses
