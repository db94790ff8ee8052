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


_MARKERS = "osD^vP*Xh<>"
_LINES = ("-", "--", "-.", ":")


def _style(i: int, n: int) -> dict:
    """Marker, line style and x offset of series ``i`` of ``n``: series with equal values
    (several methods find the same γ) stay visible side by side instead of hiding."""
    return {"marker": _MARKERS[i % len(_MARKERS)], "linestyle": _LINES[i % len(_LINES)],
            "offset": 0.3 * (i / max(n - 1, 1) - 0.5) if n > 1 else 0.0}


def _integer_p_axis(ax, rows) -> None:
    """Ticks at the p values studied (p is a count: no fractional ticks)."""
    ps = sorted({r["p"] for r in rows})
    if ps:
        ax.set_xticks(ps)
    ax.set_xlabel("p (uncertain coefficients)")


def plot_gamma_vs_p(rows: list[dict], *, ax=None):
    """Minimum γ found by each method against the number p of uncertain coefficients.

    Each method has its own marker and line style and a small horizontal offset around its
    integer p, so that methods finding the same γ do not hide each other.
    """
    ax = _axes(ax)
    series = _series(rows, "gamma")
    for i, (label, (xs, ys)) in enumerate(series.items()):
        style = _style(i, len(series))
        ax.plot([x + style["offset"] for x in xs], ys, marker=style["marker"],
                linestyle=style["linestyle"], label=label, alpha=0.85)
    _integer_p_axis(ax, rows)
    ax.set_ylabel("minimum γ")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=7, ncol=2)
    return ax.figure


def plot_cost_vs_p(rows: list[dict], *, ax=None):
    """Wall time of each design against p (log scale); not-run rows at their predicted time."""
    ax = _axes(ax)
    series = _series([r for r in rows if r["method"] != "nominal"], "seconds")
    colors = {}
    for i, (label, (xs, ys)) in enumerate(series.items()):
        style = _style(i, len(series))
        (line,) = ax.semilogy(xs, ys, marker=style["marker"], linestyle=style["linestyle"],
                              label=label)
        colors[label.split(" ε=")[0]] = line.get_color()
    pred: dict[str, list] = defaultdict(list)
    for r in rows:
        if r["status"] == st.NOT_RUN and r.get("predicted"):
            pred[r["method"]].append((r["p"], r["predicted"]["seconds"]))
    for method, points in pred.items():
        ax.semilogy(*zip(*points, strict=True), "x", markersize=9, mew=2,
                    color=colors.get(method, "grey"), label=f"{method}: not run (predicted)")
    _integer_p_axis(ax, rows)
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
