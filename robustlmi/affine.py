"""Compiled affine data of a robust LMI: F(x, Δ) = Σ_k φ_k(Δ) (F_k0 + Σ_i x_i F_ki).

`AffineLMI` is what `robustlmi.RobustLMI.compile` returns.  It holds,
for every block b, an array ``coeffs[b]`` of shape ``(n_phi, n + 1, m_b, m_b)``
with ``coeffs[b][k, 0] = F_k0`` and ``coeffs[b][k, i] = F_ki`` (i = 1..n), where
φ(Δ) = (1, Δ_1, ..., Δ_p, derived(Δ)).  Every block is stated as "≺ 0".

Evaluation follows Remarks 1-2 of the paper: the maximum eigenvalue is taken
block by block (never on the assembled block-diagonal matrix), and the
subgradient (9) uses the block where the maximum occurs only.  Everything is
batched over many Δ at once: for a fixed x the blocks collapse to
``H_bk(x) = F_k0 + Σ_i x_i F_ki`` (computed once per x), after which each sample
costs one small matrix product and a batched ``eigvalsh`` per block size.
"""

from __future__ import annotations

import hashlib
from collections.abc import Mapping
from dataclasses import dataclass

import cvxpy as cp
import numpy as np
import scipy.sparse as sp
from cvxpy.cvxcore.python import canonInterface
from cvxpy.lin_ops.lin_op import CONSTANT_ID

from .checks import as_real_array
from .definiteness import negative_definite
from .errors import InputError
from .svec import smat, svec
from .uncertainty import UncertaintySet

_CHUNK = 4096  # samples per batched eigenvalue call; bounds memory to ~ CHUNK * Σ m_b² floats


@dataclass(frozen=True)
class VariableSlot:
    """Where one CVXPY variable sits in the packed vector x."""

    variable: cp.Variable
    start: int
    stop: int
    symmetric: bool

    @property
    def name(self) -> str:
        return self.variable.name()


def variable_slots(variables: list[cp.Variable]) -> list[VariableSlot]:
    """Lay out ``variables`` in x: svec for symmetric ones, C-order entries otherwise."""
    slots, start = [], 0
    for var in variables:
        symmetric = bool(var.attributes.get("symmetric"))
        if symmetric:
            m = var.shape[0]
            size = m * (m + 1) // 2
        else:
            size = var.size
        slots.append(VariableSlot(var, start, start + size, symmetric))
        start += size
    return slots


def pack_values(slots: list[VariableSlot], values: Mapping) -> np.ndarray:
    """Pack ``{Variable: value}`` into x following ``slots``."""
    x = np.zeros(slots[-1].stop if slots else 0)
    for slot in slots:
        if slot.variable not in values:
            raise InputError(f"values has no entry for variable {slot.name!r}")
        val = as_real_array(f"values[{slot.name!r}]", values[slot.variable])
        if val.shape != slot.variable.shape and val.size == slot.variable.size:
            val = val.reshape(slot.variable.shape)
        if val.shape != slot.variable.shape:
            raise InputError(
                f"values[{slot.name!r}] must have shape {slot.variable.shape}; got {val.shape}"
            )
        x[slot.start : slot.stop] = svec(0.5 * (val + val.T)) if slot.symmetric else val.ravel()
    return x


def unpack_values(slots: list[VariableSlot], x: np.ndarray) -> dict[cp.Variable, np.ndarray]:
    """Inverse of `pack_values`."""
    out = {}
    for slot in slots:
        part = x[slot.start : slot.stop]
        out[slot.variable] = smat(part) if slot.symmetric else part.reshape(slot.variable.shape)
    return out


class PackedVariables:
    """The layout of the decision vector x over CVXPY variables (a mixin).

    Subclasses set ``self.slots`` (a list of `VariableSlot`).
    """

    slots: list[VariableSlot]

    @property
    def n(self) -> int:
        """Length of the packed decision vector x."""
        return self.slots[-1].stop if self.slots else 0

    @property
    def variables(self) -> list[cp.Variable]:
        """The decision variables, in x order."""
        return [s.variable for s in self.slots]

    def pack(self, values: Mapping) -> np.ndarray:
        """Pack ``{Variable: value}`` into x (svec for symmetric variables)."""
        if not isinstance(values, Mapping):
            raise InputError("values must be a mapping {cvxpy.Variable: array}; got "
                             f"{type(values).__name__}")
        return pack_values(self.slots, values)

    def unpack(self, x) -> dict[cp.Variable, np.ndarray]:
        """Unpack x into ``{Variable: value}``."""
        return unpack_values(self.slots, self.check_x(x))

    def check_x(self, x, name: str = "x") -> np.ndarray:
        """Return x as a finite vector of length n, or raise naming ``name``."""
        if isinstance(x, Mapping):
            return self.pack(x)
        arr = as_real_array(name, x)
        if arr.ndim != 1 or arr.size != self.n:
            raise InputError(f"{name} must be a vector of length {self.n}; got shape {arr.shape}")
        return arr


