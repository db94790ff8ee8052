"""The reproduction report: its notes (`compose_notes`) and ``report.md``
(`render_markdown`), both from the ``report.json`` data alone.

Every number in them is read from that data (computed by the run) or is one of the paper's,
quoted beside it; a sentence whose number is missing is left out rather than filled in.
"""

from __future__ import annotations

import math

from .p20 import render_markdown as render_p20


def _sci(log10: float | None) -> str:
    if log10 is None:
        return "–"
    e = math.floor(log10)
    return f"{10 ** (log10 - e):.4f}e{e:+d}"


def _pct(p: dict | None) -> str:
    if not p:
        return "–"
    return f"{100 * p['p']:.2f} % [{100 * p['low']:.2f}, {100 * p['high']:.2f}] (n = {p['n']})"


def _num(v, fmt: str = ".4g") -> str:
    return "–" if v is None else format(v, fmt)


def _power_of_ten(v: float | None) -> str | None:
    """``10⁴`` for 1e4; other numbers as ``format(v, 'g')``."""
    if v is None:
        return None
    e = math.log10(v) if v > 0 else 0.5
    if e == int(e):
        return "10" + str(int(e)).translate(str.maketrans("-0123456789", "⁻⁰¹²³⁴⁵⁶⁷⁸⁹"))
    return format(v, "g")


def _join(parts: list[str]) -> str:
    return parts[0] if len(parts) == 1 else ", ".join(parts[:-1]) + " and " + parts[-1]


# --------------------------------------------------------------------------- notes
def compose_notes(r: dict) -> list[str]:
    """The account of why this run's numbers differ from the paper's, from the report data.

    Parameters
    ----------
    r : dict
        The report dictionary of `f16.paper.pipeline.run_stages`.

    Returns
    -------
    list of str
        One paragraph per note (Markdown).
    """
    notes = [*_ellipsoid_notes(r), _weights_note(r), _trim_note(r["model"]), _cmq_note(r)]
    notes += [n for n in (_probability_note(r), _vertex_note(r), _lmi20_note(r),
                          _doublet_note(r), _conditioning_note(r)) if n]
    return notes


def _ellipsoid_notes(r: dict) -> list[str]:
    status = r["ellipsoid"]["status"]
    if status == "feasible":
        return []
    searched = ", also not in the upward γ search" if r.get("bisection") else ""
    return [f"Algorithm 1 found no probabilistic solution (status {status}){searched}: every "
            "'robust' row below uses its last centre, which is not a probabilistic solution."]


def _weights_note(r: dict) -> str:
    factor = r["config"]["gamma_factor"]
    paper = r["paper"]["gamma_design"] / r["paper"]["gamma_nominal"]
    ratio = ("the paper's ratio 60/48.47" if math.isclose(factor, paper, rel_tol=1e-12)
             else f"{factor:.4g} (the paper's ratio is 60/48.47 = {paper:.4f})")
    return (
        "The weights of the paper's reference [21] (the model-following interconnection) are "
        "not available; the weights here are designed and justified in "
        "`f16/control/interconnection.py`. γ is the weighted closed-loop gain, so its absolute "
        "value "
        f"depends on the weights: γ* = {r['gamma_nominal']:.4g} here against "
        f"{r['paper']['gamma_nominal']} in the paper. The design γ is γ* times {ratio}."
    )


def _span(values: list[float], fmt: str, sep: str = "–") -> str:
    low, high = format(min(values), fmt), format(max(values), fmt)
    return low if low == high else f"{low}{sep}{high}"


def _trim_note(m: dict) -> str:
    pts, dry = m["points"], m["throttle_dry"]
    descents = [p for p in pts if p["gamma_deg"] < 0.0]
    level = [p for p in pts if p["gamma_deg"] >= 0.0]
    text = ("Trim definition: steady straight flight (q = 0) at the chosen (V, α) with the "
            f"altitude as an unknown, x_cg = {m['xcg']}: level flight where it needs at most "
            f"{dry:.2f} throttle")
    if level:
        text += f" ({len(level)} points, throttle {_span([p['throttle'] for p in level], '.3f')})"
    if descents:
        angles = _span([p["gamma_deg"] for p in descents], ".1f", "° to ")
        text += (f", else the steady descent at throttle "
                 f"{_span([p['throttle'] for p in descents], '.3f')} ({len(descents)} points, "
                 f"flight-path angles {angles}°)")
    text += "; the paper does not state its trim conditions."
    eng = m.get("engine") or []
    if len(eng) == 2:
        low, high = eng
        text += (
            " The engine model's linearised throttle → power-rate gain is "
            f"{high['gain'] / low['gain']:.0f} times larger at full throttle "
            f"({high['throttle']:.2f}, afterburner) than at the grid's largest throttle, "
            f"{low['throttle']:.3f}, and its power lag {high['lag_rate'] / low['lag_rate']:.0f} "
            "times faster (`f16/aircraft/lpv_model.py` gives the reasons for keeping the grid out "
            "of afterburner)."
        )
    alphas = [p["alpha_deg"] for p in pts]
    text += f" The grid spans α = {_span(alphas, 'g')}°"
    low_alpha = m.get("lower_alpha")
    if low_alpha:
        where = (f"needs h = {low_alpha['h']:.0f} ft" if low_alpha["trims"]
                 else "has no trim with h ≥ 0 (f16.trim)")
        text += (f"; level flight at α = {low_alpha['alpha_deg']:g}° and "
                 f"V = {low_alpha['V']:g} ft/s, the grid's highest airspeed, {where}")
    return text + "."


def _cmq_note(r: dict) -> str:
    m = r["model"]
    a33 = [p["a33_cmq_percent"] for p in m["points"]]
    entries = m.get("cmq_entries_of_A") or []
    if entries == [[3, 3]]:
        where = "only the entry (3,3) of A_f, as the paper observed"
    else:
        where = (_join([f"({i},{j})" for i, j in entries]) if entries else "no entry") + (
            " of A_f (the paper: only (3,3))")
    uncertain = m.get("uncertain_plant_matrices") or []
    return (
        f"With x_cg = {m['xcg']} the ±100 % Cmq variation moves A(3,3) by "
        f"{_span(a33, '.0f')} % over the grid (paper: ±80 %). In this model's linearisation "
        f"Cmq changes {where}; of the weighted plant only "
        f"{_join(uncertain) if uncertain else 'no matrix'} depends on Δ."
    )


