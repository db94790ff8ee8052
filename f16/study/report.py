"""``report.md`` of ``f16-robust study`` and the findings it states, from the measured rows.

`findings` computes the two answers of the study from the rows (never from fixed
text): p*, the smallest p at which a randomized design of γ costs less wall time than the
worst-case (vertex) design, measured or predicted; and what accepting a risk buys: the
randomized γ at each ε against the vertex γ of the same p, with each design's probability
on the common Monte Carlo sample.
"""

from __future__ import annotations

from robustlmi import status as st

from .methods import RANDOMIZED

RISK_METHODS = ("scenario", *RANDOMIZED)
"""The designs that accept a risk ε (their answer holds with a probability)."""
CERTIFICATES = ("vertex", "matrix_cube")
"""The deterministic certificates (every Δ of the box)."""


def _rows(report: dict, method: str, p: int, eps=None) -> dict | None:
    for r in report["rows"]:
        if r["method"] == method and r["p"] == p and r.get("eps") == eps:
            return r
    return None


def _cost(row: dict | None) -> tuple[float | None, bool]:
    """(seconds, predicted?) of a row: measured, or predicted for a not-run row."""
    if row is None:
        return None, False
    if row["status"] == st.NOT_RUN:
        pred = row.get("predicted") or {}
        return pred.get("seconds"), True
    return row["seconds"], False


def _certificate(report: dict, p: int) -> tuple[dict | None, float | None, bool]:
    """(the certificate row with the lowest γ, the cheapest certificate's seconds, predicted?)."""
    rows = [r for r in (_rows(report, m, p) for m in CERTIFICATES) if r is not None]
    solved = [r for r in rows if r["success"] and r["gamma"] is not None]
    best = min(solved, key=lambda r: r["gamma"]) if solved else None
    costs = [(c, pred) for c, pred in map(_cost, rows) if c is not None]
    seconds, predicted = min(costs) if costs else (None, False)
    return best, seconds, predicted


def findings(report: dict) -> dict:
    """p*, the cost comparison per p, the cube's gap, the γ each ε buys (from the rows)."""
    ps = sorted({r["p"] for r in report["rows"]})
    eps_levels = report["config"]["eps_levels"]
    cost, gains, cube = [], [], []
    p_star = None
    for p in ps:
        cert, c_sec, c_pred = _certificate(report, p)
        vertex, mc = _rows(report, "vertex", p), _rows(report, "matrix_cube", p)
        if mc and mc["gamma"] is not None:
            vg = vertex["gamma"] if vertex and vertex["gamma"] is not None else None
            cube.append({"p": p, "gamma": mc["gamma"], "seconds": mc["seconds"],
                         "vertex_gamma": vg, "vertex_seconds": _cost(vertex)[0],
                         "vertex_predicted": _cost(vertex)[1],
                         "gap": None if vg is None else mc["gamma"] / vg - 1.0})
        best = None
        for method in RISK_METHODS:
            for eps in eps_levels:
                r = _rows(report, method, p, eps)
                total = None if r is None else r["seconds"] + r.get("compile_seconds", 0.0)
                if r is not None and r["success"] and (best is None or total < best[2]):
                    best = (method, eps, total)
        entry = {"p": p, "certificate": None if cert is None else cert["method"],
                 "certificate_seconds": c_sec, "certificate_predicted": c_pred,
                 "certificate_gamma": None if cert is None else cert["gamma"],
                 "randomized": None if best is None else
                 {"method": best[0], "eps": best[1], "seconds": best[2]}}
        cost.append(entry)
        if p_star is None and best is not None and c_sec is not None and best[2] < c_sec:
            p_star = p
        gains += _gains(report, p, eps_levels, entry, cert)
    return {"p_star": p_star, "cost": cost, "risk": gains, "cube": cube}


def _gains(report: dict, p: int, eps_levels, entry: dict, cert: dict | None) -> list[dict]:
    out = []
    for method in RISK_METHODS:
        for eps in eps_levels:
            r = _rows(report, method, p, eps)
            if r is None or r["gamma"] is None:
                continue
            g = {"p": p, "method": method, "eps": eps, "gamma": r["gamma"],
                 "radius_norm": r.get("radius_norm"),
                 "probability": (r.get("probability") or {}).get("p"),
                 "risk_bound": r.get("risk_bound"),
                 "certificate": entry["certificate"],
                 "certificate_gamma": entry["certificate_gamma"],
                 "certificate_probability": ((cert or {}).get("probability") or {}).get("p")}
            if entry["certificate_gamma"]:
                g["gamma_change"] = r["gamma"] / entry["certificate_gamma"] - 1.0
            out.append(g)
    return out


