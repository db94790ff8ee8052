"""One rate-bounded F-16 design per choice of γ level and Algorithm 1 start, flown.

Usage::

    f16-robust reproduce --quick --out quick            # the stages this reuses
    cp -r quick lever && rm -f lever/stages/rate_bounded.npz
    python tools/rate_bounded_levers.py lever constant constant_nominal [--grid report.json]
        [--blend 0.5] [--continuum 100]

It runs the rate-bounded stage's design step (`f16.paper.rate_bounded`: the nominal SDP with
the basis, Algorithm 1, the closed-form controller, P(20), the doublet campaign) once, with
no grid refinement and the rate bounds from the constant robust controller's flights, on the
reproduction's grid or on the final grid of a ``--rate-bounded`` report (``--grid``), and
prints one JSON line: γ, the ellipsoid, how far the pair is from constant
(`f16.paper.rate_bounded.rho_dependence`), P(13-15), P(20), the median RMS error and
overshoot beside the constant robust design's, and the cell-centre poles. ``--blend θ``
starts Algorithm 1 from θ × the constant nominal pair (lifted) + (1 − θ) × the rate-bounded
nominal pair (a measurement, not a stage choice); ``--continuum N`` also runs
`robustlmi.lpv.verify_continuum` with N samples.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np

import robustlmi as rl
from f16.control.parametric import parametric_model
from f16.driver import Context, to_json
from f16.driver.store import StageStore
from f16.paper import rate_bounded as rb
from f16.paper.config import STAGE_FORMAT, ReproduceConfig
from f16.paper.records import ClosedLoopStage, EllipsoidStage, NominalStage, SimulationStage
from f16.paper.stages import RobustProblems, model_stage


def _stages(out: Path):
    cfg = ReproduceConfig.make(quick=True, rate_bounded=True)
    store = StageStore(out, cfg.stage_key() | {"stage_format": STAGE_FORMAT}, resume=True)
    ctx = Context(cfg, store, out, progress=False, verbose=True)
    gp, _ = ctx.run("model", model_stage)
    got = {name: ctx.cached(name, None, rec) for name, rec in (
        ("nominal", NominalStage), ("ellipsoid", EllipsoidStage),
        ("closed_loop", ClosedLoopStage), ("simulation", SimulationStage))}
    return ctx, gp, got


def _blended(theta: float, nominal):
    """Algorithm 1's start replaced by the blend (the stage's function wrapped)."""
    plain = rb._robust_with_basis

    def robust(ctx, gp, gamma, lyap, start, out):
        Rc, Sc = rb.lift_pair(nominal.R, nominal.S, lyap.K)
        R0, S0 = (np.asarray(m) for m in start)
        return plain(ctx, gp, gamma, lyap,
                     (theta * Rc + (1 - theta) * R0, theta * Sc + (1 - theta) * S0), out)
    return robust


def _line(res: dict, const: dict, btw) -> dict:
    sim = res["simulation"]["median"]
    return {
        "gamma_design": res["gamma_design"], "gamma_nominal_rb": res["nominal"]["gamma"],
        "ellipsoid": {k: res["ellipsoid"][k] for k in ("status", "iterations", "moved")},
        "rho_dependence": res["rho_dependence"], "p13_15": res["p13_15"]["p"],
        "p20": res["p20"]["p"], "rms": sim["rms_error"], "overshoot": sim["overshoot"],
        "departed": res["simulation"]["n_departed"],
        "rms_rate_zero": res["simulation_frozen"]["median"]["rms_error"],
        "rms_unscheduled": res["simulation_unscheduled"]["median"]["rms_error"],
        "rms_constant": const["median"]["rms_error"],
        "ratio": sim["rms_error"] / const["median"]["rms_error"],
        "centre_pole": btw["rate_bounded"]["pole_real_max"]}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("out", type=Path)
    ap.add_argument("gamma_level", choices=sorted(rb.GAMMA_LEVELS))
    ap.add_argument("start", choices=sorted(rb.STARTS))
    ap.add_argument("--grid", type=Path, help="report.json whose rate-bounded grid to use")
    ap.add_argument("--blend", type=float, help="θ of the blended start (start 'nominal')")
    ap.add_argument("--continuum", type=int, default=0, help="verify_continuum samples")
    args = ap.parse_args()
    ctx, gp, got = _stages(args.out)
    ell, closed = got["ellipsoid"], got["closed_loop"]
    seen, gamma_star = rb._stage_inputs(got["nominal"], got["simulation"], closed)
    constant = {"gamma_star": gamma_star, "gamma": float(closed.designs["robust"].gamma),
                "nominal": (got["nominal"].R, got["nominal"].S),
                "robust": RobustProblems(gp).at(float(ell.gamma)).unpack(ell.run.x)}
    plant = parametric_model()
    if args.grid:
        gp = plant.grid(np.asarray(json.loads(args.grid.read_text())["rate_bounded"]
                                   ["grid_points"]))
    if args.blend is not None:
        rb._robust_with_basis = _blended(args.blend, got["nominal"])
    t0 = time.perf_counter()
    res, ctrl, _ = rb._design_and_fly(ctx, gp, plant, seen, "the constant robust controller",
                                      constant, 0, rb.DesignChoice(args.gamma_level, args.start))
    if ctrl is None:
        raise SystemExit(f"design failed at {res['failed']}")
    line = _line(res, got["simulation"].controllers["robust"],
                 rb.between_grid_points({"rate_bounded": ctrl}))
    line |= {"choice": [args.gamma_level, args.start], "blend": args.blend,
             "seconds": time.perf_counter() - t0}
    if args.continuum:
        line["continuum"] = rb.continuum_summary(rl.lpv.verify_continuum(
            ctrl, plant, args.continuum, rate_bounds=res["rate_bounds"],
            rng=ctx.config.rng("rate_bounded_continuum")))
    print(json.dumps(to_json(line)))


if __name__ == "__main__":
    main()