def canonical_coefficients(expr: cp.Expression, slots: list[VariableSlot], uncertain: list,
                           fixed: list) -> np.ndarray:
    """Coefficients of an affine, parameter-affine m × m expression from CVXPY's own
    canonicalisation, in the layout of `AffineLMI`.

    CVXPY states ``vec(expr) = A(θ) vec(x_full) + b(θ)`` (column-major) as one sparse tensor
    that is affine in the flattened parameters θ (``canonInterface.get_problem_matrix``, what
    ``Problem.get_problem_data`` uses).  Applying it to the unit vectors of the uncertain
    parameters' entries and, for the Δ-free term, to the fixed parameters' values gives every
    ``F_k0``, ``F_ki``; the full variables' columns are then packed as ``slots`` pack x (svec:
    entry (a, b) of a symmetric variable is ``X_ab + X_ba``).  One canonicalisation per block
    instead of the (uncertain scalars + 1)·(n + 1) evaluations of
    `robustlmi.RobustLMI.compile_by_evaluation`.

    Parameters
    ----------
    expr : cvxpy.Expression, shape (m, m)
    slots : list of VariableSlot
        The layout of x (every variable of ``expr`` has a slot).
    uncertain : list of cvxpy.Parameter
        The uncertain parameters in φ order (entries in C order).
    fixed : list of (cvxpy.Parameter, ndarray)
        The fixed parameters and their values.

    Returns
    -------
    ndarray, shape (1 + Σ uncertain sizes, n + 1, m, m)
    """
    m = expr.shape[0]
    offsets, x_len = {}, 0
    for var in expr.variables():
        offsets[var.id] = x_len
        x_len += var.size
    sizes, columns, n_param = {CONSTANT_ID: 1}, {}, 0
    for par in expr.parameters():
        sizes[par.id], columns[par.id] = par.size, n_param
        n_param += par.size
    columns[CONSTANT_ID] = n_param
    tensor = canonInterface.get_problem_matrix([expr.canonical_form[0]], x_len, offsets, sizes,
                                               columns, m * m)
    q = sum(par.size for par in uncertain)
    select = np.zeros((n_param + 1, q + 1))
    select[n_param, 0] = 1.0
    for par, value in fixed:
        if par.id in columns:
            select[columns[par.id]:columns[par.id] + par.size, 0] = np.ravel(value, order="F")
    start = 1
    for par in uncertain:
        if par.id in columns:  # C-order entry k of θ is F-order entry order[k] of CVXPY's
            order = np.arange(par.size).reshape(par.shape, order="F").ravel() if par.shape \
                else np.zeros(1, dtype=int)
            select[columns[par.id] + order, start + np.arange(par.size)] = 1.0
        start += par.size
    flat = np.asarray(tensor @ select)  # (m² (x_len + 1), q + 1), row = entry + m²·column
    full = flat.T.reshape(q + 1, x_len + 1, m, m).swapaxes(-1, -2)  # entries column-major
    out = np.zeros((q + 1, slots[-1].stop + 1 if slots else 1, m, m))
    out[:, 0] = full[:, x_len]
    for slot in slots:
        if slot.variable.id in offsets:
            out[:, 1 + slot.start:1 + slot.stop] = _packed(full, offsets[slot.variable.id], slot)
    return out


def _packed(full: np.ndarray, offset: int, slot: VariableSlot) -> np.ndarray:
    """The columns of one variable (column-major entries of the full variable) in x's packing."""
    shape = slot.variable.shape if slot.variable.shape else (1,)
    rows = shape[0]
    cols = shape[1] if len(shape) > 1 else 1
    index = offset + np.arange(rows * cols).reshape((rows, cols), order="F")  # [a, b] -> column
    if not slot.symmetric:
        return full[:, index.ravel()]  # C order over (a, b)
    a, b = np.triu_indices(rows)
    upper = full[:, index[a, b]]
    lower = full[:, index[b, a]]
    return np.where((a == b)[None, :, None, None], upper, upper + lower)