def _stage_seconds(report: dict) -> float:
    """Seconds of every stage when it was computed (reused ones: by the run that did)."""
    return sum(s["seconds"] for s in report.get("stages", {}).values())


def _eps(row: dict) -> str:
    return "" if row.get("eps") is None else f" ε = {row['eps']:g}"


def _num(v, fmt: str = ".4g") -> str:
    return "–" if v is None else format(v, fmt)


def _prob(r: dict, key: str = "probability") -> str:
    pr = r.get(key)
    if not pr:
        return "–"
    return f"{100 * pr['p']:.2f} % [{100 * pr['low']:.2f}, {100 * pr['high']:.2f}]"


def _support(r: dict) -> str:
    if r.get("support") is None:
        return "–"
    return f"{r['support']} / {r['risk_bound']:.3g}"


def _table(report: dict) -> list[str]:
    lines = ["| p | method | ε | status | γ | P(13–15) (95 % CI) | P(20) (95 % CI) | s "
             "| coverage | blocks | ‖x‖ | support / risk bound |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in report["rows"]:
        sec = _num(r["seconds"], ".1f")
        if r["status"] == st.NOT_RUN and r.get("predicted"):
            sec = f"({_num(r['predicted']['seconds'], '.3g')} predicted)"
        lines.append(f"| {r['p']} | {r['method']} | {_num(r.get('eps'), 'g')} | {r['status']} "
                     f"| {_num(r['gamma'])} | {_prob(r)} | {_prob(r, 'p20')} | {sec} "
                     f"| {r.get('coverage') or '–'} "
                     f"| {_num(r.get('n_blocks'), ',')} | {_num(r.get('radius_norm'), ',.0f')} "
                     f"| {_support(r)} |")
    return lines


def _cost_words(f: dict) -> list[str]:
    out = []
    for c in f["cost"]:
        rnd = c["randomized"]
        v = c["certificate_seconds"]
        vtxt = "–" if v is None else (f"{v:.1f} s"
                                      f"{' (predicted)' if c['certificate_predicted'] else ''}")
        rtxt = ("no randomized design succeeded" if rnd is None else
                f"{rnd['method']} at ε = {rnd['eps']:g}: {rnd['seconds']:.1f} s with the compile")
        out.append(f"- p = {c['p']}: cheapest deterministic certificate {vtxt}; cheapest "
                   f"randomized γ search {rtxt}.")
    if f["p_star"] is None:
        out.insert(0, "In these runs no randomized design was cheaper than the cheapest "
                      "deterministic certificate (vertex SDP or matrix cube) at any p studied.")
    else:
        out.insert(0, f"**p\\* = {f['p_star']}**: from p = {f['p_star']} on, the cheapest "
                      "randomized design (with the compile of the LMIs) took less wall time "
                      "than the cheapest deterministic certificate (measured, or predicted "
                      "where it was not run).")
    return out


def _cube_words(f: dict) -> list[str]:
    out = []
    for c in f.get("cube", []):
        if c["gap"] is None:
            vs = "no vertex SDP at this p"
        else:
            vs = (f"{100 * c['gap']:+.3f} % against the vertex γ {c['vertex_gamma']:.5g} "
                  f"({c['vertex_seconds']:.1f} s"
                  f"{' predicted' if c['vertex_predicted'] else ''})")
        out.append(f"- p = {c['p']}: matrix cube γ = {c['gamma']:.5g} in {c['seconds']:.1f} s, "
                   f"{vs}.")
    return out


def _risk_words(f: dict) -> list[str]:
    out = []
    for g in f["risk"]:
        if g.get("gamma_change") is None:
            vs = "no deterministic certificate at this p"
        else:
            word = "lower" if g["gamma_change"] < 0 else "higher"
            vs = (f"{abs(100 * g['gamma_change']):.2f} % {word} than the {g['certificate']} "
                  f"γ {g['certificate_gamma']:.5g}")
        prob = "–" if g["probability"] is None else f"{100 * g['probability']:.2f} %"
        risk = ("" if g.get("risk_bound") is None else
                f", a-posteriori violation bound {g['risk_bound']:.3g}")
        out.append(f"- p = {g['p']}, {g['method']} ε = {g['eps']:g}: γ = {g['gamma']:.5g} "
                   f"({vs}); measured probability {prob}{risk}.")
    out += _eps_pairs(f["risk"])
    lower = [g for g in f["risk"] if (g.get("gamma_change") or 0) < 0]
    if not lower:
        out.insert(0, "On the one feasible set, accepting risk bought **no** lower γ than the "
                      "deterministic certificate wherever both were computed.")
    else:
        best = min(lower, key=lambda g: g["gamma_change"])
        out.insert(0, f"On the one feasible set, accepting risk bought up to "
                      f"{abs(100 * best['gamma_change']):.2f} % lower γ than the deterministic "
                      f"certificate (p = {best['p']}, {best['method']} at ε = {best['eps']:g}, "
                      f"measured probability {100 * (best['probability'] or 0):.2f} %).")
    return out


def _doublet_words(d: dict | None) -> list[str]:
    if not d:
        return []
    if d.get("status") != "done":
        return ["## Nonlinear doublets", "", f"Not run: {d.get('message')}.", ""]
    lines = ["## Nonlinear doublets", "",
             f"{d['n_samples']} samples of all {d['p']} coefficients (δ uniform), the same for "
             "every controller:", "",
             "| design | γ | departed | median RMS error | median max error | median "
             "overshoot |", "|---|---|---|---|---|---|"]
    for label, s in d["controllers"].items():
        g = d["designs"][label]["gamma"]
        med = s.get("median", {})
        lines.append(f"| {label} | {_num(g)} | {s['n_departed']} of {s['n_samples']} | "
                     f"{_num(med.get('rms_error'))} | {_num(med.get('max_error'))} | "
                     f"{_num(med.get('overshoot'))} |")
    lines += ["", "Median over the samples that did not depart. RMS and max error: the "
              "flight-path angle γ against the ideal model's γ, in degrees; overshoot: the "
              "largest overshoot over the doublet's steps, in percent of the step "
              "(definitions: f16.sim.metrics)."]
    return [*lines, "", f"![doublets]({d['figure']})", ""]


def _method_words(cfg: dict) -> list[str]:
    """One line per method of the table: what it imposes, and what its γ guarantees."""
    words = {
        "vertex": "every vertex of the Δ box (2^p points): the worst case, exact for affine Δ",
        "matrix_cube": "Ben-Tal & Nemirovski's relaxation: an inner approximation of the "
                       "worst case, polynomial in p",
        "grid": f"a grid of {cfg.get('grid_k', 'k')} points per axis ("
                f"{cfg.get('grid_k', 'k')}^p points)",
        "scenario_small": f"only {cfg.get('scenario_small_n', 'a few')} random Δ: a cheap "
                          "baseline that shows how low γ gets with almost no robustness; it "
                          "carries no probabilistic guarantee (compare its measured probability)",
        "scenario": f"Campi–Garatti's N random Δ for risk 1 − ε at confidence 1 − δ (δ = "
                    f"{cfg.get('delta')}): "
                    "P(feasible) ≥ ε with that confidence",
        "ellipsoid": "the paper's Algorithm 1 with Oishi's stopping rule, inside a bisection "
                     "over γ",
        "gradient": "stochastic subgradient steps with the same stopping rule, inside a "
                    "bisection over γ",
        "sequential": "scenario SDPs of growing size validated by fresh samples",
    }
    used = [m for m in words if m in cfg.get("methods", ())]
    return [f"- `{m}`: {words[m]}." for m in used]


def _eps_pairs(risk: list[dict]) -> list[str]:
    """Same p and method at the lowest and highest ε: what the extra risk buys in γ."""
    out = []
    keys = sorted({(g["p"], g["method"]) for g in risk})
    for p, method in keys:
        got = sorted((g["eps"], g["gamma"]) for g in risk if (g["p"], g["method"]) == (p, method))
        if len(got) < 2:
            continue
        (e_lo, g_lo), (e_hi, g_hi) = got[0], got[-1]
        change = 100 * (g_lo / g_hi - 1)
        how = (f"the same γ as ε = {e_hi:g}" if change == 0 else
               f"γ {abs(change):.1f} % {'lower' if change < 0 else 'higher'} than ε = {e_hi:g}")
        out.append(f"- p = {p}, {method}: ε = {e_lo:g} gives {how} ({g_lo:.4g} vs {g_hi:.4g}).")
    return out


def render_markdown(report: dict) -> str:
    """The study's report (``report.md``)."""
    f = report["findings"]
    cfg = report["config"]
    fs = report["feasible_set"]
    free = report.get("gamma_nominal_no_radius")
    lines = [
        "# Many uncertain coefficients: randomized vs deterministic robust design",
        "",
        f"**One feasible set for every method**: ‖(svec R̃, svec S̃, γ)‖ ≤ {fs['radius']:g} in "
        f"{fs['coordinates']} coordinates (states scaled by the nominal plant's Osborne "
        f"balancing), margin F ≼ −{fs['margin']:g}·I. The SDPs impose the norm bound, the "
        "randomized methods carry it as a Δ-free LMI block and start from a ball containing "
        "it, and the Monte Carlo test checks the margin and the norm bound. Nominal γ* on "
        f"this set {report['gamma_nominal']:.5g}; without the radius "
        + ("–" if free is None else f"{free:.5g}") + ".",
        "",
        f"Coefficients in the order added: {', '.join(cfg['coefficients'])}; p studied: "
        f"{', '.join(map(str, cfg['p_values']))}. Nominal γ* = {report['gamma_nominal']:.4g}; "
        f"n = {report['n']} decision variables. Every design's probability of (13)–(15) is "
        f"measured on one common Monte Carlo sample of {cfg['n_mc']:,} uniform Δ per p "
        "(Clopper–Pearson 95 %). Ran on: " + str(report.get("executor", "this process")) +
        f"; the stages took {_stage_seconds(report):.0f} s in all (this run "
        f"{report.get('timings', {}).get('total', 0):.0f} s"
        + (f", reusing {', '.join(report['reused_stages'])}" if report.get("reused_stages")
           else "") + ").",
        "",
        "## Where randomized design becomes cheaper",
        "",
        *_cost_words(f),
        "",
        "## The matrix cube against the vertices",
        "",
        *_cube_words(f),
        "",
        "## What accepting risk ε buys",
        "",
        *_risk_words(f),
        "",
        *_doublet_words(report.get("doublet")),
        "## Every run",
        "",
        "`method` names the algorithm and `ε` its probability level. Deterministic designs "
        "minimise γ in one SDP (γ a variable); randomized ones by bisection over γ "
        f"(rtol {cfg['rtol']}, at most {cfg['max_steps']} trials, iteration cap "
        f"{cfg['max_iter']:,}). `not_run` rows give the predicted size instead.",
        "",
        *_method_words(cfg),
        "",
        *_table(report),
        "",
        f"‖x‖ = ‖(svec R̃, svec S̃, γ)‖ of the design (every method imposes ≤ "
        f"{fs['radius']:g}). Support / risk bound: the scenario program's final support "
        "sub-sample and Garatti & Campi's (2022) a-posteriori bound on its violation "
        f"probability at confidence 1 − {cfg['delta']:g}. P(20): the paper's second check, "
        "the probability that the closed-loop LMI (20) holds with the controller (16)–(18) "
        "built from the nominal plant at the design's (R, S, γ) and the one Lyapunov matrix "
        "from (R, S) (its own sample of the same size).",
        "",
        "Coverage: `exact` — the SDP certifies every Δ of the box; `over-bound` — it "
        "certifies the larger box where the non-affine terms vary independently within their "
        "ranges (also every Δ of the box); `sampled only` — only the points tried "
        "(randomized methods, scenario SDPs).",
        "",
        "## Figures",
        "",
        *[f"![{k}]({v})" for k, v in report.get("figures", {}).items()],
        "",
        "## Not run",
        "",
        *[f"- p = {r['p']}, {r['method']}{_eps(r)}"
          f": {r['message']}" for r in report["rows"] if r["status"] == st.NOT_RUN],
        "",
    ]
    return "\n".join(lines)