def _probability_note(r: dict) -> str | None:
    prob = r["probability"]
    if "nominal" not in prob or "robust" not in prob:
        return None
    return (
        f"The nominal (R, S) satisfies the robust LMIs for {100 * prob['nominal']['p']:.1f} % of "
        f"the uniform Cmq samples (paper {100 * r['paper']['p_nominal']:.2f} %), the "
        f"randomized design's (R, S) for {100 * prob['robust']['p']:.2f} % "
        f"(paper {100 * r['paper']['p_robust']:.2f} %)."
    )


def _vertex_note(r: dict) -> str | None:
    vb, prob = r.get("vertex_baseline") or {}, r["probability"]
    if not vb:
        return None
    uncertain = (r["model"].get("uncertain_plant_matrices") or [])
    text = ("The vertex SDP imposes (13)–(15) at Δ = ±1 at every grid point. "
            + ("Δ enters only A, affinely, so this certifies every Δ in [−1, 1]. "
               if uncertain == ["A"] else ""))
    text += (f"At γ = {vb['gamma']:.4f} it ended {vb['status']} in {vb['seconds']:.2f} s "
             f"(the ellipsoid run: {r['ellipsoid']['elapsed']:.2f} s"
             f"{_compile_note(r, 'ellipsoid')})")
    if "vertex" in prob:
        text += (f"; its solution satisfies the LMIs on {100 * prob['vertex']['p']:.2f} % of "
                 "the samples")
    if vb.get("gamma_min") is not None:
        gap = 100 * (vb["gamma_min"] / r["gamma_nominal"] - 1)
        text += f"; its minimum γ, {vb['gamma_min']:.4g}, is {gap:.1f} % above γ*"
    return text + "."


def _lmi20_note(r: dict) -> str | None:
    ctrl = r.get("controllers") or {}
    rob = ctrl.get("robust")
    if not rob:
        return None
    grid = rob.get("n_delta_grid")
    text = (
        f"P(20) for the robust controller is {100 * rob['probability']['p']:.1f} % (paper "
        f"{100 * r['paper']['p_closed_loop']:.2f} %). (20) is tested with the single Lyapunov "
        "matrix P built from (R, S) and the controller built from the nominal plant, so it is "
        "only sufficient for ‖T‖∞ < γ: the frozen-Δ closed loops of the robust controller have "
        f"‖T‖∞ ≤ {rob['worst_hinf_norm']:.4g}, below γ = {rob['gamma']:.4g} at "
        f"{100 * rob['fraction_below_gamma']:.0f} % of the Δ grid"
        + (f" ({grid} values)" if grid else "")
    )
    if "vertex" in ctrl:
        text += (f"; the vertex design's (R, S) passes (20) on "
                 f"{100 * ctrl['vertex']['probability']['p']:.1f} % of the samples")
    return text + "."


def _doublet_note(r: dict) -> str | None:
    sim = (r.get("simulation") or {}).get("controllers") or {}
    if not sim:
        return None
    parts = []
    for name, s in sim.items():
        rms, over = s["median"].get("rms_error"), s["median"].get("overshoot")
        if rms is not None and over is not None:
            parts.append(f"{name}: {rms:.2f}°, {over:.1f} %")
    if not parts:
        return None
    frozen = r["simulation"].get("frozen_controller")
    return ("Nonlinear doublet (Figure 2), median RMS error to the ideal response and median "
            "overshoot: " + "; ".join(parts) + "."
            + (f" The '{frozen}' controller uses the robust controller's design-point gains "
               "everywhere (no scheduling)." if frozen in sim else ""))


def _conditioning_note(r: dict) -> str | None:
    cond, ctrl = r.get("conditioning"), r.get("controllers") or {}
    if not cond:
        return None
    nom, ver = cond["nominal_solver_options"], cond["vertex_solver_options"]
    vb = r.get("vertex_baseline") or {}
    radius = r["config"].get("nominal_radius")
    ratios = {name: norm / radius for name, norm in (
        ("nominal", r["nominal"].get("norm")), ("vertex", vb.get("gamma_min_norm")))
        if norm is not None and radius}
    shown = _join([f"{v:.6f} ({k})" for k, v in ratios.items()]) if ratios else ""
    verb = "lie on the radius bound:" if ratios and min(ratios.values()) > 0.999 else "have"
    text = (
        "Conditioning: the nominal and vertex SDPs are solved by Clarabel in balanced state "
        f"coordinates with a strictness margin of {cond['nominal_margin']:g}; the nominal one "
        f"with tolerances tol_gap_abs = {nom['tol_gap_abs']:g}, tol_gap_rel = "
        f"{nom['tol_gap_rel']:g}, tol_feas = {nom['tol_feas']:g} (status "
        f"{r['nominal']['status']}), the vertex minimum γ with tol_gap_rel = "
        f"{ver['tol_gap_rel']:g} (status {vb.get('gamma_min_status', '–')}; "
        "`VERTEX_SOLVER_OPTIONS` in `f16/control/settings.py` records why)."
        + (f" The minimum-γ solutions {verb} ‖(svec R, svec S, γ)‖ / radius = {shown}."
           if ratios else "")
    )
    if ctrl:
        poles = max(c["pole_max"] for c in ctrl.values())
        sig = [f"{c['coupling_sigma_min']:.1e} ({name})" for name, c in ctrl.items()
               if c.get("coupling_sigma_min") is not None]
        text += (f" The controllers (16)–(18) have poles up to {poles:.1e} rad/s"
                 + (f"; σ_min(I − RS) = {_join(sig)}" if sig else "")
                 + ". The nonlinear simulation integrates the controller states with an "
                   "L-stable implicit–explicit Runge–Kutta scheme (`f16/sim/simulate.py`).")
    return text


