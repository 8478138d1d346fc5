"""check_controller over every registered type with a definition, and the mutations it must catch."""

from __future__ import annotations

import math
import types

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from hybridnav.controllers import CONTROLLERS
from hybridnav.laws import scalar_xp
from hybridnav.testing import check_controller, check_lowerings, example_parameters, example_perception

DEFINED = sorted(t for t, cls in CONTROLLERS.items() if getattr(cls, "definition", None) is not None)
PARAMS = {t: example_parameters(t) for t in DEFINED}


#: Types with dozens of laws, each compiled on its own for the numba namespace (minutes): in the
#: default suite against the Python lowering (their compiled loop has its own test), all of them slow.
MANY_LAWS = {"gtg_ao_fw", "path_following_dvz"}


@pytest.mark.parametrize("controller_type", [
    pytest.param(t, marks=pytest.mark.slow) if t in MANY_LAWS else t for t in DEFINED])
def test_every_defined_controller_conforms(controller_type: str) -> None:
    check_controller(controller_type, compiled=False)


#: ... and of those, the ones whose check in Python alone takes minutes (path_following_dvz: a speed
#: solve and a corner correction per sample, on NumPy and in Python; its mutation tests below stay
#: in the default suite).
SLOW_IN_PYTHON = {"path_following_dvz"}


@pytest.mark.parametrize("controller_type", [
    pytest.param(t, marks=pytest.mark.slow) if t in SLOW_IN_PYTHON else t for t in sorted(MANY_LAWS)])
def test_controllers_with_many_laws_conform_in_python(controller_type: str) -> None:
    check_controller(controller_type, compiled=False, namespaces=[scalar_xp])


@pytest.mark.parametrize("controller_type", [
    pytest.param(t, marks=() if t == "move_to_point" else pytest.mark.slow) for t in DEFINED])
def test_every_defined_controller_conforms_compiled(controller_type: str) -> None:
    """The compiled generated loop too (numba compiles each once per machine: one in the
    default suite, the others slow)."""
    check_controller(controller_type, compiled=True)


finite = st.floats(-6.0, 6.0, allow_nan=False)


@settings(max_examples=60, deadline=None)
@given(st.lists(st.tuples(finite, finite, st.floats(-7.0, 7.0)), min_size=1, max_size=8),
       st.sampled_from(DEFINED))
def test_lowerings_agree_on_drawn_states(rows, controller_type) -> None:
    definition = CONTROLLERS[controller_type].definition
    x = np.array(rows, dtype=float)
    z = np.zeros((x.shape[0], definition.nz))
    check_lowerings(definition, PARAMS[controller_type], x, z, **example_perception(controller_type, x),
                    namespaces=[scalar_xp])


def _mutated(**functions) -> types.SimpleNamespace:
    return types.SimpleNamespace(**{**vars(scalar_xp), **functions, "name": "mutated"})


@pytest.mark.parametrize("mutation", [
    {"atan2": lambda y, x: np.arctan2(x, y)},                      # arguments swapped
    {"wrap_angle": lambda a: a},                                   # no wrapping
    {"sqrt": lambda a: a ** 0.5 * (1 + 1e-9)},                     # a little off
])
def test_a_wrong_lowering_is_caught(mutation) -> None:
    with pytest.raises(AssertionError, match="mutated lowering differs"):
        check_controller("move_to_point", compiled=False, namespaces=[_mutated(**mutation)])


@pytest.mark.parametrize("mutation", [
    {"clip": lambda a, lo, hi: max(a, lo)},                         # no upper bound (the speed states)
    {"hypot": lambda a, b: math.hypot(a, b) * (1 + 1e-9)},         # a little off (the belt's corners)
])
def test_a_wrong_lowering_of_path_following_dvz_is_caught(mutation) -> None:
    with pytest.raises(AssertionError, match="mutated lowering differs"):
        check_controller("path_following_dvz", compiled=False, samples=8, namespaces=[_mutated(**mutation)])


def test_a_wrong_generated_loop_is_caught(monkeypatch) -> None:
    from hybridnav.sim import _closed_loop

    original = _closed_loop.generate_source

    def wrong_rk4(*args, **kwargs):  # a wrong Runge-Kutta weight in the generated loop
        return original(*args, **kwargs).replace("2 * kx2_0", "3 * kx2_0")

    monkeypatch.setattr(_closed_loop, "generate_source", wrong_rk4)
    monkeypatch.setattr(_closed_loop, "_PROGRAMS", {})
    with pytest.raises(AssertionError, match="differ from NumPy"):
        check_controller("move_to_point", compiled=False)


@pytest.mark.parametrize("every, record", [(7, True), (1, False)])
def test_thinned_and_unrecorded_runs_match_the_reference(every, record) -> None:
    from hybridnav import load_scenario, simulate

    scenario = load_scenario("scenarios/002-move-to-point.yaml")
    runs = 1 if every > 1 else 3
    ref = simulate(scenario, runs=runs, every=every, record=record, backend="numpy")
    got = simulate(scenario, runs=runs, every=every, record=record, backend="scalar")
    assert got.metrics == ref.metrics
    if record:
        np.testing.assert_array_equal(got.t, ref.t)
        np.testing.assert_array_equal(got.n_recorded, ref.n_recorded)
        np.testing.assert_allclose(got.pose, ref.pose, rtol=0, atol=1e-9)
    else:  # t = 0 and each run's final sample
        np.testing.assert_allclose(got.pose[:, :, -1], ref.pose[:, :, -1], rtol=0, atol=1e-9)
