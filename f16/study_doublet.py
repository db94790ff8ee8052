"""The study's nonlinear doublet campaign: the worst-case and the risk-accepting designs.

At the largest p where the randomized method reached its highest probability level ε (the
ε = 0.99 design when it exists), the controllers (16)-(18) of that design, of the worst-case
(vertex) design at the largest p where the vertex SDP ran, and of the nominal design are
flown through the paper's doublet on the nonlinear F-16 with the same random factors of all p
coefficients (δ uniform on [−1, 1]^p, Δ_k = b_k δ_k): `f16.simulate.simulate_controllers`,
one batch.
"""

from __future__ import annotations

import math
from dataclasses import asdict

import numpy as np

import robustlmi as rl


def pick_designs(rows: list[dict], eps_levels) -> tuple[int | None, dict[str, dict]]:
    """(p of the campaign, {label: row}) of the designs to fly (module docstring)."""
    best = None
    for eps in sorted(eps_levels, reverse=True):
        done = [r for r in rows if r["method"] == "ellipsoid" and r.get("eps") == eps
                and r["success"]]
        if done:
            best = max(done, key=lambda r: r["p"])
            break
    if best is None:
        return None, {}
    p = best["p"]
    vertex = [r for r in rows if r["method"] == "vertex" and r["success"]]
    chosen = {"nominal": next(r for r in rows if r["method"] == "nominal" and r["p"] == p)}
    if vertex:
        v = max(vertex, key=lambda r: r["p"])
        chosen[f"vertex (p = {v['p']})"] = v
    chosen[f"ellipsoid ε = {best['eps']:g} (p = {p})"] = best
    return p, chosen


def doublet_stage(ctx, model, rows: list[dict], designs: dict[int, dict]) -> dict:
    """Fly the chosen designs; write ``figures/doublets.png``; return the summaries."""
    from matplotlib.figure import Figure

    from .metrics import doublet_metrics, summarize
    from .plots import plot_doublet_responses
    from .reproduce import _save_figure
    from .simulate import Doublet, simulate_controllers
    from .study_lmi import nominal_plant, study_plant

    cfg = ctx.config
    p, chosen = pick_designs(rows, cfg.eps_levels)
    if p is None:
        return {"status": rl.status.NOT_RUN, "message": "no randomized design to fly"}
    names = cfg.coefficients[:p]
    gp = nominal_plant(study_plant(model, names[:1]))
    controllers = {}
    for label, row in chosen.items():
        pair = designs[row["p"]][_key(row)]
        R, S = pair["R"], pair["S"]
        controllers[label] = rl.lpv.synthesize_controller(gp, R, S, row["gamma"])
    rng = cfg.rng("doublet")
    d = rng.uniform(-1.0, 1.0, (cfg.n_sim, p))
    bounds = dict(zip(model.uncertain, model.bounds, strict=True))
    delta = {n: bounds[n] * d[:, k] for k, n in enumerate(names)}
    doublet = Doublet(duration=cfg.sim_duration, start=1.0,
                      width=min(5.0, (cfg.sim_duration - 2.0) / 2))
    runs = simulate_controllers(list(controllers.values()), delta=delta, doublet=doublet,
                                progress=ctx.progress, executor=ctx.executor)
    summaries = {}
    for label, res in zip(controllers, runs, strict=True):
        summaries[label] = asdict(summarize(doublet_metrics(res))) | {
            "n_clipped": int(np.any(res.clipped, axis=0).sum())}
    fig_dir = ctx.out / "figures"
    fig_dir.mkdir(exist_ok=True)
    n = len(runs)
    fig = Figure(figsize=(12, 4.2 * math.ceil(n / 2)), layout="constrained")
    axes = fig.subplots(math.ceil(n / 2), 2, sharey=True, squeeze=False).ravel()
    for unused in axes[n:]:
        fig.delaxes(unused)
    plot_doublet_responses(runs, ax=axes[:n], titles=list(controllers))
    _save_figure(fig, fig_dir / "doublets.png")
    return {"status": "done", "p": p, "coefficients": list(names), "n_samples": cfg.n_sim,
            "controllers": summaries, "figure": "figures/doublets.png",
            "designs": {k: {"p": r["p"], "method": r["method"], "eps": r.get("eps"),
                            "gamma": r["gamma"]} for k, r in chosen.items()}}


def _key(row: dict) -> str:
    return row["method"] if row.get("eps") is None else f"{row['method']}_{row['eps']:g}"
