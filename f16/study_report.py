"""``report.md`` of ``f16-robust study`` and the findings it states, from the measured rows.

`findings` computes the two answers of the study from the rows (never from fixed
text): p*, the smallest p at which a randomized design of γ costs less wall time than the
worst-case (vertex) design, measured or predicted; and what accepting a risk buys: the
randomized γ at each ε against the vertex γ of the same p, with each design's probability
on the common Monte Carlo sample.
"""

from __future__ import annotations

from robustlmi import status as st

from .study import RANDOMIZED
from .study import SDP_RADIUS as RADIUS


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


def findings(report: dict) -> dict:
    """p*, the cost comparison per p, and the γ each ε buys (all from the rows)."""
    ps = sorted({r["p"] for r in report["rows"]})
    eps_levels = report["config"]["eps_levels"]
    cost, gains = [], []
    p_star = None
    for p in ps:
        vertex = _rows(report, "vertex", p)
        v_sec, v_pred = _cost(vertex)
        best = None
        for method in RANDOMIZED:
            for eps in eps_levels:
                r = _rows(report, method, p, eps)
                total = None if r is None else r["seconds"] + r.get("compile_seconds", 0.0)
                if r is not None and r["success"] and (best is None or total < best[2]):
                    best = (method, eps, total)
        entry = {"p": p, "vertex_seconds": v_sec, "vertex_predicted": v_pred,
                 "vertex_gamma": vertex["gamma"] if vertex else None,
                 "randomized": None if best is None else
                 {"method": best[0], "eps": best[1], "seconds": best[2]}}
        cost.append(entry)
        if p_star is None and best is not None and v_sec is not None and best[2] < v_sec:
            p_star = p
        for method in RANDOMIZED:
            for eps in eps_levels:
                r = _rows(report, method, p, eps)
                if r is None or r["gamma"] is None:
                    continue
                g = {"p": p, "method": method, "eps": eps, "gamma": r["gamma"],
                     "radius_norm": r.get("radius_norm"),
                     "probability": (r.get("probability") or {}).get("p"),
                     "vertex_gamma": entry["vertex_gamma"],
                     "vertex_probability": ((vertex or {}).get("probability") or {}).get("p")}
                if entry["vertex_gamma"]:
                    g["gamma_change"] = r["gamma"] / entry["vertex_gamma"] - 1.0
                gains.append(g)
    return {"p_star": p_star, "cost": cost, "risk": gains}


def _stage_seconds(report: dict) -> float:
    """Seconds of every stage when it was computed (reused ones: by the run that did)."""
    return sum(s["seconds"] for s in report.get("stages", {}).values())


def _eps(row: dict) -> str:
    return "" if row.get("eps") is None else f" ε = {row['eps']:g}"


def _num(v, fmt: str = ".4g") -> str:
    return "–" if v is None else format(v, fmt)


def _prob(r: dict) -> str:
    pr = r.get("probability")
    if not pr:
        return "–"
    return f"{100 * pr['p']:.2f} % [{100 * pr['low']:.2f}, {100 * pr['high']:.2f}]"


def _table(report: dict) -> list[str]:
    lines = ["| p | method | ε | status | γ | P(13–15) (95 % CI) | s | coverage | blocks "
             "| ‖x‖ |", "|---|---|---|---|---|---|---|---|---|---|"]
    for r in report["rows"]:
        sec = _num(r["seconds"], ".1f")
        if r["status"] == st.NOT_RUN and r.get("predicted"):
            sec = f"({_num(r['predicted']['seconds'], '.3g')} predicted)"
        lines.append(f"| {r['p']} | {r['method']} | {_num(r.get('eps'), 'g')} | {r['status']} "
                     f"| {_num(r['gamma'])} | {_prob(r)} | {sec} | {r.get('coverage') or '–'} "
                     f"| {_num(r.get('n_blocks'), ',')} | {_num(r.get('radius_norm'), ',.0f')} |")
    return lines


