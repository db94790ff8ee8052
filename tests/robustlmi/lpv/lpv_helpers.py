"""Random generalized plants and small helpers shared by the LPV tests."""

from __future__ import annotations

import warnings

import numpy as np

from robustlmi.lpv import GeneralizedPlant, GriddedPlant, UncertainPlant


def random_plant(
    seed: int,
    nx=3,
    nd=2,
    nu=1,
    ne=2,
    ny=1,
    *,
    unstable: bool | None = None,
    d11: float = 0.0,
    d22: float = 0.0,
    singular: str = "",
):
    """A random plant; ``unstable`` shifts A to have (or not have) a right-half-plane pole.

    Random Gaussian D12 (ne ≥ nu) and D21 (nd ≥ ny) have full rank with probability one.
    ``singular`` may contain "12" (D12 = 0) and/or "21" (D21 = 0): a singular problem.
    ``d11``, ``d22`` scale random feedthroughs D11, D22.
    """
    rng = np.random.default_rng(seed)
    A = rng.normal(size=(nx, nx))
    if unstable is not None:
        a = np.max(np.linalg.eigvals(A).real)
        A = A - (a + 0.5) * np.eye(nx) if not unstable else A - (a - 0.5) * np.eye(nx)
    # The draw order of the first seven matrices is fixed: tests rely on particular seeds.
    B1, B2 = rng.normal(size=(nx, nd)), rng.normal(size=(nx, nu))
    C1, C2 = rng.normal(size=(ne, nx)), rng.normal(size=(ny, nx))
    D12, D21 = rng.normal(size=(ne, nu)), rng.normal(size=(ny, nd))
    D11 = d11 * rng.normal(size=(ne, nd)) if d11 else np.zeros((ne, nd))
    D22 = d22 * rng.normal(size=(ny, nu)) if d22 else np.zeros((ny, nu))
    return GeneralizedPlant(
        A=A, B1=B1, B2=B2, C1=C1, C2=C2, D11=D11,
        D12=0 * D12 if "12" in singular else D12,
        D21=0 * D21 if "21" in singular else D21,
        D22=D22,
    )


def gridded_family(points=(0.0, 0.5, 1.0), seed: int = 13, n_delta: int = 0):
    """An LPV family A(ρ) = A0 + ρ A1 (unstable at ρ = 0) on a 1-D grid, optionally uncertain."""
    base = random_plant(seed, 3, 2, 1, 2, 1, unstable=True)
    rng = np.random.default_rng(seed + 1)
    A1 = 0.2 * rng.normal(size=(3, 3))
    dA = [0.05 * rng.normal(size=(3, 3)) for _ in range(n_delta)]
    plants = []
    for rho in points:
        nom = base.replace(A=base.A + rho * A1)
        plants.append(UncertainPlant(nom, [{"A": d} for d in dA]))
    return GriddedPlant(np.reshape(points, (-1, 1)), plants, names=("rho",))


def scalar_plant(a, b1, b2, c, rho_u, *, d11=0.0, y_noise=0.0) -> GeneralizedPlant:
    """x' = a x + b1 d + b2 u, e = (c x + d11 d, rho_u u), y = x + y_noise d."""
    return GeneralizedPlant(
        A=[[a]], B1=[[b1]], B2=[[b2]], C1=[[c], [0.0]], C2=[[1.0]], D11=[[d11], [0.0]],
        D12=[[0.0], [rho_u]], D21=[[y_noise]], D22=[[0.0]],
    )


def dual(p: GeneralizedPlant) -> GeneralizedPlant:
    """The transposed plant (same optimal γ, D12 and D21 exchange roles)."""
    return GeneralizedPlant(
        A=p.A.T, B1=p.C1.T, B2=p.C2.T, C1=p.B1.T, C2=p.B2.T, D11=p.D11.T, D12=p.D21.T,
        D21=p.D12.T, D22=p.D22.T,
    )


def independent_norms(plants, controller):
    """H∞ norm d -> e of every grid point's loop, interconnected by python-control's lft."""
    import robustlmi as rl

    gp = rl.lpv.as_gridded(plants)
    norms = []
    for j, plant in enumerate(gp.nominal()):
        K = controller.statespace(gp.points[j])
        loop = plant.to_statespace().lft(K, nu=plant.n_u, ny=plant.n_y)
        norms.append(rl.lpv.hinf_norm(loop))
    return np.array(norms)


def quiet(fn, *args, **kwargs):
    """``fn(*args, **kwargs)`` with its UserWarnings (solver-accuracy notes) silenced."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)
        return fn(*args, **kwargs)