# --------------------------------------------------------------------------- markdown
def render_markdown(report: dict) -> str:
    """The human-readable report: the paper's section IV numbers beside this run's."""
    lines = _header_lines(report) + _other_cases_lines(report) + _bisection_lines(report)
    lines += _normal_case_lines(report) + _vertex_lines(report) + _controller_lines(report)
    sim = report.get("simulation")
    if sim and sim.get("controllers"):
        lines += ["", "## Nonlinear doublet campaign", "", *_simulation_lines(sim)]
    if report.get("p20"):
        lines += ["", *render_p20(report["p20"]).rstrip("\n").split("\n")]
    if report.get("rate_bounded"):
        lines += _rate_bounded_lines(report)
    lines += _stage_lines(report)
    notes = report.get("notes") or []
    if notes:
        lines += ["", "## Why the numbers differ from the paper, and how conditioning was handled",
                  ""] + [f"- {n}" for n in notes]
    figs = report.get("figures") or {}
    if figs:
        lines += ["", "## Figures", ""] + [f"![{k}]({v})" for k, v in figs.items()]
    return "\n".join(lines) + "\n"


def _no_radius_line(report: dict) -> list[str]:
    """The table row of γ* without the radius (absent when the run had none)."""
    free, nom = report.get("gamma_nominal_no_radius"), report.get("nominal", {})
    if report["config"].get("nominal_radius") is None:
        return []
    shown = "–" if free is None else (
        f"{free:.4f} (‖(svec R, svec S, γ)‖ = {nom.get('norm_no_radius') or float('nan'):.3g})")
    return [f"| nominal γ* without a radius (for context) | – | {shown} |"]


def _header_lines(report: dict) -> list[str]:
    paper, ell = report["paper"], report["ellipsoid"]
    prob, cl = report["probability"], report.get("controllers") or {}
    cfg = report["config"]
    radius = _power_of_ten(cfg.get("nominal_radius"))
    return [
        "# F-16 probabilistic robust LPV control: reproduction report",
        "",
        f"Seed {report['seed']}{' (quick run: smaller samples)' if cfg['quick'] else ''}. "
        "Every number below was computed by this run; the paper's are beside them.",
        "",
        "## Section IV, number by number",
        "",
        "| quantity | paper | this run |",
        "|---|---|---|",
        f"| nominal γ*{f' (radius {radius})' if radius else ''} | {paper['gamma_nominal']} | "
        f"{report['gamma_nominal']:.4f} |",
        *_no_radius_line(report),
        f"| design γ | {paper['gamma_design']} | {report['gamma_design']:.4f} "
        f"({cfg['gamma_factor']:.4f} γ*) |",
        f"| γ used by the ellipsoid | {paper['gamma_design']} | {report['gamma_used']:.4f} |",
        f"| n (decision variables) | {paper['n']} | {report['n']} |",
        f"| vol E(0) | {paper['volume_initial']:.4e} | {_sci(ell['log10_volume_initial'])} |",
        f"| μ | {paper['mu']} | {cfg['mu']} |",
        f"| l̄ (5) | {paper['max_updates']:,} | {ell['max_updates']:,} |",
        f"| status | feasible | {ell['status']} |",
        f"| iterations | {paper['iterations']:,} | {ell['iterations']:,} |",
        f"| updates | {paper['updates']:,} | {ell['updates']:,} |",
        f"| κ(l) at the stop (10) | – | {ell['kappa']} |",
        f"| vol E at the stop | {paper['volume_final']:.4e} | {_sci(ell['log10_volume_final'])} |",
        f"| P(13–15) nominal solution, uniform | {100 * paper['p_nominal']:.2f} % | "
        f"{_pct(prob['nominal'])} |",
        f"| P(13–15) robust solution, uniform | {100 * paper['p_robust']:.2f} % | "
        f"{_pct(prob['robust'])} |",
        f"| P(13–15) robust, normal design and test | {100 * paper['p_robust_normal']:.2f} % | "
        f"{_pct(prob['robust_normal'])} |",
        f"| P(20) robust controller, uniform | {100 * paper['p_closed_loop']:.2f} % | "
        f"{_pct((cl.get('robust') or {}).get('probability'))} |",
    ]


def _other_cases_lines(report: dict) -> list[str]:
    prob, cl = report["probability"], report.get("controllers") or {}
    lines = [
        "",
        "## Other cases measured",
        "",
        "| case | probability [95 % Clopper–Pearson] |",
        "|---|---|",
        f"| nominal solution, normal Δ | {_pct(prob.get('nominal_normal'))} |",
        f"| robust (uniform design), normal Δ | "
        f"{_pct(prob.get('robust_uniform_design_normal_test'))} |",
        f"| robust (normal design), uniform Δ | "
        f"{_pct(prob.get('robust_normal_design_uniform_test'))} |",
    ]
    for name, c in cl.items():
        if name != "robust":
            lines.append(f"| P(20), {name} controller, uniform Δ | {_pct(c['probability'])} |")
    return lines


def _bisection_lines(report: dict) -> list[str]:
    steps = report.get("bisection") or []
    if not steps:
        return []
    return [
        "",
        f"The ellipsoid found **no solution at the design γ = {report['gamma_design']:.4f}**; "
        "the job bisected upward for the smallest γ at which it stops feasible:",
        "",
        "| γ tried | ellipsoid status | seconds |",
        "|---|---|---|",
        *[f"| {s['value']:.6g} | {s['status']} | {s['seconds']:.2f} |" for s in steps],
    ]


def _normal_case_lines(report: dict) -> list[str]:
    en = report.get("ellipsoid_normal") or {}
    if not en:
        return []
    std = report["config"]["normal_std"]
    return [
        "",
        f"Normal case (Cmq factor ~ N(0, {std:.3g}²) truncated to [−1, 1], in design and "
        f"test): the ellipsoid stopped **{en['status']}** after {en['iterations']:,} "
        f"iterations and {en['updates']:,} updates.",
    ]


