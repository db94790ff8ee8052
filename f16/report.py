"""Rendering of the reproduction report (``report.md``) from the ``report.json`` data."""

from __future__ import annotations

import math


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


def render_markdown(report: dict) -> str:
    """The human-readable report: the paper's section IV numbers beside this run's."""
    paper, ell = report["paper"], report["ellipsoid"]
    prob, cl = report["probability"], report.get("controllers") or {}
    cfg = report["config"]
    lines = [
        "# F-16 probabilistic robust LPV control: reproduction report",
        "",
        f"Seed {report['seed']}{' (quick run: smaller samples)' if cfg['quick'] else ''}. "
        "Every number below was computed by this run; the paper's are beside them.",
        "",
        "## Section IV, number by number",
        "",
        "| quantity | paper | this run |",
        "|---|---|---|",
        f"| nominal γ* (radius 10⁴) | {paper['gamma_nominal']} | {report['gamma_nominal']:.4f} |",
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
    steps = report.get("bisection") or []
    if steps:
        lines += [
            "",
            f"The ellipsoid found **no solution at the design γ = {report['gamma_design']:.4f}**; "
            "the job bisected upward for the smallest γ at which it stops feasible:",
            "",
            "| γ tried | ellipsoid status | seconds |",
            "|---|---|---|",
            *[f"| {s['value']:.6g} | {s['status']} | {s['seconds']:.2f} |" for s in steps],
        ]
    en = report.get("ellipsoid_normal") or {}
    if en:
        lines += [
            "",
            f"Normal case (Cmq factor ~ N(0, {cfg['normal_std']:.3g}²) truncated to [−1, 1], in "
            f"design and test): the ellipsoid stopped **{en['status']}** after "
            f"{en['iterations']:,} iterations and {en['updates']:,} updates.",
        ]
    vb = report.get("vertex_baseline") or {}
    if vb:
        lines += [
            "",
            "## Deterministic baseline: the vertex SDP",
            "",
            "Cmq enters A affinely and nothing else depends on Δ, so imposing (13)–(15) at Δ = ±1 "
            "at every grid point is exact: it certifies every Δ in the box at once.",
            "",
            "| | γ | status | wall time [s] |",
            "|---|---|---|---|",
            f"| nominal SDP (Δ = 0), min γ | {report['gamma_nominal']:.4f} | "
            f"{report['nominal']['status']} | {_num(report['timings'].get('nominal'), '.3g')} |",
            f"| vertex SDP, min γ | {_num(vb.get('gamma_min'))} | {vb.get('gamma_min_status')} | "
            f"{_num(vb.get('gamma_min_seconds'), '.3g')} |",
            f"| vertex SDP, feasibility at the design γ | {report['gamma_design']:.4f} | "
            f"{vb.get('status')} | {_num(vb.get('seconds'), '.3g')} |",
            f"| ellipsoid (Algorithm 1) at the design γ | {report['gamma_used']:.4f} | "
            f"{ell['status']} | {_num(ell.get('elapsed'), '.3g')} |",
            "",
            f"P(13–15) of the vertex solution: {_pct(prob.get('vertex'))}.",
        ]
        if vb.get("gamma_min") is not None:
            gap = 100 * (vb["gamma_min"] / report["gamma_nominal"] - 1)
            lines.append(f"The vertex design's minimum γ is {gap:.1f} % above the nominal γ*.")
    if cl:
        lines += [
            "",
            "## Controllers (16)–(18)",
            "",
            "| controller | γ in (16)–(18) | largest pole [rad/s] | P(20) | worst frozen-Δ "
            "‖T‖∞ | Δ-grid points with ‖T‖∞ < γ |",
            "|---|---|---|---|---|---|",
        ]
        for name, c in cl.items():
            lines.append(f"| {name} | {c['gamma']:.4f} | {c['pole_max']:.3e} | "
                         f"{_pct(c['probability'])} | {_num(c.get('worst_hinf_norm'))} | "
                         f"{100 * c.get('fraction_below_gamma', float('nan')):.0f} % |")
        lines += [
            "",
            "(20) is checked with the single P built from (R, S); it is sufficient, not "
            "necessary, for ‖T‖∞ < γ. The frozen-Δ H∞ norms (each closed loop at Δ on a uniform "
            "grid of [−1, 1], at every grid point, computed independently) show what the "
            "controllers achieve.",
        ]
    sim = report.get("simulation")
    if sim:
        lines += ["", "## Nonlinear doublet campaign", "", *_simulation_lines(sim)]
    lines += ["", "## Timings", "", "| stage | seconds |", "|---|---|"]
    reused = set(report.get("reused_stages") or [])
    lines += [f"| {k}{' (reused by --resume)' if k in reused else ''} | {v:.2f} |"
              for k, v in report["timings"].items()]
    notes = report.get("notes") or []
    if notes:
        lines += ["", "## Why the numbers differ from the paper, and how conditioning was handled",
                  ""] + [f"- {n}" for n in notes]
    figs = report.get("figures") or {}
    if figs:
        lines += ["", "## Figures", ""] + [f"![{k}]({v})" for k, v in figs.items()]
    return "\n".join(lines) + "\n"


_SIM_METRICS = (
    ("overshoot", "overshoot [%]", ".1f"),
    ("settling_time", "settling time [s]", ".2f"),
    ("rms_error", "RMS error vs ideal [deg]", ".3f"),
    ("max_error", "max error vs ideal [deg]", ".3f"),
    ("elevator_peak", "peak elevator [deg]", ".2f"),
    ("throttle_peak", "peak throttle [-]", ".3f"),
)


def _simulation_lines(sim: dict) -> list[str]:
    names = [k for k, v in sim.items() if isinstance(v, dict) and "median" in v]
    d = sim.get("doublet", {})
    lines = [
        f"{sim.get('n_samples')} uniform Cmq samples, the same for every controller; "
        f"γ doublet of ±{d.get('amplitude_deg')}° from t = {d.get('start')} s "
        f"({d.get('width')} s each way), {d.get('duration')} s in all, from the trim at "
        "(180 ft/s, 30°). Median [95th percentile] over the samples that did not depart.",
        "",
        "| metric | " + " | ".join(names) + " |",
        "|---|" + "---|" * len(names),
    ]
    for key, label, fmt in _SIM_METRICS:
        cells = [f"{format(sim[n]['median'][key], fmt)} [{format(sim[n]['p95'][key], fmt)}]"
                 for n in names]
        lines.append(f"| {label} | " + " | ".join(cells) + " |")
    for key, label in (("n_departed", "departed samples"), ("n_unsettled", "unsettled samples"),
                       ("n_clipped", "samples outside the grid hull at some time")):
        lines.append(f"| {label} | " + " | ".join(str(sim[n].get(key)) for n in names) + " |")
    ideal = sim[names[0]]
    lines += ["", f"Ideal response: overshoot {ideal['ideal_overshoot']:.1f} %, settling time "
              f"{ideal['ideal_settling_time']:.2f} s."]
    return lines
