"""How much each uncertain quantity moves the LPV model: the computed coefficient table.

`sensitivity_table` perturbs one factor at a time to its bounds (δ_k = ±1) and reports
the entries of A_f (and of B_f's elevator column, which sits inside the weighted plant's A) that
move most, with their relative change at every grid point; and, for the aerodynamic factors,
how far the two published models of the same data (tables and Morelli's fit) differ at the grid
trims. ``docs/uncertain_model.md`` shows `sensitivity_markdown` and
`nonaffine_markdown` of the model with every name; a test regenerates them, so the page
cannot go stale.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import aero
from .lpv_model import LPVModel
from .uncertainty import coefficient

_MODEL_COEFFICIENT = {"Cmq": "Cmq", "Czq": "Czq", "Cxq": "Cxq", "Cm": "Cm0", "Cz": "Cz0",
                      "Cx": "Cx0", "elevator": "Cm0"}


@dataclass(frozen=True)
class EntryChange:
    """The change of one matrix entry over the grid for δ_k = ±1.

    Attributes
    ----------
    label : str
        ``"A(i,j)"`` (1-based, states V, α, q, θ, pow) or ``"B(i,δe)"``.
    low, high : float or None
        Smallest and largest relative change ``max(|M(±e_k) − M0|) / |M0|`` over the grid
        points [-]; None where the nominal entry is zero at some grid point (the trim's
        balance makes e.g. ∂q'/∂V vanish, and a factor that unbalances the moment creates it).
    size : float
        Largest change over the grid in the scaled model (states scaled by V 100 ft/s, angles
        and rates 1 rad, pow 10 %, elevator 10°), relative to the largest scaled nominal entry
        of its row [-] (the ranking).
    """

    label: str
    low: float | None
    high: float | None
    size: float


@dataclass(frozen=True)
class SensitivityRow:
    """One row of the coefficient table.

    Attributes
    ----------
    name, bound, multiplies, affine, reason
        As in `f16.uncertainty.UncertainCoefficient`.
    entries : tuple of EntryChange
        The entries that move most (up to three, each by at least 1 % of its row's scale).
    model_spread : tuple of float or None
        (low, high) over the grid trims of |tables − Morelli| / |tables| for the coefficient
        the factor multiplies (the pitching-moment increment for ``elevator``); None for
        non-aerodynamic factors.
    """

    name: str
    bound: float
    multiplies: str
    affine: bool
    reason: str
    entries: tuple[EntryChange, ...]
    model_spread: tuple[float, float] | None


_SCALE = np.array([100.0, 1.0, 1.0, 1.0, 10.0, 10.0])  # V, α, q, θ, pow, elevator


def _entry_changes(model: LPVModel, k: int, top: int = 3) -> tuple[EntryChange, ...]:
    e = np.zeros((2, model.n_delta))
    e[0, k], e[1, k] = 1.0, -1.0
    M0 = np.concatenate([model.A0, model.B[..., 1:]], axis=-1)  # (m, 5, 6)
    M = np.concatenate([model.A(e), model.B_at(e)[..., 1:]], axis=-1)  # (2, m, 5, 6)
    move = np.max(np.abs(M - M0), axis=0)  # (m, 5, 6)
    scale = _SCALE[None, :] / _SCALE[:5, None]  # entry (i, j) scaled by s_j / s_i
    row = np.max(np.abs(M0) * scale, axis=(0, 2))  # (5,)
    size = np.max(move, axis=0) * scale / row[:, None]
    changes = []
    for i, j in zip(*np.nonzero(size >= 0.01), strict=True):
        label = f"A({i + 1},{j + 1})" if j < 5 else f"B({i + 1},δe)"
        nominal = np.abs(M0[:, i, j])
        if np.all(nominal * scale[i, j] > 1e-9 * row[i]):
            rel = move[:, i, j] / nominal
            low, high = float(rel.min()), float(rel.max())
        else:
            low = high = None
        changes.append(EntryChange(label, low, high, float(size[i, j])))
    changes.sort(key=lambda c: -c.size)
    return tuple(changes[:top])


def _model_spread(model: LPVModel, name: str) -> tuple[float, float] | None:
    if name not in _MODEL_COEFFICIENT:
        return None
    alpha = np.array([op.alpha for op in model.trims])
    de = np.array([op.elevator for op in model.trims])
    attr = _MODEL_COEFFICIENT[name]
    values = []
    for which in ("tables", "morelli"):
        s = aero.static_coefficients(alpha, de, model=which)
        c = getattr(s, attr)
        if name == "elevator":
            c = c - getattr(aero.static_coefficients(alpha, 0.0 * de, model=which), attr)
        values.append(c)
    rel = np.abs(values[0] - values[1]) / np.abs(values[0])
    return float(rel.min()), float(rel.max())


def sensitivity_table(model: LPVModel) -> tuple[SensitivityRow, ...]:
    """The coefficient table of ``model``'s uncertain names (computed, one row per name)."""
    rows = []
    for k, name in enumerate(model.uncertain):
        c = coefficient(name)
        rows.append(SensitivityRow(
            name=name, bound=model.bounds[k], multiplies=c.multiplies, affine=c.affine,
            reason=c.reason, entries=_entry_changes(model, k),
            model_spread=_model_spread(model, name),
        ))
    return tuple(rows)


def _percent(x: float) -> str:
    return f"{100 * x:.3g}"


def _entry_text(e: EntryChange) -> str:
    if e.low is None:
        return f"{e.label} (nominal 0; {_percent(e.size)} of the row's largest entry)"
    low, high = _percent(e.low), _percent(e.high)
    return f"{e.label} {low}" if low == high else f"{e.label} {low}–{high}"


def sensitivity_markdown(rows) -> str:
    """The table as Markdown: name, what it multiplies, bound, how it enters, the entries it
    moves (relative change over the grid, %), the tables–Morelli spread (%), and the reason."""
    lines = [
        "| name | multiplies | bound | enters | entries moved at δ = ±1, change over the grid "
        "[%] | tables vs Morelli at the trims [%] | reason |",
        "|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        moved = "; ".join(_entry_text(e) for e in r.entries)
        spread = ("–" if r.model_spread is None
                  else f"{_percent(r.model_spread[0])}–{_percent(r.model_spread[1])}")
        enters = "affine" if r.affine else "1/(1+Δ)"
        lines.append(
            f"| `{r.name}` | {r.multiplies} | ±{100 * r.bound:.0f} % | {enters} | {moved} | "
            f"{spread} | {r.reason} |"
        )
    return "\n".join(lines) + "\n"


def nonaffine_markdown(model: LPVModel) -> str:
    """The non-affine terms of ``model`` as a Markdown table: φ and its range over the box."""
    lines = ["| φ | range over [−1, 1]^p |", "|---|---|"]
    lines += [f"| `{t.name}` | [{t.bounds[0]:.4f}, {t.bounds[1]:.4f}] |" for t in model.nonaffine]
    return "\n".join(lines) + "\n"