def _vertex_lines(report: dict) -> list[str]:
    vb = report.get("vertex_baseline") or {}
    if not vb:
        return []
    ell, prob = report["ellipsoid"], report["probability"]
    uncertain = report.get("model", {}).get("uncertain_plant_matrices") or []
    lines = ["", "## Deterministic baseline: the vertex SDP", ""]
    if uncertain == ["A"]:
        lines += ["Δ enters only A of the weighted plant, affinely, so imposing (13)–(15) at "
                  "Δ = ±1 at every grid point is exact: it certifies every Δ in the box at once.",
                  ""]
    lines += [
        "| | γ | status | wall time [s] |",
        "|---|---|---|---|",
        f"| nominal SDP (Δ = 0), min γ | {report['gamma_nominal']:.4f} | "
        f"{report['nominal']['status']} | "
        f"{_num((report.get('stages') or {}).get('nominal', {}).get('seconds'), '.3g')} |",
        f"| vertex SDP, min γ | {_num(vb.get('gamma_min'))} | {vb.get('gamma_min_status')} | "
        f"{_num(vb.get('gamma_min_seconds'), '.3g')} |",
        f"| vertex SDP, feasibility at the γ used | {vb['gamma']:.4f} | "
        f"{vb.get('status')} | {_num(vb.get('seconds'), '.3g')} |",
        f"| ellipsoid (Algorithm 1) at the γ used | {report['gamma_used']:.4f} | "
        f"{ell['status']} | {_num(ell.get('elapsed'), '.3g')}"
        f"{_compile_note(report, 'ellipsoid')} |",
        "",
        f"P(13–15) of the vertex solution: {_pct(prob.get('vertex'))}.",
    ]
    if vb.get("gamma_min") is not None:
        gap = 100 * (vb["gamma_min"] / report["gamma_nominal"] - 1)
        lines.append(f"The vertex design's minimum γ is {gap:.1f} % above the nominal γ*.")
    return lines


def _controller_lines(report: dict) -> list[str]:
    cl = report.get("controllers") or {}
    if not cl:
        return []
    lines = [
        "",
        "## Controllers (16)–(18)",
        "",
        "| controller | γ in (16)–(18) | largest pole [rad/s] | σ_min(I − RS) | P(20) | "
        "worst frozen-Δ ‖T‖∞ | Δ-grid points with ‖T‖∞ < γ |",
        "|---|---|---|---|---|---|---|",
    ]
    for name, c in cl.items():
        lines.append(f"| {name} | {c['gamma']:.4f} | {c['pole_max']:.3e} | "
                     f"{_num(c.get('coupling_sigma_min'), '.2e')} | {_pct(c['probability'])} | "
                     f"{_num(c.get('worst_hinf_norm'))} | "
                     f"{_num(100 * c['fraction_below_gamma'], '.0f')} % |")
    return [
        *lines,
        "",
        "(20) is checked with the single P built from (R, S); it is sufficient, not "
        "necessary, for ‖T‖∞ < γ. The frozen-Δ H∞ norms (each closed loop at Δ on a uniform "
        f"grid of {_num(next(iter(cl.values())).get('n_delta_grid'), 'd')} values in [−1, 1], "
        "at every grid point, computed independently of the LMIs) show what the controllers "
        "achieve.",
    ]


def _one_off(stage: dict) -> str:
    """``"1.2 s compile, 3.0 s waiting for the background compile"``: the one-off JIT
    seconds inside a stage's time (empty where there are none)."""
    jit = stage.get("compile_seconds") or 0.0
    wait = stage.get("compile_wait_seconds") or 0.0
    parts = ([f"{jit:.1f} s compile"] if jit >= 0.05 else []) + (
        [f"{wait:.1f} s waiting for the background compile"] if wait >= 0.05 else [])
    return ", ".join(parts)


def _compile_note(report: dict, stage: str) -> str:
    """``", including a one-off 7.0 s numba compile ..."`` where the stage's time includes
    one (its own, or its wait for the background compile)."""
    one_off = _one_off((report.get("stages") or {}).get(stage) or {})
    if not one_off:
        return ""
    return (f", including a one-off {one_off} of the numba kernels, which later runs load "
            "from numba's disk cache")


def _stage_lines(report: dict) -> list[str]:
    stages = report.get("stages") or {}
    timings = report.get("timings") or {}
    lines = ["", "## Stages", "",
             "| stage | seconds | stored | reused by --resume | solver status | warnings |",
             "|---|---|---|---|---|---|"]
    for name, s in stages.items():
        n = sum(w["count"] for w in s["warnings"])
        one_off = _one_off(s)
        sec = f"{s['seconds']:.2f}" + (f" (incl. {one_off})" if one_off else "")
        lines.append(f"| {name} | {sec} | {'yes' if s['stored'] else 'no'} | "
                     f"{'yes' if s['reused'] else 'no'} | {s['status'] or '–'} | {n} |")
    if "total" in timings:
        lines.append(f"| total (this run's wall time) | {timings['total']:.2f} | | | | |")
    reused = [n for n, s in stages.items() if s["reused"]]
    if any(_one_off(s) for s in stages.values()):
        lines += ["", "\"incl. … compile\": a one-off numba JIT compile inside the stage's time "
                  "(in this process, or in the background process the stage waited for; the "
                  "next run loads the kernels from numba's disk cache)."]
    lines += ["", ("Reused from an earlier run (their seconds are that run's): "
                   + ", ".join(reused) + ".") if reused else "No stage was reused."]
    caught = [(name, w) for name, s in stages.items() for w in s["warnings"]]
    if caught:
        lines += ["", "Warnings raised inside the stages (recorded, not printed):", ""]
        lines += [f"- {name}: {w['category']} × {w['count']}: {w['message']}"
                  for name, w in caught]
    return lines


_SIM_METRICS = (
    ("overshoot", "overshoot [%]", ".1f"),
    ("rms_error", "RMS error vs ideal [deg]", ".3f"),
    ("max_error", "max error vs ideal [deg]", ".3f"),
    ("elevator_peak", "peak elevator [deg]", ".2f"),
    ("throttle_peak", "peak throttle [-]", ".3f"),
)


def _median_cell(s: dict, key: str, fmt: str) -> str:
    med, p95 = s["median"].get(key), s["p95"].get(key)
    if med is None:
        return "no value"
    return f"{format(med, fmt)} [{format(p95, fmt)}]"


def _settling_cell(step: dict) -> str:
    count = f"{step['n_settled']}/{step['n_samples']} settled"
    if step["median"] is None:
        return f"not settled ({count})"
    return f"{step['median']:.2f} [{step['p95']:.2f}] ({count})"


def _band(ctrl: dict) -> str:
    bands = {c.get("band") for c in ctrl.values()}
    return f"{100 * bands.pop():g} %" if len(bands) == 1 and None not in bands else "the band"


def _band_reason(ctrl: dict) -> str:
    bands = {c.get("band") for c in ctrl.values()}
    if len(bands) != 1 or None in bands or bands.pop() <= 0.05:
        return ""
    return (" Why not 5 %: the ideal model itself needs about 4.5 s of each 5-s half to enter "
            "5 %, and no controller does every step within its half at 107 kt and 30° α, so a "
            "5 % column would read \"not settled\" for every design; the wider band separates "
            "the controllers that track the doublet from those that lag it.")


