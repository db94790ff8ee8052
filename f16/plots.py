"""Figures of the F-16 study (functions take ``ax=``/``axes=``, return the Figure; no ``show``).

Figure 1 of the paper: Bode plots of the aircraft linearised at (180 ft/s, 30°) for 100 random
Cmq factors Δ ~ U[−1, 1] (Cmq → (1 + Δ) Cmq), elevator to (V, q, γ).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from robustlmi._checks import as_generator
from robustlmi.errors import InputError

from .linearize import OUTPUT_NAMES, linearize
from .lpv_model import DESIGN_POINT, XCG_STUDY
from .trim import trim

_OUTPUT_UNITS = {"V": "ft/s", "q": "rad/s", "gamma": "rad"}


@dataclass(frozen=True)
class FrequencyResponseSamples:
    """Frequency responses of the elevator channels for sampled Cmq factors.

    Attributes
    ----------
    omega : ndarray (n_w,)
        Frequencies [rad/s].
    cmq : ndarray (n_samples,)
        The sampled factors Δ.
    response : ndarray (n_samples, 3, n_w) complex
        Elevator [deg] to (V [ft/s], q [rad/s], γ [rad]) at each sample.
    nominal : ndarray (3, n_w) complex
        The same at Δ = 0.
    seed : int or None
        The integer seed when ``rng`` was an int.
    """

    omega: np.ndarray
    cmq: np.ndarray
    response: np.ndarray
    nominal: np.ndarray
    seed: int | None


def frequency_response_samples(
    n_samples: int = 100,
    *,
    rng: np.random.Generator | int | None = None,
    point: tuple[float, float] = DESIGN_POINT,
    xcg: float = XCG_STUDY,
    model: str = "tables",
    omega=None,
) -> FrequencyResponseSamples:
    """Elevator-channel frequency responses for ``n_samples`` uniform Cmq factors in [−1, 1].

    Parameters
    ----------
    n_samples : int
        Number of random Δ samples (paper: 100).
    rng : numpy.random.Generator, int or None
        Random source (an int seeds a new generator).
    point : (float, float)
        Trim point (V ft/s, α deg).
    xcg : float
        Centre of gravity [fraction of c̄].
    model : {"tables", "morelli"}
        Aerodynamic model.
    omega : array_like, optional
        Frequencies [rad/s]; default 400 log-spaced points in [1e-3, 1e2].
    """
    import control

    if int(n_samples) != n_samples or n_samples < 1:
        raise InputError(f"n_samples must be a positive integer; got {n_samples!r}")
    gen, seed = as_generator(rng)
    w = np.logspace(-3, 2, 400) if omega is None else np.asarray(omega, dtype=float)
    lin = linearize(trim(point[0], np.radians(point[1]), xcg=xcg, model=model))
    cmq = gen.uniform(-1.0, 1.0, int(n_samples))

    def elevator_response(c: float) -> np.ndarray:
        fr = control.frequency_response(lin.statespace(c), w)
        return np.asarray(fr.complex)[:, 1, :]  # outputs x elevator input x frequency

    return FrequencyResponseSamples(
        omega=w,
        cmq=cmq,
        response=np.stack([elevator_response(c) for c in cmq]),
        nominal=elevator_response(0.0),
        seed=seed,
    )


def plot_frequency_responses(
    axes=None,
    *,
    n_samples: int = 100,
    rng: np.random.Generator | int | None = None,
    point: tuple[float, float] = DESIGN_POINT,
    xcg: float = XCG_STUDY,
    model: str = "tables",
    omega=None,
    data: FrequencyResponseSamples | None = None,
):
    """Figure 1: Bode magnitude and phase of the perturbed aircraft at (180 ft/s, 30°).

    Parameters
    ----------
    axes : array of matplotlib Axes (2, 3), optional
        Row 0 magnitude [dB], row 1 phase [deg]; columns V, q, γ (elevator input). A new
        figure is made when omitted.
    n_samples, rng, point, xcg, model, omega
        See :func:`frequency_response_samples` (ignored when ``data`` is given).
    data : FrequencyResponseSamples, optional
        Precomputed responses.

    Returns
    -------
    matplotlib.figure.Figure
    """
    import matplotlib.pyplot as plt

    if data is None:
        data = frequency_response_samples(
            n_samples, rng=rng, point=point, xcg=xcg, model=model, omega=omega
        )
    if axes is None:
        fig, axes = plt.subplots(2, 3, figsize=(12, 6), sharex=True, squeeze=False)
    else:
        axes = np.asarray(axes, dtype=object)
        if axes.shape != (2, 3):
            raise InputError(f"axes must be a (2, 3) array of Axes; got shape {axes.shape}")
        fig = axes[0, 0].figure
    w = data.omega
    for k, name in enumerate(OUTPUT_NAMES):
        mag_ax, ph_ax = axes[0, k], axes[1, k]
        for resp in data.response[:, k, :]:
            mag_ax.semilogx(w, 20 * np.log10(np.abs(resp)), color="0.6", lw=0.6)
            ph_ax.semilogx(w, np.degrees(np.unwrap(np.angle(resp))), color="0.6", lw=0.6)
        nom = data.nominal[k]
        mag_ax.semilogx(w, 20 * np.log10(np.abs(nom)), color="C0", lw=1.5, label="nominal")
        ph_ax.semilogx(w, np.degrees(np.unwrap(np.angle(nom))), color="C0", lw=1.5)
        mag_ax.set_title(f"elevator (deg) → {name} ({_OUTPUT_UNITS[name]})")
        mag_ax.set_ylabel("magnitude [dB]")
        ph_ax.set_ylabel("phase [deg]")
        ph_ax.set_xlabel("frequency [rad/s]")
        mag_ax.grid(True, which="both", alpha=0.3)
        ph_ax.grid(True, which="both", alpha=0.3)
    axes[0, 0].legend(loc="lower left")
    fig.suptitle(
        f"Perturbed aircraft model (V = {point[0]:g} ft/s, α = {point[1]:g}°), "
        f"{data.cmq.size} samples of Cmq × (1 + Δ), Δ ~ U[−1, 1]"
    )
    return fig


def plot_doublet_responses(results, *, axes=None, titles=None, max_lines: int | None = None):
    """Figure 2 of the paper: flight-path responses to the doublet, one panel per controller.

    Parameters
    ----------
    results : sequence of f16.simulate.SimulationResult
        Usually two: the nominal and the robust controller (100 Cmq samples each).
    axes : sequence of matplotlib Axes, optional
        One Axes per result; a new row of panels when omitted.
    titles : sequence of str, optional
        Panel titles (default "(a)", "(b)", ...).
    max_lines : int, optional
        Draw at most this many samples per panel.

    Returns
    -------
    matplotlib.figure.Figure
        Samples in grey (departed ones in red, up to their departure), the ideal response
        dashed, the command dotted; γ in degrees.
    """
    import matplotlib.pyplot as plt

    from .simulate import SimulationResult

    res = list(results) if not isinstance(results, SimulationResult) else [results]
    if not res or not all(isinstance(r, SimulationResult) for r in res):
        raise InputError("results must be a non-empty sequence of f16.simulate.SimulationResult")
    if axes is None:
        fig, axes = plt.subplots(1, len(res), figsize=(6 * len(res), 4), sharey=True,
                                 squeeze=False)
        axes = axes[0]
    else:
        axes = list(np.atleast_1d(np.asarray(axes, dtype=object)))
        if len(axes) != len(res):
            raise InputError(f"axes must hold {len(res)} Axes; got {len(axes)}")
        fig = axes[0].figure
    names = titles if titles is not None else [f"({chr(97 + k)})" for k in range(len(res))]
    if len(names) != len(res):
        raise InputError(f"titles must have {len(res)} entries; got {len(names)}")
    for ax, r, name in zip(axes, res, names, strict=True):
        g = np.degrees(r.gamma)
        n = r.n_samples if max_lines is None else min(r.n_samples, int(max_lines))
        for i in range(n):
            if r.departed[i]:
                keep = r.t < r.departure_time[i]
                ax.plot(r.t[keep], g[keep, i], color="C3", lw=0.6, alpha=0.8)
            else:
                ax.plot(r.t, g[:, i], color="0.55", lw=0.6, alpha=0.7)
        ax.plot(r.t, np.degrees(r.command), color="k", lw=0.8, ls=":", label="command")
        ax.plot(r.t, np.degrees(r.ideal), color="k", lw=1.6, ls="--", label="ideal")
        ax.set_title(f"{name}  ({r.n_samples} samples, {r.n_departed} departed)")
        ax.set_xlabel("time [s]")
        ax.grid(True, alpha=0.3)
    axes[0].set_ylabel("flight-path angle γ [deg]")
    axes[0].legend(loc="upper right")
    return fig
