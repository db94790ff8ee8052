"""The paper's second check, P(20), of every design of the study (stage ``p20_<p>``).

Each study design is a pair (R, S) and a γ. As in the reproduction, the controller is the
closed form (16)-(18) built from the *nominal* plant at (R, S, γ), and P(20) is the
probability over Δ (uniform on [−1, 1]^p, the study's distribution) that the closed-loop LMI
(20) holds at every grid point with the one Lyapunov matrix P built from (R, S)
(`robustlmi.lpv.closed_loop_lmi_probability`). (20) is sufficient, not necessary, for
‖T_ed‖∞ < γ; designs on the boundary of (13)-(15) (the minimum-γ SDPs) leave it little room.
The non-affine coefficients (Iyy, mass) enter (20) through their exact φ(δ).
"""

from __future__ import annotations

import numpy as np

import robustlmi as rl

from .records import ClosedLoopLMIStage


def closed_loop_lmi_stage(gp: rl.lpv.GriddedPlant, rows: list[dict], designs: dict, *,
                          n_samples: int, rng: np.random.Generator, executor=None,
                          progress: bool = False, desc: str = "p20") -> ClosedLoopLMIStage:
    """P(20) and the controller's largest pole of every design of one p.

    Parameters
    ----------
    gp : robustlmi.lpv.GriddedPlant
        The study's uncertain plant at this p (`f16.study.lmi.study_plant`).
    rows : list of dict
        The p stage's rows (``method``, ``eps``, ``gamma``).
    designs : dict
        Design label → ``{"R", "S", ...}`` in the plant's coordinates (the p stage's).
    n_samples : int
        Monte Carlo samples of Δ, one common sample for every design.
    rng : numpy.random.Generator
        Source of that sample.
    executor, progress, desc
        Where the samples are tested; a bar over the designs.

    Returns
    -------
    ClosedLoopLMIStage
        Per design label: ``gamma``, ``probability`` and ``controller_pole_max`` [1/s].
    """
    p = len(gp.plants[0].deltas)
    box = rl.Uniform(-np.ones(p), np.ones(p))
    samples = box.sample(int(n_samples), rng)
    todo = [(label_of(row), row["gamma"]) for row in rows
            if row.get("gamma") is not None and label_of(row) in designs]
    out = {}
    with rl.progress.bar(len(todo), desc, "design", disable=not progress) as bar:
        for label, gamma in todo:
            R, S = designs[label]["R"], designs[label]["S"]
            ctrl = rl.lpv.synthesize_controller(gp, R, S, gamma)
            prob = rl.lpv.closed_loop_lmi_probability(gp, ctrl, R, S, box, len(samples),
                                                      samples=samples, gamma=gamma,
                                                      executor=executor)
            out[label] = {"gamma": float(gamma), "probability": prob.as_dict(),
                          "controller_pole_max": float(ctrl.pole_magnitude_max())}
            bar.update()
    return ClosedLoopLMIStage(designs=out)


def label_of(row: dict) -> str:
    """The design label of a study row: ``method`` or ``method_ε``."""
    return row["method"] if row["eps"] is None else f"{row['method']}_{row['eps']:g}"


def add_closed_loop_lmi(rows: list[dict], stage: ClosedLoopLMIStage) -> None:
    """Each row with a design gets ``p20`` (the probability dict) and ``controller_pole_max``;
    the others ``None``."""
    for row in rows:
        found = stage.designs.get(label_of(row))
        row["p20"] = None if found is None else found["probability"]
        row["controller_pole_max"] = None if found is None else found["controller_pole_max"]


__all__ = ["add_closed_loop_lmi", "closed_loop_lmi_stage", "label_of"]
