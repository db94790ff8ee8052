"""Bad input gets a clear error naming the argument."""

import cvxpy as cp
import numpy as np
import pytest

import robustlmi as rl


def test_non_square_block_is_refused_by_cvxpy_or_us():
    X = cp.Variable((2, 3), name="X")
    with pytest.raises(ValueError, match=r"(?i)square"):
        rl.RobustLMI([X >> 0])


def test_non_symmetric_block():
    P = cp.Variable((2, 2), symmetric=True, name="P")
    A = np.array([[0.0, 1.0], [-1.0, -1.0]])
    problem = rl.RobustLMI([A.T @ P << 0])
    with pytest.raises(rl.InputError, match=r"blocks\[0\].*not symmetric"):
        problem.compile()


def test_block_not_affine_in_variables():
    x = cp.Variable(name="x")
    with pytest.raises(rl.NotAffineError, match=r"blocks\[0\] is not affine in the variables"):
        rl.RobustLMI([cp.reshape(cp.square(x), (1, 1), order="C") << 0])


def test_non_affine_uncertainty_suggests_derived():
    P = cp.Variable((2, 2), symmetric=True, name="P")
    d = cp.Parameter(name="d")
    with pytest.raises(rl.NotAffineError, match="Derived"):
        rl.RobustLMI([d * d * P << 0], {d: rl.Uniform(-1, 1)})


def test_parameter_without_distribution_or_value():
    P = cp.Variable((2, 2), symmetric=True, name="P")
    d = cp.Parameter(name="delta")
    with pytest.raises(rl.InputError, match=r"'delta'.*no distribution"):
        rl.RobustLMI([d * P << 0])


def test_wrong_blocks_and_uncertainty_types():
    with pytest.raises(rl.InputError, match="blocks"):
        rl.RobustLMI([])
    P = cp.Variable((2, 2), symmetric=True, name="P")
    with pytest.raises(rl.InputError, match="PSD constraint"):
        rl.RobustLMI([P == 0])
    with pytest.raises(rl.InputError, match="Distribution"):
        rl.RobustLMI([P << 0], {cp.Parameter(name="d"): (0, 1)})


def test_variable_attributes_other_than_symmetric():
    P = cp.Variable((2, 2), PSD=True, name="P")
    with pytest.raises(rl.InputError, match=r"'P'.*attribute"):
        rl.RobustLMI([P << np.eye(2)])


def test_deltas_shape_and_pack_errors():
    P = cp.Variable((2, 2), symmetric=True, name="P")
    d = cp.Parameter(name="d")
    problem = rl.RobustLMI([P + d * np.eye(2) << 0], {d: rl.Uniform(-1, 1)})
    aff = problem.compile()
    with pytest.raises(rl.InputError, match=r"deltas must have shape \(S, 1\)"):
        aff.evaluate(np.zeros(3), np.zeros((4, 2)))
    with pytest.raises(rl.InputError, match=r"values\['P'\] must have shape"):
        aff.pack({P: np.zeros((3, 3))})
    with pytest.raises(rl.InputError, match="no entry for variable 'P'"):
        aff.pack({})
    with pytest.raises(rl.InputError, match="n_samples"):
        rl.probability_of_feasibility(problem, np.zeros(3), 0)
    with pytest.raises(rl.InputError, match="rng"):
        rl.probability_of_feasibility(problem, np.zeros(3), 10, rng="seed")
    with pytest.raises(rl.InputError, match="margin"):
        problem.solve_nominal(margin=-1.0)


def test_nonlinear_function_of_a_parameter_is_refused():
    """cp.abs(d) is DPP-valid but not affine in d: it must not be compiled as affine."""
    X = cp.Variable((2, 2), symmetric=True, name="X")
    d = cp.Parameter(name="d")
    with pytest.raises(rl.NotAffineError, match="Derived"):
        rl.RobustLMI([X + cp.abs(d) * np.eye(2) - 0.5 * np.eye(2) << 0], {d: rl.Uniform(-1, 1)})


def test_failed_compile_is_not_cached(monkeypatch):
    P = cp.Variable((2, 2), symmetric=True, name="P")
    d = cp.Parameter(name="d")
    problem = rl.RobustLMI([P + d * np.eye(2) << 0], {d: rl.Uniform(-1, 1)})

    def reject(aff):
        raise rl.NotAffineError("rejected")

    monkeypatch.setattr(problem, "_verify", reject)
    for _ in range(2):
        with pytest.raises(rl.NotAffineError):
            problem.compile()


def test_problem_without_variables_solves_and_checks_inputs():
    d = cp.Parameter(name="d")
    problem = rl.RobustLMI([d * np.eye(2) - 2 * np.eye(2) << 0], {d: rl.Uniform(-1, 1)})
    assert problem.solve_vertices().success
    with pytest.raises(rl.InputError, match="at least one row"):
        rl.probability_of_feasibility(problem, np.empty(0), 0, samples=np.empty((0, 1)))


def test_subgradient_and_truncated_normal_arguments():
    P = cp.Variable((2, 2), symmetric=True, name="P")
    aff = rl.RobustLMI([P << 0]).compile()
    with pytest.raises(rl.InputError, match="block must be an index"):
        aff.subgradient(np.zeros(0), 5, np.ones(2))
    with pytest.raises(rl.InputError, match=r"v must have shape \(2,\)"):
        aff.subgradient(np.zeros(0), 0, np.ones(3))
    with pytest.raises(rl.InputError, match="must broadcast"):
        rl.TruncatedNormal([0, 0, 0], 1, [-1, -1], [1, 1])
