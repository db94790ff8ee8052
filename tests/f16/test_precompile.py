"""The reproduction's background compile: the simulation's warmer compiles what a real
campaign then loads, the pipeline's warmers exist, and a stage's wait is timed and said."""

import json
import os
import subprocess
import sys
import textwrap

import pytest

from f16.driver import Context
from f16.driver.store import StageStore
from f16.paper.config import ReproduceConfig
from f16.paper.pipeline import WARMERS, run_stages
from robustlmi import precompile as pc

# A campaign unlike the warmer's (two controllers of orders 3 and 2 on a 5-point scattered
# grid, 3 samples of all the uncertain coefficients), then what was compiled.
REAL_CAMPAIGN = textwrap.dedent("""
    import json
    import numpy as np
    from robustlmi.lpv import LPVController
    from f16.sim import closedloop, imex
    from f16.sim.simulate import Doublet, SimulationSettings, simulate_controllers
    pts = [[165.0, 22.0], [230.0, 18.0], [200.0, 35.0], [175.0, 40.0], [215.0, 28.0]]
    def k(n):
        return LPVController(pts, -2.0 * np.tile(np.eye(n), (5, 1, 1)), 0.01 * np.ones((5, n, 4)),
                             0.01 * np.ones((5, 2, n)), D=np.zeros((5, 2, 4)))
    settings = SimulationSettings(doublet=Doublet(start=0.05, width=0.05, duration=0.2))
    simulate_controllers([k(3), k(2)], 3, settings=settings, rng=1, deltas=None)
    kernels = closedloop.ENTRY_KERNELS + imex.ENTRY_KERNELS
    print(json.dumps({d.py_func.__name__: sum(d.stats.cache_misses.values()) for d in kernels}))
""")


def test_simulation_warmer_compiles_what_a_campaign_loads(tmp_path):
    env = dict(os.environ, NUMBA_CACHE_DIR=str(tmp_path))
    warm = subprocess.run([sys.executable, "-m", "robustlmi.precompile",
                           "f16.sim.precompile:simulation"], env=env, capture_output=True,
                          text=True, check=True, timeout=600)
    assert warm.stdout.split(" ")[:2] == ["done", "f16.sim.precompile:simulation"]
    out = subprocess.run([sys.executable, "-c", REAL_CAMPAIGN], env=env, capture_output=True,
                         text=True, check=True, timeout=600)
    misses = json.loads(out.stdout.strip().splitlines()[-1])
    assert misses == {"_output_pass": 0, "_explicit_pass": 0, "_implicit_pass": 0,
                      "_stage_sum": 0}


def test_pipeline_warmers_resolve_and_name_its_stages():
    import inspect

    source = inspect.getsource(run_stages)
    for stage, names in WARMERS.items():
        assert f'"{stage}"' in source
        for name in names:
            assert callable(pc.resolve(name)) and pc.resolve(name).kernels


class _Background:
    """Stands in for a `Precompile` whose warmer takes 0.3 s (the waiting side only)."""

    def __init__(self):
        self.asked = []

    def wait(self, names):
        import time

        self.asked.append(tuple(names))
        time.sleep(0.3)
        return 0.3


@pytest.mark.parametrize("resume", [False, True])
def test_a_stage_waits_for_its_warmers_and_says_so(tmp_path, capsys, resume):
    cfg = ReproduceConfig.make(quick=True)
    background = _Background()
    ctx = Context(cfg, StageStore(tmp_path, {"k": 0}, resume=True), tmp_path, progress=False,
                  precompile=background, warmers={"sim": ("f16.sim.precompile:simulation",)})
    ctx.cached("sim", lambda: {"v": 1})
    ctx.cached("other", lambda: {"v": 2})
    assert background.asked == [("f16.sim.precompile:simulation",), ()]
    assert ctx.compile_wait["sim"] == 0.3 and ctx.timings["sim"] >= 0.3
    assert "(including 0.3 s waiting for the background JIT compile)" in capsys.readouterr().err
    def noisy():
        import warnings

        warnings.warn("inaccurate", UserWarning, stacklevel=1)
        return {"v": 3}

    ctx.warmers = {"noisy": ("f16.sim.precompile:simulation",)}
    ctx.cached("noisy", noisy)
    line = [ln for ln in capsys.readouterr().err.splitlines() if ln.startswith("stage noisy:")]
    assert line[0].endswith(" s (1 warning, listed in the report; including 0.3 s waiting for "
                            "the background JIT compile)")  # one parenthesis, as the CLI test reads
    if resume:
        again = Context(cfg, StageStore(tmp_path, {"k": 0}, resume=True), tmp_path,
                        progress=False)
        again.cached("sim", lambda: {"v": 3})
        assert again.reused == ["sim"] and again.compile_wait["sim"] == 0.3
