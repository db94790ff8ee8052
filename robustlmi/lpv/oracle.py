"""A sampling oracle for LMIs (13)-(15) over the continuum of (ρ, ρ̇, Δ).

An `AffineLMI` is affine in Δ: ``F(x, Δ) = Σ_j φ_j(Δ) (F_j0 + Σ_i x_i
F_ji)`` with fixed coefficient matrices. The scheduling parameters enter the LPV LMIs
through the plant ``fn(ρ)`` (and the null spaces of its B2, D12 and C2, D21), not affinely,
so no fixed coefficients cover them. `HinfSamplingOracle` is the replacement: for a
*batch of samples* of (ρ, ρ̇, Δ) it returns each block's coefficients, affine in x,

    F_b(x; ρ, ρ̇, Δ) = C_b[q, 0] + Σ_i x_i C_b[q, i],

with the decision vector of `robustlmi.lpv.robust_hinf_problem`'s layout, here
``x = (svec R_1, ..., svec R_K, svec S_1, ..., svec S_K)`` (`robustlmi.svec`) at a
fixed γ. The blocks at a sample are (13) and (14) with the rate term of that ρ̇ and (15),
every block written ``≺ 0`` (the coupling as ``-[[R, I], [I, S]] ≺ 0``). On its own it gives
what the randomized methods need from a sample — block maxima, the most violated block's
subgradient (9) — and the Monte Carlo probability with Clopper-Pearson bounds; its numbers
equal the compiled AffineLMI's where both apply (one scheduling point, a fixed ρ̇).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..checks import as_generator, positive_float, positive_int
from ..errors import InputError
from ..probability import ProbabilityResult, clopper_pearson
from .lyapunov import LyapunovBasis, lyapunov_basis
from .parametric import ParametricPlant
from .synthesis import null_space_bases


def _sym_basis(n: int) -> np.ndarray:
    """E_i (n_v, n, n): the symmetric matrices of the svec entries (upper triangle, rows)."""
    iu = np.triu_indices(n)
    E = np.zeros((iu[0].size, n, n))
    E[np.arange(iu[0].size), iu[0], iu[1]] = 1.0
    E[np.arange(iu[0].size), iu[1], iu[0]] = 1.0
    return E


@dataclass(frozen=True, eq=False)
class HinfSamplingOracle:
    """Coefficients of LMIs (13)-(15), affine in x, at samples of (ρ, ρ̇, Δ).

    Parameters
    ----------
    plant : ParametricPlant
        The plant as a function of ρ (an UncertainPlant's Δ terms are kept).
    gamma : float
        The fixed level γ.
    basis : None or sequence of (value_fn, gradient_fn)
        As in `robustlmi.lpv.hinfsyn`; None: constant R, S.
    rate_bounds : None or array_like, shape (s, 2)
        The rate box ρ̇ is sampled from (needed with a varying basis).

    Attributes
    ----------
    n : int
        Number of decision variables, ``K n_x (n_x + 1)``.
    names : tuple of str
        The blocks at a sample: ``("(13)", "(14)", "(15)")``.
    """

    plant: ParametricPlant
    gamma: float
    basis: tuple | None = None
    rate_bounds: np.ndarray | None = None

    def __post_init__(self) -> None:
        if not isinstance(self.plant, ParametricPlant):
            raise InputError(f"plant must be a ParametricPlant; got {type(self.plant).__name__}")
        object.__setattr__(self, "gamma", positive_float("gamma", self.gamma))
        centre = self.plant.bounds.mean(axis=1)
        lyap = lyapunov_basis(self.basis, self.rate_bounds, centre[None], self.plant.names)
        object.__setattr__(self, "basis", tuple(lyap.functions))
        rb = lyap.rate_bounds
        object.__setattr__(self, "rate_bounds",
                           np.zeros((self.plant.n_vars, 2)) if rb is None else rb)

    names = ("(13)", "(14)", "(15)")

    @property
    def n_x(self) -> int:
        """Plant order."""
        return self.plant.at(self.plant.bounds.mean(axis=1)).nominal.n_x

    @property
    def K(self) -> int:
        """Number of basis functions (1 for a constant pair)."""
        return max(1, len(self.basis))

    @property
    def n(self) -> int:
        """Number of decision variables."""
        return self.K * self.n_x * (self.n_x + 1)

    def pack(self, R, S) -> np.ndarray:
        """x from ``(R, S)``: matrices (n_x, n_x) or coefficient stacks (K, n_x, n_x)."""
        nx, K = self.n_x, self.K
        R = np.asarray(R, dtype=float).reshape(K, nx, nx)
        S = np.asarray(S, dtype=float).reshape(K, nx, nx)
        iu = np.triu_indices(nx)
        return np.concatenate([M[k][iu] for M in (R, S) for k in range(K)])

    def unpack(self, x) -> tuple[np.ndarray, np.ndarray]:
        """``(R, S)`` coefficient stacks (K, n_x, n_x) from x."""
        x = np.asarray(x, dtype=float).reshape(-1)
        if x.size != self.n:
            raise InputError(f"x must have {self.n} entries; got {x.size}")
        E = _sym_basis(self.n_x)
        mats = np.einsum("kv,vab->kab", x.reshape(2 * self.K, -1), E)
        return mats[: self.K], mats[self.K :]

    def sample(self, n: int, rng=None) -> np.ndarray:
        """``n`` samples (n, s + s + p): ρ over the plant's set, ρ̇ uniform over the rate
        box, Δ uniform over [-1, 1]^p."""
        n = positive_int("n", n)
        gen, _ = as_generator(rng)
        rho = self.plant.sample(n, gen)
        rb = self.rate_bounds
        rate = rb[:, 0] + (rb[:, 1] - rb[:, 0]) * gen.random((n, rho.shape[1]))
        p = self.plant.at(rho[0]).n_delta
        return np.hstack([rho, rate, gen.uniform(-1.0, 1.0, (n, p))])

    def _split(self, sample: np.ndarray):
        s = self.plant.n_vars
        return sample[:s], sample[s : 2 * s], sample[2 * s :]

    def _weights(self, rho: np.ndarray, rate: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """f_k(ρ) and c_k = ρ̇ · ∇f_k(ρ), shapes (K,)."""
        if not self.basis:
            return np.ones(1), np.zeros(1)
        lyap = LyapunovBasis(np.zeros((1, len(self.basis))), np.zeros((1, len(self.basis), 1)),
                             None, self.basis)
        f, g = lyap.evaluate(rho)
        return f, g @ rate

    def point_coefficients(self, sample) -> list[np.ndarray]:
        """The three blocks' coefficients at one sample, each (n + 1, m_b, m_b)."""
        rho, rate, delta = self._split(np.asarray(sample, dtype=float).reshape(-1))
        unc = self.plant.at(rho)
        plant = unc.at(delta) if unc.n_delta else unc.at_zero()
        f, c = self._weights(rho, rate)
        g = self.gamma
        A, B1, C1, D11 = plant.A, plant.B1, plant.C1, plant.D11
        nx, nd, ne = plant.n_x, plant.n_d, plant.n_e
        NR, NS = null_space_bases(plant)
        E = _sym_basis(nx)
        zero = np.zeros((E.shape[0], NR.shape[1], NR.shape[1]))
        const13 = np.block([[np.zeros((nx, nx)), np.zeros((nx, ne)), B1],
                            [np.zeros((ne, nx)), -g * np.eye(ne), D11],
                            [B1.T, D11.T, -g * np.eye(nd)]])
        Nx, Ne = NR[:nx], NR[nx : nx + ne]
        t13 = (np.einsum("ai,vab,bj->vij", Nx, E @ A.T + A @ E, Nx)
               + np.einsum("ai,vab,cb,cj->vij", Nx, E, C1, Ne))
        t13 = t13 + np.swapaxes(np.einsum("ai,vab,cb,cj->vij", Nx, E, C1, Ne), 1, 2)
        d13 = np.einsum("ai,vab,bj->vij", Nx, E, Nx)
        const14 = np.block([[np.zeros((nx, nx)), np.zeros((nx, nd)), C1.T],
                            [np.zeros((nd, nx)), -g * np.eye(nd), D11.T],
                            [C1, D11, -g * np.eye(ne)]])
        Mx, Md = NS[:nx], NS[nx : nx + nd]
        t14 = (np.einsum("ai,vab,bj->vij", Mx, A.T @ E + E @ A, Mx)
               + np.einsum("ai,vab,bc,cj->vij", Mx, E, B1, Md))
        t14 = t14 + np.swapaxes(np.einsum("ai,vab,bc,cj->vij", Mx, E, B1, Md), 1, 2)
        d14 = np.einsum("ai,vab,bj->vij", Mx, E, Mx)
        zero14 = np.zeros((E.shape[0], NS.shape[1], NS.shape[1]))
        Z = np.zeros((E.shape[0], nx, nx))
        b13 = [NR.T @ const13 @ NR] + [f[k] * t13 - c[k] * d13 for k in range(self.K)]
        b13 += [zero] * self.K
        b14 = [NS.T @ const14 @ NS] + [zero14] * self.K
        b14 += [f[k] * t14 + c[k] * d14 for k in range(self.K)]
        eye = np.eye(nx)
        b15 = [-np.block([[np.zeros((nx, nx)), eye], [eye, np.zeros((nx, nx))]])]
        b15 += [-f[k] * np.block([[E, Z], [Z, Z]]) for k in range(self.K)]
        b15 += [-f[k] * np.block([[Z, Z], [Z, E]]) for k in range(self.K)]
        return [np.concatenate([blk[0][None], *blk[1:]], axis=0) for blk in (b13, b14, b15)]

    def coefficients(self, samples) -> list[np.ndarray]:
        """Every block's coefficients at a batch of samples: block b has shape
        (Q, n + 1, m_b, m_b), ``F_b(x; sample_q) = C[q, 0] + Σ_i x_i C[q, i]``."""
        samples = np.atleast_2d(np.asarray(samples, dtype=float))
        per = [self.point_coefficients(q) for q in samples]
        return [np.stack([p[b] for p in per]) for b in range(3)]

    def block_max_eigenvalues(self, x, samples) -> np.ndarray:
        """λ_max of every block at x and each sample, shape (Q, 3)."""
        x1 = np.concatenate(([1.0], np.asarray(x, dtype=float).reshape(-1)))
        if x1.size != self.n + 1:
            raise InputError(f"x must have {self.n} entries; got {x1.size - 1}")
        out = []
        for C in self.coefficients(samples):
            F = np.einsum("i,qiab->qab", x1, C)
            out.append(np.linalg.eigvalsh(0.5 * (F + np.swapaxes(F, 1, 2)))[:, -1])
        return np.stack(out, axis=1)

    def feasible(self, x, samples) -> np.ndarray:
        """Every block negative definite at each sample, shape (Q,) of bool."""
        return np.all(self.block_max_eigenvalues(x, samples) < 0, axis=1)

    def subgradient(self, x, sample) -> tuple[float, np.ndarray]:
        """λ̄ (the largest block maximum) at one sample and its subgradient (9),
        ``g_i = vᵀ C_b[i] v`` for the maximising block b and its top eigenvector v."""
        x1 = np.concatenate(([1.0], np.asarray(x, dtype=float).reshape(-1)))
        best, grad = -np.inf, np.zeros(self.n)
        for C in self.point_coefficients(sample):
            F = np.einsum("i,iab->ab", x1, C)
            w, V = np.linalg.eigh(0.5 * (F + F.T))
            if w[-1] > best:
                v = V[:, -1]
                best, grad = float(w[-1]), np.einsum("a,iab,b->i", v, C[1:], v)
        return best, grad

    def probability(self, x, n_samples: int, rng=None, *, confidence: float = 0.95,
                    samples=None) -> ProbabilityResult:
        """Monte Carlo probability that every block holds, with Clopper-Pearson bounds
        (like `robustlmi.probability_of_feasibility` for an AffineLMI)."""
        gen, seed = as_generator(rng)
        if samples is None:
            samples = self.sample(n_samples, gen)
        else:
            seed = None
        samples = np.atleast_2d(np.asarray(samples, dtype=float))
        n = samples.shape[0]
        k = int(self.feasible(x, samples).sum())
        low, high = clopper_pearson(k, n, confidence)
        return ProbabilityResult(k / n, n, k, low, high, confidence, seed)
