"""Random generalized plants meeting the rank conditions (test helper)."""

from __future__ import annotations

import numpy as np

from robustlmi.lpv import GeneralizedPlant


def random_plant(seed: int, nx=3, nd=2, nu=1, ne=2, ny=1, *, unstable: bool | None = None):
    """A random plant; ``unstable`` shifts A to have (or not have) a right-half-plane pole.

    Random Gaussian D12 (ne ≥ nu) and D21 (nd ≥ ny) have full rank with probability one.
    """
    rng = np.random.default_rng(seed)
    A = rng.normal(size=(nx, nx))
    if unstable is not None:
        a = np.max(np.linalg.eigvals(A).real)
        A = A - (a + 0.5) * np.eye(nx) if not unstable else A - (a - 0.5) * np.eye(nx)
    return GeneralizedPlant(
        A=A,
        B1=rng.normal(size=(nx, nd)),
        B2=rng.normal(size=(nx, nu)),
        C1=rng.normal(size=(ne, nx)),
        C2=rng.normal(size=(ny, nx)),
        D11=np.zeros((ne, nd)),
        D12=rng.normal(size=(ne, nu)),
        D21=rng.normal(size=(ny, nd)),
        D22=np.zeros((ny, nu)),
    )


def hinfsyn_closed_loop(plant: GeneralizedPlant):
    """Closed loop of ``plant`` with python-control's hinfsyn controller (u = K y), built here."""
    import control

    K, _, gam, _ = control.hinfsyn(plant.to_statespace(), plant.n_y, plant.n_u)
    Ak, Bk, Ck, Dk = (np.asarray(m) for m in (K.A, K.B, K.C, K.D))
    p = plant
    # Loop with a direct feedthrough Dk and D22 = 0 (the helper's plants).
    A = np.block([[p.A + p.B2 @ Dk @ p.C2, p.B2 @ Ck], [Bk @ p.C2, Ak]])
    B = np.vstack([p.B1 + p.B2 @ Dk @ p.D21, Bk @ p.D21])
    C = np.hstack([p.C1 + p.D12 @ Dk @ p.C2, p.D12 @ Ck])
    D = p.D11 + p.D12 @ Dk @ p.D21
    return (A, B, C, D), float(gam)


def gridded_family(points=(0.0, 0.5, 1.0), seed: int = 13, n_delta: int = 0):
    """An LPV family A(ρ) = A0 + ρ A1 (unstable at ρ = 0) on a 1-D grid, optionally uncertain."""
    from robustlmi.lpv import GriddedPlant, UncertainPlant

    base = random_plant(seed, 3, 2, 1, 2, 1, unstable=True)
    rng = np.random.default_rng(seed + 1)
    A1 = 0.2 * rng.normal(size=(3, 3))
    dA = [0.05 * rng.normal(size=(3, 3)) for _ in range(n_delta)]
    plants = []
    for rho in points:
        nom = GeneralizedPlant(**{**base.__dict__, "A": base.A + rho * A1})
        plants.append(UncertainPlant(nom, [{"A": d} for d in dA]))
    return GriddedPlant(np.reshape(points, (-1, 1)), plants, names=("rho",))
