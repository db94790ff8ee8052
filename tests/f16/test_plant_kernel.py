"""The compiled plant right-hand side (f16/aircraft/plant_kernel.py) against f16.state_derivative.

The campaigns integrate the plant through `f16.aircraft.plant_kernel.plant_rows`; the NumPy
`f16.state_derivative` is the public reference. They must agree on any state, input and
uncertainty factors of the envelope (both aerodynamic models, every factor, the elevator
factor on and off, the extrapolated table cells, above 35,000 ft, both engine regimes), and a
whole campaign through them matches the NumPy loop (tests/f16/test_simulate_reference.py).
"""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from f16 import UNCERTAIN_COEFFICIENTS, XCG_STUDY, state_derivative
from f16.aircraft.dynamics import ELEVATOR_LIMITS_DEG, THROTTLE_LIMITS
from f16.aircraft.plant_kernel import MODEL_CODES, plant_rows
from f16.aircraft.uncertainty import BOUNDS


def _random_rows(seed: int, Q: int, elevator_factor: bool):
    """States, inputs and factors spread over (and a little beyond) the envelope."""
    rng = np.random.default_rng(seed)
    x = np.column_stack([
        rng.uniform(80.0, 900.0, Q),                    # V [ft/s]: Mach up to ~0.9
        np.radians(rng.uniform(-15.0, 50.0, Q)),        # α: one extrapolated cell each side
        rng.uniform(-1.5, 1.5, Q),                      # q [rad/s]
        rng.uniform(-1.5, 1.5, Q),                      # θ [rad]
        rng.uniform(0.0, 100.0, Q),                     # power [%], both engine regimes
        rng.uniform(0.0, 50_000.0, Q),                  # h [ft], both sides of 35,000 ft
    ])
    u = np.column_stack([rng.uniform(*THROTTLE_LIMITS, Q), rng.uniform(*ELEVATOR_LIMITS_DEG, Q)])
    b = np.array([BOUNDS[name] for name in UNCERTAIN_COEFFICIENTS])
    d = rng.uniform(-1.0, 1.0, (Q, b.size)) * b
    if not elevator_factor:
        d[:, UNCERTAIN_COEFFICIENTS.index("elevator")] = 0.0
    d[rng.random(Q) < 0.2] = 0.0  # some nominal rows
    return x, u, d


@settings(max_examples=25, deadline=None)
@given(st.integers(0, 2**31 - 1), st.sampled_from(["tables", "morelli"]), st.booleans(),
       st.floats(0.2, 0.45))
def test_plant_rows_equals_state_derivative(seed, model, elevator_factor, xcg):
    x, u, d = _random_rows(seed, 257, elevator_factor)
    out = np.empty((x.shape[0], 6))
    plant_rows(x, u, d, xcg, MODEL_CODES[model], out)
    ref = state_derivative(x, u, delta=d, xcg=xcg, model=model)
    # equal to rounding, relative to each state's size over the rows: an entry that is a
    # cancellation (7.6e-4 out of terms of ~10) differs from the reference by ~1e-14, which
    # is 3e-11 of itself (seed 2,147,483,647, tables, found by CI): an entrywise rtol cannot
    # hold there
    scale = np.abs(ref).max(axis=0)
    assert np.all(np.abs(out - ref) <= 1e-12 * scale)


def test_plant_rows_at_the_table_nodes_and_departed_rows():
    """Exactly on α and δe nodes, on the 0.77 throttle kink, at 50 % power; a non-finite row
    gives non-finite derivatives (it is dropped by the campaign) instead of a bad index."""
    alpha = np.radians(np.arange(-10.0, 50.0, 5.0))
    Q = alpha.size
    x = np.column_stack([np.full(Q, 180.0), alpha, np.zeros(Q), alpha, np.full(Q, 50.0),
                         np.full(Q, 1000.0)])
    u = np.column_stack([np.full(Q, 0.77), np.linspace(-24.0, 24.0, Q)])
    d = np.zeros((Q, len(UNCERTAIN_COEFFICIENTS)))
    for model in ("tables", "morelli"):
        out = np.empty((Q, 6))
        plant_rows(x, u, d, XCG_STUDY, MODEL_CODES[model], out)
        np.testing.assert_allclose(out, state_derivative(x, u, xcg=XCG_STUDY, model=model),
                                   rtol=1e-12, atol=1e-14)
    bad = x[:3].copy()
    bad[0, 1] = np.nan
    bad[1, 5] = np.inf
    bad[2, 0] = np.nan
    out = np.empty((3, 6))
    plant_rows(bad, u[:3], d[:3], XCG_STUDY, 0, out)
    assert not np.isfinite(out[:, :3]).all(axis=1).any()