def _simulation_lines(sim: dict) -> list[str]:
    ctrl = sim["controllers"]
    names = list(ctrl)
    d = sim.get("doublet", {})
    point = sim.get("design_point")
    where = f" from the trim at ({point[0]:g} ft/s, {point[1]:g}°)" if point else ""
    lines = [
        f"{sim.get('n_samples')} uniform Cmq samples, the same for every controller; "
        f"γ doublet of ±{d.get('amplitude_deg')}° from t = {d.get('start')} s "
        f"({d.get('width')} s each way), {d.get('duration')} s in all{where}. "
        "Median [95th percentile] over the samples that did not depart. Settling: the time "
        f"after each step from which γ stays within {_band(ctrl)} of the step around the new "
        "command until the next step (the last step: until the end of the run), over the "
        "samples that settled." + _band_reason(ctrl),
        "",
        "| metric | " + " | ".join(names) + " |",
        "|---|" + "---|" * len(names),
    ]
    for key, label, fmt in _SIM_METRICS:
        lines.append(f"| {label} | " + " | ".join(_median_cell(ctrl[n], key, fmt)
                                                    for n in names) + " |")
    for k, step in enumerate(ctrl[names[0]]["steps"]):
        label = (f"settling [s], step at {step['time']:g} s "
                 f"({step['level_from']:+g}° → {step['level_to']:+g}°)")
        lines.append(f"| {label} | " + " | ".join(_settling_cell(ctrl[n]["steps"][k])
                                                    for n in names) + " |")
    for key, label in (("n_departed", "departed samples"),
                       ("n_unsettled", "samples with a step not settled"),
                       ("n_clipped", "samples outside the grid hull at some time")):
        lines.append(f"| {label} | " + " | ".join(str(ctrl[n].get(key)) for n in names) + " |")
    ideal = ctrl[names[0]]
    steps = [_num(s["ideal"], ".2f") for s in ideal["steps"]]
    lines += ["", f"Ideal response: overshoot {ideal['ideal_overshoot']:.1f} %, settling time "
              f"per step {', '.join(steps)} s."]
    return lines


# ------------------------------------------------------- extra: rate-bounded Lyapunov pair
def _sim_cell(summary: dict | None, key: str, fmt: str) -> str:
    return "–" if not summary else _median_cell(summary, key, fmt)


def _rate_bounded_lines(report: dict) -> list[str]:
    """The extra section of ``--rate-bounded``: constant vs rate-bounded Lyapunov pair."""
    rb = report["rate_bounded"]
    seen, bounds = rb["rates_seen"], rb["rate_bounds"]
    lines = [
        "",
        "## Extra: constant vs parameter-dependent (rate-bounded) Lyapunov functions",
        "",
        "Not in the paper (its numbers above are its own). The pair R(ρ) = Σ f_k(ρ) R_k, "
        f"S(ρ) = Σ f_k(ρ) S_k with the basis {{{', '.join(rb['basis'])}}} (V in ft/s, α in "
        f"deg), the LMIs at every grid point and every vertex of the rate box |V̇| ≤ "
        f"{bounds[0][1]:.4g} ft/s², |α̇| ≤ {bounds[1][1]:.4g} deg/s: {rb['rate_margin']:g} × "
        f"the largest |V̇| = {seen['V_dot_max']:.4g} ft/s² and |α̇| = "
        f"{seen['alpha_dot_max']:.4g} deg/s of the {seen['n_completed']} completed samples "
        f"(of {seen['n_samples']}) of the doublet campaign of {rb['rates_source']}.",
    ]
    nom = rb["nominal"]
    tries = nom.get("attempts") or []
    if len(tries) > 1:
        first = tries[0]
        lines += ["", "With the nominal stage's tolerances the rate-bounded nominal SDP ended "
                  f"**{first['status']}** ({first.get('message') or 'no message'}); solved "
                  "again with the relative duality gap "
                  f"{tries[-1]['solver_options'].get('tol_gap_rel'):g} "
                  f"(γ* minimal to within that fraction): **{tries[-1]['status']}**."]
    if rb.get("failed") == "nominal" or rb.get("gamma_design") is None:
        return [*lines, "", f"The nominal SDP with the basis ended **{nom['status']}** "
                f"({nom.get('message') or 'no message'}); nothing further was computed."]
    cl = (report.get("controllers") or {}).get("robust") or {}
    ell, e_rb = report["ellipsoid"], rb.get("ellipsoid") or {}
    sim = (report.get("simulation") or {}).get("controllers", {}).get("robust")
    sim_rb = rb.get("simulation")
    sim_fr = rb.get("simulation_frozen")
    fr = rb.get("frozen") or {}
    rows = [
        ("nominal γ* (radius, margin, tolerances as above)",
         f"{report['gamma_nominal']:.4f} ({report['nominal']['status']})",
         f"{_num(nom.get('gamma'), '.4f')} ({nom['status']})"),
        (_rb_gamma_label(rb), f"{report['gamma_design']:.4f}",
         _num(rb.get("gamma_design"), ".4f")),
        ("n (decision variables)", f"{report['n']}", _num(rb.get("n"), "d")),
        ("ellipsoid status", ell["status"], e_rb.get("status", "–")),
        ("ellipsoid iterations / updates",
         f"{ell['iterations']:,} / {ell['updates']:,}",
         f"{e_rb['iterations']:,} / {e_rb['updates']:,}" if e_rb else "–"),
        ("ellipsoid seconds", _num(ell.get("elapsed"), ".1f"), _num(e_rb.get("elapsed"), ".1f")),
        ("P(13–15), uniform Cmq", _pct(report["probability"].get("robust")),
         _pct(rb.get("p13_15"))),
        ("P(20) with the design's Lyapunov function, uniform Cmq", _pct(cl.get("probability")),
         _pct(rb.get("p20"))),
        ("worst frozen-loop ‖T‖∞, ρ̇ = 0, Δ ∈ {−1, 0, 1}",
         _num(fr.get("constant_worst")), _num(fr.get("worst"))),
        ("largest controller pole [rad/s]", _num(cl.get("pole_max"), ".3e"),
         _num(rb.get("pole_max"), ".3e")),
    ]
    rows += _between_rows(rb.get("between"))
    rows.append(("stage seconds (all designs of the rate-bound iteration)", "–",
                 _num((report.get("timings") or {}).get("rate_bounded"), ".0f")))
    rows = [(*r, "") for r in rows]
    for key, label, fmt in _SIM_METRICS:
        rows.append((f"doublets: {label}", _sim_cell(sim, key, fmt), _sim_cell(sim_rb, key, fmt),
                     _sim_cell(sim_fr, key, fmt)))
    for key, label in (("n_departed", "doublets: departed samples"),
                       ("n_unsettled", "doublets: samples with a step not settled"),
                       ("n_clipped", "doublets: samples outside the grid hull")):
        rows.append((label, *(str((x or {}).get(key, "–")) for x in (sim, sim_rb, sim_fr))))
    lines += ["", "| | constant R, S (the paper) | rate-bounded R(ρ), S(ρ) | the same flown "
              "with ρ̇ = 0 |", "|---|---|---|---|"]
    lines += [f"| {a} | {b} | {c} | {d} |" for a, b, c, d in rows]
    lines += ["", *_rate_bounded_text(report, rb)]
    return lines


