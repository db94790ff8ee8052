"""Figure 1 of the paper (takes ``ax=``, returns the Figure, never calls ``show``).

Bode plots of the aircraft linearised at (180 ft/s, 30°) for 100 random Cmq factors
Δ ~ U[−1, 1] (Cmq → (1 + Δ) Cmq), elevator to (V, q, γ); γ is drawn in degrees. Figure 2
(the doublet responses) is `f16.sim.plots.plot_doublet_responses`.

With ``ax=None`` a new figure is made with pyplot (so that it shows in a notebook); to draw
without pyplot (scripts, the reproduction), pass axes of a ``matplotlib.figure.Figure``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from robustlmi.checks import as_generator, positive_int
from robustlmi.errors import InputError

from ..aircraft.linearize import OUTPUT_NAMES, linearize
from ..aircraft.lpv_model import DESIGN_POINT, XCG_STUDY
from ..aircraft.trim import trim

_PLOT_UNITS = {
    "V": ("V", "ft/s", 1.0),
    "q": ("q", "rad/s", 1.0),
    "gamma": ("γ", "deg", float(np.degrees(1.0))),
}
"""Per output: symbol, plotted unit, factor from the linearisation's unit to the plotted one."""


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

    n_samples = positive_int("n_samples", n_samples)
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
    ax=None,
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
    ax : array of matplotlib Axes (2, 3), optional
        Row 0 magnitude [dB], row 1 phase [deg]; columns V [ft/s], q [rad/s], γ [deg] per
        degree of elevator. A new figure is made when omitted.
    n_samples, rng, point, xcg, model, omega
        See `frequency_response_samples` (ignored when ``data`` is given).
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
    if ax is None:
        fig, axes = plt.subplots(2, 3, figsize=(12, 6), sharex=True, squeeze=False)
    else:
        axes = np.asarray(ax, dtype=object)
        if axes.shape != (2, 3):
            raise InputError(f"ax: axes must be a (2, 3) array of Axes; got shape {axes.shape}")
        fig = axes[0, 0].figure
    w = data.omega
    for k, name in enumerate(OUTPUT_NAMES):
        mag_ax, ph_ax = axes[0, k], axes[1, k]
        symbol, unit, factor = _PLOT_UNITS[name]
        for i, resp in enumerate(data.response[:, k, :]):
            label = f"Δ samples ({data.cmq.size})" if i == 0 else None
            mag_ax.semilogx(w, 20 * np.log10(np.abs(factor * resp)), color="0.6", lw=0.6,
                            label=label)
            ph_ax.semilogx(w, np.degrees(np.unwrap(np.angle(resp))), color="0.6", lw=0.6)
        nom = data.nominal[k]
        mag_ax.semilogx(w, 20 * np.log10(np.abs(factor * nom)), color="C0", lw=1.5,
                        label="nominal (Δ = 0)")
        ph_ax.semilogx(w, np.degrees(np.unwrap(np.angle(nom))), color="C0", lw=1.5)
        mag_ax.set_title(f"elevator (deg) → {symbol} ({unit})")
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