def _cost_words(f: dict) -> list[str]:
    out = []
    for c in f["cost"]:
        rnd = c["randomized"]
        v = c["vertex_seconds"]
        vtxt = "–" if v is None else f"{v:.1f} s{' (predicted)' if c['vertex_predicted'] else ''}"
        rtxt = ("no randomized design succeeded" if rnd is None else
                f"{rnd['method']} at ε = {rnd['eps']:g}: {rnd['seconds']:.1f} s with the compile")
        out.append(f"- p = {c['p']}: vertex SDP {vtxt}; cheapest randomized γ search {rtxt}.")
    if f["p_star"] is None:
        out.insert(0, "In these runs no randomized γ search was cheaper than the vertex SDP at "
                      "any p studied (measured or predicted vertex cost).")
    else:
        out.insert(0, f"**p\\* = {f['p_star']}**: from p = {f['p_star']} on, the cheapest "
                      "randomized γ search (the compile of the LMIs plus the whole bisection) "
                      "took less wall time than the vertex SDP's single min-γ solve (measured, "
                      "or predicted where it was not run).")
    return out


def _risk_words(f: dict) -> list[str]:
    out = []
    for g in f["risk"]:
        if g.get("gamma_change") is None:
            vs = "no vertex γ at this p"
        else:
            word = "lower" if g["gamma_change"] < 0 else "higher"
            vs = (f"{abs(100 * g['gamma_change']):.1f} % {word} than the vertex γ "
                  f"{g['vertex_gamma']:.4g}")
        prob = "–" if g["probability"] is None else f"{100 * g['probability']:.2f} %"
        out.append(f"- p = {g['p']}, {g['method']} ε = {g['eps']:g}: γ = {g['gamma']:.4g} "
                   f"({vs}); measured probability {prob}.")
    out += _eps_pairs(f["risk"])
    lower = [g for g in f["risk"] if (g.get("gamma_change") or 0) < 0]
    if not lower:
        out.insert(0, "Accepting risk bought **no** lower γ than the worst-case design wherever "
                      "both were computed.")
    else:
        best = min(lower, key=lambda g: g["gamma_change"])
        outside = [g for g in lower if (g.get("radius_norm") or 0) > RADIUS * (1 + 1e-6)]
        note = ""
        if outside:
            norms = ", ".join(f"{g['radius_norm']:,.0f}" for g in outside)
            note = (f" Caveat: {len(outside)} of these {len(lower)} lower-γ designs lie outside "
                    f"the SDPs' feasibility radius (‖(svec R, svec S, γ)‖ = {norms} > "
                    f"{RADIUS:,.0f}): the randomized methods search a ball around the nominal "
                    "point, not that radius, so part of the gap is the radius, not the risk.")
        out.insert(0, f"Accepting risk bought up to {abs(100 * best['gamma_change']):.1f} % "
                      f"lower γ than the vertex design (p = {best['p']}, {best['method']} at "
                      f"ε = {best['eps']:g}, measured probability "
                      f"{100 * (best['probability'] or 0):.2f} %).{note}")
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
    lines += ["", "Errors of the flight-path angle against the ideal model's, over the samples "
              "that did not depart (units of f16.metrics)."]
    return [*lines, "", f"![doublets]({d['figure']})", ""]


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
    lines = [
        "# Many uncertain coefficients: randomized vs deterministic robust design",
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
        *_table(report),
        "",
        "‖x‖ = ‖(svec R, svec S, γ)‖ of the design: the SDPs bound it by the paper's "
        "feasibility radius 10⁴; the randomized methods search a ball of radius "
        f"{cfg['radius']:g} around the nominal point (‖x‖ ≈ 10⁴) and may leave that bound.",
        "",
        "Coverage: `exact` — the SDP certifies every Δ of the box; `sampled only` — only the "
        "points tried (randomized methods, scenario SDPs, and vertex/grid SDPs once non-affine "
        "terms are evaluated at the points).",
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
