"""Figure 2 of the paper: flight-path angle responses to the doublet, one panel per
controller (takes ``ax=``, returns the Figure, never calls ``show``).

With ``ax=None`` a new figure is made with pyplot (so that it shows in a notebook); to draw
without pyplot (scripts, the pipelines), pass axes of a ``matplotlib.figure.Figure``.
"""

from __future__ import annotations

import numpy as np

from robustlmi.errors import InputError

from .simulate import SimulationResult


def plot_doublet_responses(results, *, ax=None, titles=None, max_lines: int | None = None):
    """Figure 2 of the paper: flight-path responses to the doublet, one panel per controller.

    Parameters
    ----------
    results : sequence of f16.sim.simulate.SimulationResult
        One per controller (the paper: nominal and robust, 100 Cmq samples each).
    ax : sequence of matplotlib Axes, optional
        One Axes per result; a new row of panels when omitted.
    titles : sequence of str, optional
        Panel titles (default "(a)", "(b)", ...).
    max_lines : int, optional
        Draw at most this many samples per panel.

    Returns
    -------
    matplotlib.figure.Figure
        Samples in grey (departed ones in red, up to their departure), the ideal response
        dashed, the command dotted, with a legend in every panel; γ in degrees.
    """
    import matplotlib.pyplot as plt
    from matplotlib.lines import Line2D

    res = list(results) if not isinstance(results, SimulationResult) else [results]
    if not res or not all(isinstance(r, SimulationResult) for r in res):
        raise InputError("results must be a non-empty sequence of "
                         "f16.sim.simulate.SimulationResult")
    if ax is None:
        fig, axes = plt.subplots(1, len(res), figsize=(6 * len(res), 4), sharey=True,
                                 squeeze=False)
        axes = axes[0]
    else:
        axes = list(np.atleast_1d(np.asarray(ax, dtype=object)).ravel())
        if len(axes) != len(res):
            raise InputError(f"ax: {len(res)} axes expected (one per result); got {len(axes)}")
        fig = axes[0].figure
    names = titles if titles is not None else [f"({chr(97 + k)})" for k in range(len(res))]
    if len(names) != len(res):
        raise InputError(f"titles must have {len(res)} entries; got {len(names)}")
    for panel, r, name in zip(axes, res, names, strict=True):
        g = np.degrees(r.gamma)
        n = r.n_samples if max_lines is None else min(r.n_samples, int(max_lines))
        for i in range(n):
            if r.departed[i]:
                keep = r.t < r.departure_time[i]
                panel.plot(r.t[keep], g[keep, i], color="C3", lw=0.6, alpha=0.8)
            else:
                panel.plot(r.t, g[:, i], color="0.55", lw=0.6, alpha=0.7)
        command = panel.plot(r.t, np.degrees(r.command), color="k", lw=0.8, ls=":",
                             label="command")[0]
        ideal = panel.plot(r.t, np.degrees(r.ideal), color="k", lw=1.6, ls="--",
                           label="ideal")[0]
        # legend entries for the sample lines (proxy artists: nothing more is drawn)
        n_departed = int(np.sum(r.departed[:n]))
        handles = [Line2D([], [], color="0.55", lw=0.6, label=f"Cmq samples ({n - n_departed})")]
        if n_departed:
            handles.append(Line2D([], [], color="C3", lw=0.6,
                                  label=f"departed ({n_departed}), up to departure"))
        panel.legend(handles=[*handles, command, ideal], loc="upper right", fontsize=8)
        panel.set_title(f"{name}  ({r.n_samples} samples, {r.n_departed} departed)")
        panel.set_xlabel("time [s]")
        panel.set_ylabel("flight-path angle γ [deg]")
        panel.grid(True, alpha=0.3)
    return fig