def _rb_gamma_label(rb: dict) -> str:
    """The design-γ row's label: which level the rate-bounded design is designed at."""
    level = (rb.get("design_choice") or {}).get("gamma_level", "own")
    return ("design γ (both the constant design's: like for like)" if level == "constant"
            else "design γ (same ratio to each design's γ*)")


def _rb_choice_words(rb: dict) -> str | None:
    """The design's γ level and Algorithm 1's start, and how far the answer is from a
    constant pair (measured)."""
    ch = rb.get("design_choice")
    if not ch:
        return None
    dep, ell = rb.get("rho_dependence") or {}, rb.get("ellipsoid") or {}
    text = (f"The rate-bounded design is designed at {ch['gamma_level_words']} "
            f"(γ = {_num(rb.get('gamma_design'), '.4f')}) and Algorithm 1 starts from "
            f"{ch['start_words']}")
    if ell.get("moved") is not None:
        text += f"; its answer is ‖x − x₀‖ = {ell['moved']:.3g} away from that start"
    if dep:
        text += (f". Over the grid its ρ-dependent part is at most "
                 f"{100 * dep['R_relative_max']:.3g} % of ‖R_1‖ and "
                 f"{100 * dep['S_relative_max']:.3g} % of ‖S_1‖ (‖R(ρ) − R_1‖₂ / ‖R_1‖₂)")
        if ch["start"] != "nominal" and max(dep["R_relative_max"], dep["S_relative_max"]) < 0.01:
            text += (": started from a constant pair, Algorithm 1 returns a pair that is "
                     "close to constant, a rate-bounded design only in that it meets the "
                     "rate-bounded LMIs, not one that uses their freedom")
    return text + "."


def _between_rows(btw: dict | None) -> list[tuple[str, str, str]]:
    """The rate-bounded table's rows at the cell centres (none without that check)."""
    if not btw:
        return []
    rows = [
        (f"between the grid points ({len(btw['points'])} cell centres), ρ̇ = 0, "
         "Δ ∈ {−1, 0, 1}: worst ‖T‖∞", _between_cell(btw["constant"]["worst"]),
         _between_cell(btw["rate_bounded"]["worst"])),
        ("between the grid points: largest closed-loop pole real part [1/s]",
         _num(btw["constant"]["pole_real_max"], ".3g"),
         _num(btw["rate_bounded"]["pole_real_max"], ".3g")),
    ]
    for key, label in (("rate_bounded_table", "as flown (from the plant table)"),
                       ("rate_bounded_interpolated", "its grid matrices interpolated")):
        if key in btw:
            rows.append((f"between the grid points, {label}: largest pole real part [1/s]",
                         "–", _num(btw[key]["pole_real_max"], ".3g")))
    return rows


def _between_cell(worst) -> str:
    """A worst frozen norm between grid points: None (JSON of inf) means a loop is unstable."""
    return "∞ (unstable)" if worst is None or not math.isfinite(worst) else _num(worst)


def _rate_bounded_text(report: dict, rb: dict) -> list[str]:
    """The section's sentences, from its numbers."""
    out = _rb_design_words(report, rb)
    choice = _rb_choice_words(rb)
    if choice:
        out.append(choice)
    if rb.get("failed"):
        out.append(f"The stage stopped after its {rb['failed']} step (status above); the "
                   "controller was not built.")
        return [" ".join(out)]
    out.append(_rb_p20_words(report, rb))
    if rb.get("table_accuracy"):
        out.append(_rb_table_words(rb))
    if rb.get("between"):
        out.append(_rb_between_words(rb["between"]))
    if rb.get("continuum"):
        out.append(_rb_continuum_words(rb["continuum"]))
    sim_rb = rb.get("simulation") or {}
    doublets = _rb_doublet_words(report, rb, sim_rb)
    if doublets:
        out.append(doublets)
    for words in (_rb_refinement_words(rb), _rb_iteration_words(rb), _rb_why_words(report, rb)):
        if words:
            out.append(words)
    d = rb.get("dropped_rate_term")
    if d is None:
        out.append("Every sample departed with the measured ρ̇: no completed flight to measure "
                   "its rates on.")
        return [" ".join(out)]
    out.append(_rb_rate_words(rb, sim_rb, d))
    return [" ".join(out)]


def _rb_design_words(report: dict, rb: dict) -> list[str]:
    """γ* and Algorithm 1 with the rate-bounded pair, beside the constant one."""
    out = []
    nom, g0 = rb["nominal"], report["gamma_nominal"]
    if nom.get("gamma") is not None and nom.get("verified"):
        change = 100 * (nom["gamma"] / g0 - 1)
        out.append(f"The rate-bounded pair changes the nominal γ* by {change:+.1f} % "
                   f"({g0:.4f} → {nom['gamma']:.4f}) at {rb.get('n', '–')} instead of "
                   f"{report['n']} decision variables.")
    else:
        out.append(f"The rate-bounded nominal SDP ended {nom['status']}: no γ* with the basis "
                   "(this design does not need it: its γ and its start are the constant "
                   "design's).")
    e_rb = rb.get("ellipsoid")
    if e_rb:
        ell = report["ellipsoid"]
        out.append(f"Algorithm 1 stopped {e_rb['status']} after {e_rb['iterations']:,} "
                   f"iterations ({_num(e_rb.get('elapsed'), '.1f')} s) against "
                   f"{ell['iterations']:,} ({_num(ell.get('elapsed'), '.1f')} s) for the "
                   "constant pair.")
    return out


