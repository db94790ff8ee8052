"""Plants: python-control interop, signal names, coercion, and the module layering."""

import ast
from pathlib import Path

import numpy as np
import pytest
from lpv_helpers import random_plant

import robustlmi as rl
from robustlmi.lpv import GeneralizedPlant, GriddedPlant, as_gridded, as_plant

control = pytest.importorskip("control")


def _labelled(plant):
    B = np.hstack([plant.B1, plant.B2])
    C = np.vstack([plant.C1, plant.C2])
    D = np.block([[plant.D11, plant.D12], [plant.D21, plant.D22]])
    return control.ss(plant.A, B, C, D, inputs=["w1", "w2", "f"], outputs=["z1", "z2", "m"])


def test_from_statespace_with_nmeas_ncon_matches_the_partition():
    plant = random_plant(3, 3, 2, 1, 2, 1, d11=0.2, d22=0.3)
    sys = _labelled(plant)
    got = GeneralizedPlant.from_statespace(sys, nmeas=1, ncon=1)
    same = GeneralizedPlant.from_statespace(sys, n_d=2, n_u=1, n_e=2, n_y=1)
    for name in rl.lpv.plant.MATRIX_NAMES:
        assert np.array_equal(getattr(got, name), getattr(plant, name))
        assert np.array_equal(getattr(same, name), getattr(plant, name))
    assert got.d_names == ("w1", "w2") and got.u_names == ("f",)
    assert got.e_names == ("z1", "z2") and got.y_names == ("m",)
    back = got.to_statespace()
    assert list(back.input_labels) == ["w1", "w2", "f"]
    assert np.allclose(back.D, sys.D)


def test_generic_python_control_labels_become_d_u_e_y():
    plant = random_plant(4, 3, 2, 1, 2, 1)
    sys = control.ss(plant.A, np.hstack([plant.B1, plant.B2]), np.vstack([plant.C1, plant.C2]),
                     np.block([[plant.D11, plant.D12], [plant.D21, plant.D22]]))
    got = as_plant(sys, nmeas=1, ncon=1)
    assert got.input_names == ("d[0]", "d[1]", "u[0]")
    assert got.output_names == ("e[0]", "e[1]", "y[0]")


def test_as_gridded_accepts_every_form():
    plant = random_plant(5, 3, 2, 1, 2, 1)
    sys = _labelled(plant)
    assert as_gridded(plant).n_points == 1
    assert as_gridded(sys, nmeas=1, ncon=1).plants[0].nominal.y_names == ("m",)
    grid = as_gridded([sys, sys], nmeas=1, ncon=1)
    assert grid.n_points == 2 and np.array_equal(grid.points[:, 0], [0.0, 1.0])
    gp = GriddedPlant([[0.0], [1.0]], [plant, plant])
    assert as_gridded(gp) is gp


def test_refusals_name_the_argument():
    plant = random_plant(6, 3, 2, 1, 2, 1)
    sys = _labelled(plant)
    with pytest.raises(rl.InputError, match="give nmeas= and ncon="):
        as_gridded(sys)
    with pytest.raises(rl.InputError, match=r"nmeas must be an integer in \[0, 2\]"):
        as_plant(sys, nmeas=5, ncon=1)
    with pytest.raises(rl.InputError, match="continuous-time"):
        as_plant(control.ss(plant.A, sys.B, sys.C, sys.D, dt=0.1), nmeas=1, ncon=1)
    with pytest.raises(rl.InputError, match="nmeas=2 does not match"):
        as_plant(plant, nmeas=2)
    with pytest.raises(rl.InputError, match=r"plants\[1\] must be a GeneralizedPlant"):
        as_gridded([plant, "x"])
    with pytest.raises(rl.InputError, match="input_names must have 3 entries"):
        plant.replace().__class__(**plant.matrices(), input_names=("a",))


def test_replace_and_uncertain_at_keep_names():
    plant = as_plant(_labelled(random_plant(7, 3, 2, 1, 2, 1)), nmeas=1, ncon=1)
    assert plant.replace(D22=[[0.5]]).input_names == plant.input_names
    unc = rl.lpv.UncertainPlant(plant, [{"A": np.eye(3)}])
    assert unc.at([0.3]).output_names == plant.output_names
    assert np.allclose(unc.at([0.3]).A, plant.A + 0.3 * np.eye(3))


# The layering of robustlmi.lpv: each module may import only earlier ones, never later.
ORDER = ["plant", "parametric", "conditioning", "synthesis", "oracle", "reconstruction", "riccati",
         "controller", "closedloop", "analysis", "continuum", "design"]
LEAVES = {"norms": {"plant"}, "example_plants": {"plant", "parametric"}, "interpolation": set(),
          "lyapunov": set()}


def _relative_imports(path: Path):
    tree = ast.parse(path.read_text(encoding="utf-8"))
    found = []
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom) and node.level == 1 and node.module:
            found.append((node.module.split(".")[0], node.col_offset))
    return found


def test_imports_run_one_way_and_none_is_deferred():
    package = Path(rl.lpv.__file__).parent
    for path in package.glob("*.py"):
        name = path.stem
        if name == "__init__":
            continue
        for module, col in _relative_imports(path):
            assert col == 0, f"{name} defers the import of .{module} into a function"
            if name in LEAVES:
                assert module in LEAVES[name], f"{name} imports .{module}"
            elif module in ORDER:
                assert ORDER.index(module) < ORDER.index(name), f"{name} imports later .{module}"
            else:
                assert module in LEAVES, f"{name} imports unknown .{module}"