@dataclass
class EigenResult:
    """Maximum eigenvalue of F(x, Δ) over the blocks, for a batch of Δ.

    Attributes
    ----------
    lam : ndarray, shape (S,)
        λ̄[F(x, Δ_s)].
    block : ndarray of int, shape (S,)
        Index of the block where the maximum occurs.
    vectors : list of ndarray or None
        Unit eigenvector of that block for each sample (lengths differ by block).
    """

    lam: np.ndarray
    block: np.ndarray
    vectors: list[np.ndarray] | None = None


class AffineLMI(PackedVariables):
    """NumPy affine data of a robust LMI (see the module docstring).

    Not built directly: use `robustlmi.RobustLMI.compile`.
    """

    def __init__(
        self,
        coeffs: list[np.ndarray],
        slots: list[VariableSlot],
        uncertainty: UncertaintySet,
        names: list[str],
    ) -> None:
        self.coeffs = coeffs
        self.slots = slots
        self.uncertainty = uncertainty
        self.names = names
        self.sizes = [c.shape[-1] for c in coeffs]
        # flat views (n_phi, n + 1, m*m) for matrix products
        self._flat = [c.reshape(c.shape[0], c.shape[1], -1) for c in coeffs]
        # All blocks' coefficients stacked as one sparse (Σ n_phi·m², n + 1) matrix: the
        # per-update H(x) = W @ (1, x) then costs one sparse product instead of copying
        # every block's dense, mostly zero, coefficient array.
        self._W = sp.vstack(
            [sp.csr_matrix(np.moveaxis(f, 1, -1).reshape(-1, f.shape[1])) for f in self._flat],
            format="csr",
        )
        self._split = np.cumsum([0] + [f.shape[0] * f.shape[2] for f in self._flat])
        self._groups: dict[int, list[int]] = {}
        for b, m in enumerate(self.sizes):
            self._groups.setdefault(m, []).append(b)
        self._cache_x: np.ndarray | None = None
        self._cache_H: list[np.ndarray] = []
        self._cache_sign: list | None = None
        self._kernel: tuple | None = None
        self._fingerprint: str | None = None

    def kernel_data(self) -> tuple:
        """The coefficients in the layout of the compiled ellipsoid kernel (cached).

        Returns ``(data, fill)``.  ``data`` = ``(indptr, indices, coef, hoff, sizes, yoff,
        voff)``: the CSR matrix W whose
        row ``hoff[b] + e·n_phi + j`` holds the coefficients of φ_j for the e-th upper-triangle
        entry (row-major) of block b, column 0 for the constant and column i for x_i, so that
        H = W·(1, x); the block sizes; and offsets of the blocks in the kernel's flat
        m_b × m_b matrix and eigenvector buffers.  ``fill``: the same W with its non-empty
        rows grouped by column pattern, for `robustlmi.kernels.fill_h`.
        """
        if self._kernel is None:
            rows = []
            for c, m in zip(self.coeffs, self.sizes, strict=True):
                iu = np.triu_indices(m)
                upper = np.moveaxis(c[:, :, iu[0], iu[1]], (0, 1, 2), (1, 2, 0))  # (t, n_phi, n+1)
                rows.append(sp.csr_matrix(upper.reshape(-1, c.shape[1])))
            W = sp.vstack(rows, format="csr")
            W.sort_indices()
            sizes = np.asarray(self.sizes, dtype=np.int64)
            n_phi = self.uncertainty.n_phi
            self._kernel = (
                W.indptr.astype(np.int64), W.indices.astype(np.int32), W.data.astype(float),
                np.concatenate(([0], np.cumsum(n_phi * sizes * (sizes + 1) // 2))),
                sizes,
                np.concatenate(([0], np.cumsum(sizes * sizes))),
                np.concatenate(([0], np.cumsum(sizes))),
            ), _rows_by_pattern(W)
        return self._kernel

    def fingerprint(self) -> str:
        """SHA-256 of the data (coefficients, variable layout, distributions, block names).

        Two AffineLMIs with the same fingerprint define the same robust LMI; checkpoints use
        it to refuse state saved for another problem.
        """
        if self._fingerprint is None:
            h = hashlib.sha256()
            for c in self.coeffs:
                h.update(repr(c.shape).encode())
                h.update(np.ascontiguousarray(c).tobytes())
            for slot in self.slots:
                h.update(f"{slot.name}:{slot.variable.shape}:{slot.symmetric};".encode())
            h.update(repr(self.uncertainty.describe()).encode())
            h.update(repr([p.name() for p in self.uncertainty.parameters]).encode())
            h.update(repr(self.names).encode())
            self._fingerprint = h.hexdigest()
        return self._fingerprint

    def with_uncertainty(self, mapping: Mapping) -> AffineLMI:
        """The same LMI with some parameters' distributions replaced (shares the data)."""
        return AffineLMI(self.coeffs, self.slots, self.uncertainty.with_distributions(mapping),
                         self.names)

    def margins(self, margin) -> np.ndarray:
        """``margin`` checked and broadcast to one τ_b ≥ 0 per block, shape (n_blocks,).

        Parameters
        ----------
        margin : float or array_like, shape (n_blocks,)
            One margin for every block, or one per block in block order (`names`).

        Raises
        ------
        InputError
            If a margin is negative, NaN or infinite, or the sequence has the wrong length.
        """
        nb = len(self.coeffs)
        if isinstance(margin, str | bytes | bool):
            raise InputError(f"margin must be a number >= 0 or {nb} numbers (one per block); "
                             f"got {margin!r}")
        try:
            tau = np.asarray(margin, dtype=float)
        except (TypeError, ValueError) as exc:
            raise InputError(f"margin must be a number >= 0 or {nb} numbers (one per block); "
                             f"got {margin!r}") from exc
        if tau.ndim > 1 or (tau.ndim == 1 and tau.size != nb):
            raise InputError(f"margin must be a number or a sequence of {nb} numbers (one per "
                             f"block: {self.names}); got shape {tau.shape}")
        if not np.all(np.isfinite(tau)) or np.any(tau < 0):
            raise InputError(f"margin must be finite and >= 0; got {margin!r}")
        return np.broadcast_to(tau, (nb,)).copy()

    def with_margin(self, margin) -> AffineLMI:
        """The robust LMI ``F_b(x, Δ) ≺ −τ_b·I`` for every block b, as an `AffineLMI`.

        The margin is folded into the data: block b's constant coefficient F_b00 (the one of
        φ_0 = 1 and x_0 = 1) becomes ``F_b00 + τ_b·I``, so the shifted LMI
        ``F_b(x, Δ) + τ_b·I ≺ 0`` is an ordinary robust LMI with the same subgradients (9)
        and every randomized method and Monte Carlo test applies to it unchanged.  Its λ̄ is
        λ̄[F_b(x, Δ)] + τ_b (up to the rounding of one addition per diagonal entry).

        Parameters
        ----------
        margin : float or array_like, shape (n_blocks,)
            τ ≥ 0 for every block, or one τ_b per block (see `margins`).

        Returns
        -------
        AffineLMI
            ``self`` itself when every τ_b is 0 (so a zero margin changes nothing, bit for
            bit); otherwise a new AffineLMI with the same variables, uncertainty and names.
        """
        tau = self.margins(margin)
        if not np.any(tau):
            return self
        coeffs = []
        for c, t in zip(self.coeffs, tau, strict=True):
            if t:
                c = c.copy()
                c[0, 0] += t * np.eye(c.shape[-1])
            coeffs.append(c)
        return AffineLMI(coeffs, self.slots, self.uncertainty, self.names)

    # --------------------------------------------------------------- evaluation
    def _fixed_x(self, x: np.ndarray) -> list[np.ndarray]:
        """H_b(x) of shape (n_phi, m_b*m_b): the blocks' φ-coefficients at this x."""
        if self._cache_x is None or not np.array_equal(self._cache_x, x):
            H = self._W @ np.concatenate(([1.0], x))
            self._cache_H = [
                H[lo:hi].reshape(f.shape[0], -1)
                for lo, hi, f in zip(self._split[:-1], self._split[1:], self._flat, strict=True)
            ]
            self._cache_x = x.copy()
            self._cache_sign = None
        return self._cache_H

    def evaluate(self, x, deltas) -> list[np.ndarray]:
        """F_b(x, Δ_s) for every block, each of shape (S, m_b, m_b)."""
        x = self.check_x(x)
        deltas = self.uncertainty.check_deltas(deltas)
        phi = self.uncertainty.phi(deltas)
        H = self._fixed_x(x)
        return [(phi @ h).reshape(-1, m, m) for h, m in zip(H, self.sizes, strict=True)]

    def block_max_eigenvalues(self, x, deltas) -> np.ndarray:
        """Largest eigenvalue of every block for every sample, shape (S, n_blocks)."""
        x = self.check_x(x)
        deltas = self.uncertainty.check_deltas(deltas)
        S = deltas.shape[0]
        out = np.empty((S, len(self.coeffs)))
        H = self._fixed_x(x)
        for lo in range(0, S, _CHUNK):
            phi = self.uncertainty.phi(deltas[lo : lo + _CHUNK])
            for m, blocks in self._groups.items():
                stacked = np.stack([H[b] for b in blocks], axis=1)  # (n_phi, G, m*m)
                mats = np.tensordot(phi, stacked, axes=([1], [0])).reshape(-1, len(blocks), m, m)
                out[lo : lo + _CHUNK, blocks] = np.linalg.eigvalsh(mats)[..., -1]
        return out

    def feasible(self, x, deltas) -> np.ndarray:
        """Whether F(x, Δ_s) ≺ 0 for each sample, shape (S,), by an exact sign test.

        At a fixed x each block is ``H0 + Σ_k φ_k H_k``, and the Δ-dependent part
        usually has low rank r (one uncertain entry of A touches a few directions).
        Rotating onto an orthonormal basis ``[U, U⊥]`` of the range of the H_k
        leaves the U⊥ rows constant, so by the Schur complement lemma

            F ≺ 0  ⇔  F_⊥⊥ ≺ 0  and  F_UU(Δ) − F_U⊥ F_⊥⊥⁻¹ F_⊥U ≺ 0,

        where only the r × r complement depends on Δ.  The per-sample work is an
        r × r eigenvalue problem instead of an m × m one.  Blocks where this
        reduction would lose digits (F_⊥⊥ close to singular relative to the block's
        largest entry, e.g. a badly scaled block) or gain nothing (r = m) are tested
        per sample by the scaled Cholesky test of `robustlmi.definiteness`,
        which is exact to rounding even when ``eigvalsh`` of F is not; only samples
        that have already passed every other block are tested.
        """
        x = self.check_x(x)
        deltas, phi = self._finite_phi(deltas)
        if self._cache_x is None or not np.array_equal(self._cache_x, x):
            self._fixed_x(x)
        if self._cache_sign is None:
            self._cache_sign = [_schur_reduction(h.reshape(-1, m, m))
                                for h, m in zip(self._cache_H, self.sizes, strict=True)]
        ok = np.ones(deltas.shape[0], dtype=bool)
        for lo in range(0, deltas.shape[0], _CHUNK):
            ph = phi[lo : lo + _CHUNK]
            for reduced in self._cache_sign:
                if reduced is None or reduced is True:  # full test below / always holds
                    continue
                if reduced is False:  # the constant rows alone already violate F ≺ 0
                    ok[lo : lo + _CHUNK] = False
                    continue
                mats = np.tensordot(ph, reduced, axes=([1], [0]))
                ok[lo : lo + _CHUNK] &= np.linalg.eigvalsh(mats)[:, -1] < 0
        for b, reduced in enumerate(self._cache_sign):
            if reduced is None and ok.any():
                m = self.sizes[b]
                ok &= negative_definite(phi, self._cache_H[b].reshape(-1, m, m), ok)
        return ok

    def _finite_phi(self, deltas) -> tuple[np.ndarray, np.ndarray]:
        """The checked samples and their φ(Δ), refusing non-finite φ (a sign test would
        read NaN as a verdict)."""
        deltas = self.uncertainty.check_deltas(deltas)
        phi = self.uncertainty.phi(deltas)
        if not np.all(np.isfinite(phi)):
            raise InputError("the uncertainty's φ(Δ) has NaN or infinite entries (check the "
                             "Derived functions and the samples)")
        return deltas, phi

    def block_feasible(self, x, deltas, below: float = 0.0) -> np.ndarray:
        """Whether F_b(x, Δ_s) ≺ ``below``·I for every sample and block, shape (S, n_blocks).

        The exact sign test of `feasible`, block by block (each block's Δ-dependent Schur
        complement where the reduction is well conditioned, the scaled Cholesky test of
        `robustlmi.definiteness` otherwise), on the data shifted by −``below``·I: much cheaper
        than `block_max_eigenvalues` when only the sign against a threshold is wanted.
        """
        x = self.check_x(x)
        deltas, phi = self._finite_phi(deltas)
        below = float(below)
        ok = np.ones((deltas.shape[0], len(self.sizes)), dtype=bool)
        everyone = np.ones(deltas.shape[0], dtype=bool)
        for b, (h, m) in enumerate(zip(self._fixed_x(x), self.sizes, strict=True)):
            H = h.reshape(-1, m, m).copy()
            H[0] -= below * np.eye(m)
            reduced = _schur_reduction(H)
            if reduced is True or reduced is False:
                ok[:, b] = reduced
            elif reduced is None:
                ok[:, b] = negative_definite(phi, H, everyone)
            else:
                for lo in range(0, deltas.shape[0], _CHUNK):
                    mats = np.tensordot(phi[lo : lo + _CHUNK], reduced, axes=([1], [0]))
                    ok[lo : lo + _CHUNK, b] = np.linalg.eigvalsh(mats)[:, -1] < 0
        return ok

    def max_eigenvalue(self, x, deltas, *, vectors: bool = False) -> EigenResult:
        """λ̄[F(x, Δ)] over the blocks for a batch of Δ (Remark 1).

        Parameters
        ----------
        x : array_like, shape (n,)
            Decision vector.
        deltas : array_like, shape (S, p)
            Uncertainty samples.
        vectors : bool
            Also return a unit eigenvector of the maximising block per sample.
        """
        lam_blocks = self.block_max_eigenvalues(x, deltas)
        block = np.argmax(lam_blocks, axis=1)
        lam = lam_blocks[np.arange(block.size), block]
        vecs = None
        if vectors:
            deltas = self.uncertainty.check_deltas(deltas)
            vecs = [self.block_eigvec(x, d, b) for d, b in zip(deltas, block, strict=True)]
        return EigenResult(lam=lam, block=block, vectors=vecs)

    def check_block(self, block) -> int:
        """Return ``block`` as a block index in [0, n_blocks), or raise naming it."""
        if isinstance(block, bool) or not isinstance(block, int | np.integer) or not (
            0 <= block < len(self.sizes)
        ):
            raise InputError(f"block must be an index in [0, {len(self.sizes)}); got {block!r}")
        return int(block)

    def _one_phi(self, delta) -> np.ndarray:
        """φ(Δ) of exactly one Δ (shape (p,) or (1, p)), or raise."""
        deltas = self.uncertainty.check_deltas(delta, "delta")
        if deltas.shape[0] != 1:
            raise InputError(f"delta must be one Δ of length {self.uncertainty.p}; got "
                             f"{deltas.shape[0]} rows")
        return self.uncertainty.phi(deltas)[0]

    def block_eigvec(self, x, delta, block: int) -> np.ndarray:
        """Unit eigenvector of the largest eigenvalue of one block at one Δ."""
        x = self.check_x(x)
        block = self.check_block(block)
        phi = self._one_phi(delta)
        m = self.sizes[block]
        F = (phi @ self._fixed_x(x)[block]).reshape(m, m)
        _, V = np.linalg.eigh(F)
        return V[:, -1]

    def first_violated(self, x, delta) -> tuple[float, int, np.ndarray | None]:
        """Scan blocks in order; stop at the first with λ̄ ≥ 0 (Remark 1's early variant).

        Returns ``(lam, block, v)``: the first violated block's λ̄ and unit
        eigenvector, or, if no block is violated, the largest λ̄ (< 0), its block
        and ``None``.
        """
        x = self.check_x(x)
        phi = self._one_phi(delta)
        H = self._fixed_x(x)
        best, best_b = -np.inf, -1
        for b, (h, m) in enumerate(zip(H, self.sizes, strict=True)):
            w, V = np.linalg.eigh((phi @ h).reshape(m, m))
            if w[-1] >= 0:
                return float(w[-1]), b, V[:, -1]
            if w[-1] > best:
                best, best_b = float(w[-1]), b
        return best, best_b, None

    def subgradient(self, delta, block: int, v) -> np.ndarray:
        """Subgradient (9) of λ̄ at Δ: g_i = vᵀ F_i(Δ) v for the maximising block only.

        Parameters
        ----------
        delta : array_like, shape (p,)
            The uncertainty sample.
        block : int
            Index of the block where λ̄ occurs.
        v : array_like, shape (m_block,)
            Unit eigenvector of that block for λ̄.
        """
        block = self.check_block(block)
        phi = self._one_phi(delta)
        v = as_real_array("v", v)
        if v.shape != (self.sizes[block],):
            raise InputError(
                f"v must have shape ({self.sizes[block]},) for block {block}; got {v.shape}"
            )
        vv = np.outer(v, v).ravel()
        return phi @ (self._flat[block][:, 1:, :] @ vv)

    def worst_vertex(self, x) -> float:
        """Largest λ̄ over the vertices of the uncertainty box (inf-norm worst case)."""
        return float(np.max(self.max_eigenvalue(x, self.uncertainty.vertices()).lam))

    def dense(self, x, delta) -> np.ndarray:
        """The assembled block-diagonal F(x, Δ) (for checks and small problems only)."""
        from scipy.linalg import block_diag

        return block_diag(*[F[0] for F in self.evaluate(x, np.atleast_2d(delta))])


def _rows_by_pattern(W: sp.csr_matrix) -> tuple:
    """W's non-empty rows grouped by their column pattern, each group stored entry-major.

    Rows with the same columns (the same entry of a block at other grid points or other φ_j,
    typically) form one group: `robustlmi.kernels.fill_h` reads each of the group's
    entries of (1, x) once and sums every row with contiguous multiply-adds, in column order.
    """
    lengths = np.diff(W.indptr)
    rows, start, length, dstart, cstart, coef, col = [], [0], [], [0], [0], [], []
    for L in np.unique(lengths[lengths > 0]):
        same_length = np.flatnonzero(lengths == L)
        pos = W.indptr[same_length][:, None] + np.arange(L)[None, :]  # (R, L)
        patterns, which = np.unique(W.indices[pos], axis=0, return_inverse=True)
        which = which.reshape(-1)
        order = np.argsort(which, kind="stable")
        bounds = np.searchsorted(which[order], np.arange(patterns.shape[0] + 1))
        for g in range(patterns.shape[0]):
            members = order[bounds[g]:bounds[g + 1]]
            rows.append(same_length[members])
            start.append(start[-1] + members.size)
            length.append(L)
            coef.append(W.data[pos[members]].T.ravel())  # entry l of row r at l·R + r
            col.append(patterns[g])
            dstart.append(dstart[-1] + members.size * L)
            cstart.append(cstart[-1] + L)

    def cat(parts, dtype):
        return np.concatenate(parts).astype(dtype) if parts else np.zeros(0, dtype)

    rows_all = cat(rows, np.int64)
    return (rows_all, np.asarray(start, np.int64), np.asarray(length, np.int64),
            np.asarray(dstart[:-1], np.int64), np.asarray(cstart[:-1], np.int64),
            cat(coef, float), cat(col, np.int64), np.zeros(rows_all.size))


def _schur_reduction(H: np.ndarray, rtol: float = 1e-9):
    """Reduce a block ``H0 + Σ φ_k H_k`` to its Δ-dependent Schur complement.

    Returns an array (n_phi, r, r) of the complement's φ-coefficients, ``True``
    for a Δ-independent block that holds, ``False`` when the Δ-independent rows
    already violate F ≺ 0, or ``None`` when the
    reduction would be ill-conditioned (the caller then uses full eigenvalues).
    """
    m = H.shape[-1]
    scale = max(float(np.max(np.abs(H))), 1e-300)
    moving = np.concatenate(list(H[1:]), axis=1) if H.shape[0] > 1 else np.zeros((m, 0))
    if moving.size == 0 or not np.any(moving):
        return bool(np.linalg.eigvalsh(H[0])[-1] < 0)  # constant block: same for every Δ
    U, sv, _ = np.linalg.svd(moving)
    r = int(np.sum(sv > rtol * sv[0]))
    if r >= m:
        return None
    T = U  # full orthonormal basis: first r columns span the moving part
    G = np.einsum("ai,kab,bj->kij", T, H, T)
    Fkk = G[0, r:, r:]
    w = np.linalg.eigvalsh(Fkk)
    if w[-1] >= 0:
        return False
    if w[-1] > -rtol * scale:  # nearly singular: the complement would lose digits
        return None
    coupling = G[0, :r, r:]
    reduced = G[:, :r, :r].copy()
    reduced[0] -= coupling @ np.linalg.solve(Fkk, coupling.T)
    return 0.5 * (reduced + np.swapaxes(reduced, -1, -2))