def _rb_p20_words(report: dict, rb: dict) -> str:
    """P(20) with the design's own P(ρ), and the frozen loops at the grid points."""
    fr = rb["frozen"]
    cl = (report.get("controllers") or {}).get("robust") or {}
    p_const = (cl.get("probability") or {}).get("p")
    lam0 = rb.get("p20_at_zero_max_eigenvalue")
    return (
        f"P(20) is tested with the design's own P(ρ) (built from R(ρ), S(ρ) with M constant) "
        f"at {rb['p20_blocks']} blocks (every grid point and rate vertex, Ṗ included, the "
        "controller's A_k(ρ, ρ̇) at the vertex): "
        f"{100 * rb['p20']['p']:.2f} % against the constant design's "
        f"{_num(None if p_const is None else 100 * p_const, '.2f')} %"
        + (f"; the controller's per-point SDPs raised {rb['controller_warnings']} "
           "warning(s) (listed under Stages)" if rb.get("controller_warnings") else "")
        + (f"; at Δ = 0, where the controller's LMIs were solved, (20) "
           f"{'holds in every block' if lam0 < 0 else 'FAILS'} (largest eigenvalue "
           f"{lam0:.3g})" if lam0 is not None else "")
        + ". The frozen loops (ρ̇ = 0) of the "
        f"rate-bounded controller have ‖T‖∞ ≤ {_num(fr['worst'])} over Δ ∈ {{−1, 0, 1}} at "
        f"the grid points, {'within' if fr['all_below_gamma'] else 'NOT within'} its design "
        f"γ = {rb['gamma_design']:.4g}.")


def _rb_table_words(rb: dict) -> str:
    """How the rate-bounded controller is evaluated, and its plant table's error."""
    c, acc = rb.get("controller") or {}, rb["table_accuracy"]
    cells, own = acc["cell_centres"], acc["table_cells"]
    return (
        "The rate-bounded controller is the closed form (16)–(18) at R(ρ), S(ρ) and the "
        "plant at ρ (`f16.parametric_model`), not its grid matrices interpolated; in flight "
        f"it is computed at every stage from a plant table on {c.get('table_points')} points "
        f"(spacing {c.get('table_step')} ft/s, deg; `robustlmi.lpv.FormulaTable`). Against "
        "fresh trims the table's plant is off by at most "
        f"{100 * cells['plant_rel_max']:.3g} % (relative, worst matrix) at the "
        f"{cells['n']} cell centres of its grid and {100 * own['plant_rel_max']:.3g} % at "
        f"{own['n']} centres of its own cells; the controller it gives, by at most "
        f"{cells['controller_rel_max']:.2g} and {own['controller_rel_max']:.2g}.")


def _rb_why_words(report: dict, rb: dict) -> str | None:
    """Where the rate-bounded design's tracking is lost, measured: the design at the trim
    point (its controller there, unscheduled) against the constant one's, then scheduling."""
    ctrls = (report.get("simulation") or {}).get("controllers") or {}
    const = (ctrls.get("robust") or {}).get("median", {}).get("rms_error")
    frozen = next((v["median"]["rms_error"] for k, v in ctrls.items()
                   if k.startswith("robust, frozen at")), None)
    lti = (rb.get("simulation_unscheduled") or {}).get("median", {}).get("rms_error")
    rms = (rb.get("simulation") or {}).get("median", {}).get("rms_error")
    if None in (const, frozen, lti, rms):
        return None
    return (f"Where the tracking goes (median RMS error): each design's controller at the "
            f"trim point, held unscheduled, flies {lti:.3f}° (the rate-bounded pair) and "
            f"{frozen:.3f}° (the constant pair); scheduled, {rms:.3f}° and {const:.3f}°. "
            f"So {lti - frozen:+.3f}° comes from the pair at the trim point, which Algorithm 1 "
            f"chooses for feasibility, not tracking, and {rms - lti - (const - frozen):+.3f}° "
            "more from scheduling it over the flown ρ than scheduling costs the constant "
            f"design; the ratio to the constant design is {rms / const:.2f}."
            + _rb_split_words(rb, const))


def _rb_split_words(rb: dict, const: float) -> str:
    """Which scheduling variable costs the tracking (diagnostic flights, not designs)."""
    split = rb.get("simulation_split") or {}
    v, a = ((split.get(k) or {}).get("median", {}).get("rms_error")
            for k in ("V_only", "alpha_only"))
    if v is None or a is None:
        return ""
    worse = "α" if a > v else "V"
    return (f" Scheduled on V only (α held at the trim's 30°) it flies {v:.3f}° "
            f"({v / const:.2f} × the constant design), on α only (V held at 180 ft/s) "
            f"{a:.3f}°: of the two, scheduling on {worse} costs more (diagnostics, not "
            "designs: away from the held value their frozen loops are not those the LMIs "
            "were imposed on).")


def _rb_refinement_words(rb: dict) -> str | None:
    """The grid refinement where (13)-(15) fail at the weak points."""
    rounds = rb.get("refinement") or []
    if not rounds:
        return None
    steps = "; ".join(
        f"{r['n_points']} points: γ = {r['gamma_design']:.4g}, (13)–(15) fail at "
        f"{r['n_violating']} of {r['n_weak']} weak points (worst eigenvalue {r['worst']:.3g} "
        f"at ({r['worst_point'][0]:.4g} ft/s, {r['worst_point'][1]:.3g}°))"
        for r in rounds)
    return ("The LMIs checked between the grid points (cell centres and edge midpoints, "
            "the F-16 trimmed there, every rate vertex, Cmq factor −1, 0, 1) of the reported "
            f"design's grid, refined where they fail worst: {steps}.")


