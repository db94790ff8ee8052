"""Figures of ``f16-robust study``: γ vs p, cost vs p, γ vs ε (from the report's rows).

Each function takes the rows (dicts of ``report.json``), draws on ``ax`` (a new figure
without pyplot when None) and returns the figure.
"""

from __future__ import annotations

from collections import defaultdict

from robustlmi import status as st


def _axes(ax):
    if ax is None:
        from matplotlib.figure import Figure

        ax = Figure(figsize=(7, 4.2), layout="constrained").subplots()
    return ax


def _label(row: dict) -> str:
    return row["method"] if row.get("eps") is None else f"{row['method']} ε={row['eps']:g}"


def _series(rows, value: str) -> dict[str, tuple[list, list]]:
    out: dict[str, tuple[list, list]] = defaultdict(lambda: ([], []))
    for r in rows:
        v = r.get(value)
        if r["status"] == st.NOT_RUN or v is None:
            continue
        xs, ys = out[_label(r)]
        xs.append(r["p"])
        ys.append(v)
    return dict(out)


def plot_gamma_vs_p(rows: list[dict], *, ax=None):
    """Minimum γ found by each method against the number p of uncertain coefficients."""
    ax = _axes(ax)
    for label, (xs, ys) in _series(rows, "gamma").items():
        ax.plot(xs, ys, "o-", label=label)
    ax.set_xlabel("p (uncertain coefficients)")
    ax.set_ylabel("minimum γ")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=7, ncol=2)
    return ax.figure


def plot_cost_vs_p(rows: list[dict], *, ax=None):
    """Wall time of each design against p (log scale); not-run rows at their predicted time."""
    ax = _axes(ax)
    for label, (xs, ys) in _series([r for r in rows if r["method"] != "nominal"],
                                   "seconds").items():
        ax.semilogy(xs, ys, "o-", label=label)
    pred = [(r["p"], r["predicted"]["seconds"]) for r in rows
            if r["status"] == st.NOT_RUN and r.get("predicted")]
    if pred:
        ax.semilogy(*zip(*pred, strict=True), "x", color="grey", label="not run (predicted)")
    ax.set_xlabel("p (uncertain coefficients)")
    ax.set_ylabel("wall time [s]")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=7, ncol=2)
    return ax.figure


def plot_gamma_vs_eps(rows: list[dict], *, ax=None):
    """The risk/performance trade-off: minimum γ against ε, per randomized method and p;
    the worst-case (vertex) γ of the same p as a dashed line."""
    ax = _axes(ax)
    by: dict[tuple, tuple[list, list]] = defaultdict(lambda: ([], []))
    for r in rows:
        if r.get("eps") is not None and r["gamma"] is not None:
            xs, ys = by[(r["method"], r["p"])]
            xs.append(r["eps"])
            ys.append(r["gamma"])
    for (method, p), (xs, ys) in sorted(by.items()):
        ax.plot(xs, ys, "o-", label=f"{method}, p={p}")
    for r in rows:
        if r["method"] == "vertex" and r["gamma"] is not None:
            ax.axhline(r["gamma"], ls="--", lw=0.8, color="grey")
    ax.set_xlabel("ε (required probability of feasibility)")
    ax.set_ylabel("minimum γ")
    ax.set_title("dashed: vertex (worst-case) γ", fontsize=8)
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=7, ncol=2)
    return ax.figure