def _rb_iteration_words(rb: dict) -> str | None:
    """The rate-bound iteration: bounds and results per design, fixed point or not."""
    its = rb.get("rate_iterations") or []
    if not its:
        return None
    steps = "; ".join(
        f"design {i + 1}: |V̇| ≤ {it['rate_bounds'][0][1]:.3g}, |α̇| ≤ "
        f"{it['rate_bounds'][1][1]:.3g}, γ = {it['gamma_design']:.4g}, RMS "
        f"{it['rms_error']:.3f}°, its flights ask for {it['next_bounds'][0][1]:.3g}, "
        f"{it['next_bounds'][1][1]:.3g} (moved {100 * it['change']:.3g} %)"
        for i, it in enumerate(its))
    fixed = its[-1]["change"] <= rb.get("rate_tolerance", 0.10)
    return (f"Rate bounds from the design's own flights ({rb['rate_margin']:g} × their largest "
            f"rates), iterated: {steps}. "
            + ("A fixed point to within 10 %." if fixed else
               "No fixed point within the iterations allowed: the last design's own flights "
               "ask for other bounds than it was designed with."))


_CONTINUUM_CHECKS = (("frozen", "the frozen loop stable with ‖T‖∞ ≤ γ"),
                     ("synthesis_lmis", "(13)–(15) at R(ρ), S(ρ) with the rate terms"),
                     ("closed_loop_lmi", "(20) with P(ρ) and Ṗ"), ("all", "all three"))


def _rb_continuum_words(c: dict) -> str:
    """`robustlmi.lpv.verify_continuum` of the reported design: probabilities with their
    Clopper-Pearson bounds, the worst sample and the weak points."""
    probs = c["probability"]
    parts = "; ".join(
        f"{label} {100 * probs[k]['p']:.1f} % [{100 * probs[k]['low']:.1f}, "
        f"{100 * probs[k]['high']:.1f}]" for k, label in _CONTINUUM_CHECKS if k in probs)
    conf = next(iter(probs.values()))["confidence"] if probs else 0.95
    w, weak = c["worst"], c["weak_points"]
    return (f"Over the continuum (`robustlmi.lpv.verify_continuum`, {c['n']} samples of ρ "
            "over the envelope, ρ̇ over the rate box and Cmq over [−1, 1], the controller at ρ "
            f"in closed form, {c['seconds']:.0f} s): P(holds) {parts} "
            f"({100 * conf:g} % Clopper–Pearson); the worst sample is at "
            f"ρ = ({w['rho'][0]:.4g} ft/s, {w['rho'][1]:.3g}°), ρ̇ = ({w['rate'][0]:.3g}, "
            f"{w['rate'][1]:.3g}); {weak['violating'].get('all', 0)} of {weak['n']} cell "
            "centres and edge midpoints violate a check "
            f"({weak['violating'].get('closed_loop_lmi', 0)} (20), "
            f"{weak['violating'].get('synthesis_lmis', 0)} (13)–(15), "
            f"{weak['violating'].get('frozen', 0)} the frozen loop).")


def _rb_between_words(btw: dict) -> str:
    """The frozen loops between the grid points (the interpolation cells' centres)."""
    c_p, r_p = btw["constant"]["pole_real_max"], btw["rate_bounded"]["pole_real_max"]
    text = (
        f"Between the grid points (the {len(btw['points'])} centres of the interpolation "
        "cells, the F-16 trimmed and linearised there, ρ̇ = 0, Δ ∈ {−1, 0, 1}) the constant "
        f"robust controller's frozen loops are {'stable' if c_p < 0 else 'NOT all stable'} "
        f"(largest pole real part {c_p:.3g} 1/s) and the rate-bounded controller's, "
        f"evaluated at ρ, {'stable' if r_p < 0 else 'NOT all stable'} ({r_p:.3g} 1/s)")
    interp = btw.get("rate_bounded_interpolated")
    if interp:
        text += (f"; its grid matrices interpolated entry by entry instead give "
                 f"{interp['pole_real_max']:.3g} 1/s (the LMIs hold at the grid points only, "
                 "and the interpolated matrices are not the controller of any R(ρ), S(ρ))")
    return text + "."


def _rb_doublet_words(report: dict, rb: dict, sim_rb: dict) -> str | None:
    """The doublet campaign: measured ρ̇, the constant controller, and ρ̇ = 0."""
    sim = (report.get("simulation") or {}).get("controllers", {}).get("robust") or {}
    rms, rms_rb = (x.get("median", {}).get("rms_error") for x in (sim, sim_rb))
    sim_fr = rb.get("simulation_frozen") or {}
    rms_fr = sim_fr.get("median", {}).get("rms_error")
    if rms is None or rms_rb is None:
        return None
    return (f"In the doublet campaign (the same {rb.get('n_sim')} Cmq samples) the "
            "rate-bounded controller is given the measured ρ̇ = (V̇, α̇) at every stage "
            "(`f16.simulate(scheduling_rate=\"measured\")`): median RMS error against "
            f"the ideal response {rms_rb:.3f}° against {rms:.3f}° for the constant "
            f"robust controller, with {sim_rb.get('n_departed')} and "
            f"{sim.get('n_departed')} samples departed"
            + (f"; flown with ρ̇ = 0 (its rate terms dropped, the frozen controller) "
               f"{rms_fr:.3f}° and {sim_fr.get('n_departed')} departed"
               if rms_fr is not None else "") + ".")


def _rb_rate_words(rb: dict, sim_rb: dict, d: dict) -> str:
    """How large the rate term is along the flights, against the rate box."""
    return (
        "Along the completed flights with the measured ρ̇ "
        f"({_num((sim_rb.get('rates') or {}).get('n_completed'), 'd')} samples; ρ̇ from the "
        "recorded V, α) the rate term ‖Σ ρ̇_i rate_A_i(ρ)‖₂ is at most "
        f"{100 * d['ratio_max']:.3g} % of ‖A_k(ρ)‖₂ (95th percentile "
        f"{100 * d['ratio_p95']:.3g} %, median {100 * d['ratio_median']:.3g} %, over "
        f"{d['n_points']:,} time-sample points); those flights' largest "
        f"|V̇| = {d['V_dot_max']:.4g} ft/s², |α̇| = {d['alpha_dot_max']:.4g} deg/s against "
        f"the bounds {rb['rate_bounds'][0][1]:.4g} and {rb['rate_bounds'][1][1]:.4g}"
        + (" (outside the rate box the design assumed, so its time-varying guarantee does "
           "not cover these flights)"
           if d["V_dot_max"] > rb["rate_bounds"][0][1]
           or d["alpha_dot_max"] > rb["rate_bounds"][1][1] else " (inside the rate box)")
        + ".")
