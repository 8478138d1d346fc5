"""Corke's controllers (``follow_line``, ``follow_circle``, ``move_to_pose``, ``open_loop``) as
definitions: every law of each definition gives the same numbers lowered to NumPy (the batch) and
to Python floats (row by row), on random states, times and parameters and on guard boundaries;
the bundled scenarios run the same through the NumPy engine and the generated loop.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from hybridnav.controllers.circle import FOLLOW_CIRCLE, FollowCircleParams
from hybridnav.controllers.line import FOLLOW_LINE, line_params
from hybridnav.controllers.open_loop import OPEN_LOOP, OpenLoopParams, time_table
from hybridnav.controllers.pose import MOVE_TO_POSE, MOVE_TO_POSE_NO_STOP, MoveToPoseParams
from hybridnav.data import scenario_path
from hybridnav.hybrid._defined import columns
from hybridnav.laws import TIME, lower, scalar_xp
from hybridnav.scenario import load_scenario, scenario_from_dict
from hybridnav.sim import simulate

N = 64


def _laws(definition):
    """Every law of a definition with the part it plays: ``(name, law, takes (x, z, y, p))``."""
    out = []
    for mode in definition.all_modes:
        for kind in ("flow", "lyapunov", "lyapunov_key"):
            fn = getattr(mode, kind)
            if fn is not None:
                out.append((f"{mode.name}.{kind}", fn, True))
    for tr in definition.all_transitions:
        out.append((f"{tr.reason}.margin", tr.margin, True))
        if tr.reset is not None:
            out.append((f"{tr.reason}.reset", tr.reset, True))
        out += [(f"{tr.reason}.detail.{name}", fn, True) for name, fn in tr.detail]
    if definition.goal_error is not None:
        out.append(("goal_error", definition.goal_error, True))
    if definition.initial_state is not None:
        out.append(("initial_state", definition.initial_state, False))
    return out


def assert_lowerings_agree(definition, params, x, z, t):
    """NumPy on the batch vs Python floats row by row, for every law of ``definition``.

    Parameters
    ----------
    x : array (nx, n)
    z : array (nz, n)
    t : array (n,)
        Times (read by definitions that perceive ``TIME``).
    """
    n = x.shape[1]
    for name, fn, full in _laws(definition):
        scalar = lower(fn, scalar_xp)
        if full:
            batch = columns(fn(x, z, definition.perceived({TIME.name: t}), params), n)
            rows = [columns(scalar(tuple(x[:, i].tolist()), tuple(z[:, i].tolist()),
                                   definition.perceived({TIME.name: float(t[i])}), params), 1)[0] for i in range(n)]
        else:
            batch = columns(fn(x, params), n)
            rows = [columns(scalar(tuple(x[:, i].tolist()), params), 1)[0] for i in range(n)]
        rows = np.array(rows)
        assert rows.shape == batch.shape, name
        np.testing.assert_allclose(rows, batch, rtol=1e-12, atol=1e-12, err_msg=f"{definition.type}: {name}")
        if name.endswith(".margin"):  # the guard decision itself, boundaries included
            assert np.array_equal(rows[:, 0] >= 0, batch[:, 0] >= 0), f"{definition.type}: {name}"


def _states(rng, nz=0, n=N):
    x = np.vstack([rng.uniform(-3, 3, n), rng.uniform(-3, 3, n), rng.uniform(-4, 4, n)])
    z = rng.uniform(-2, 2, (nz, n))
    return x, z


@pytest.mark.parametrize("seed", range(3))
def test_follow_line_lowerings_agree(seed):
    rng = np.random.default_rng(seed)
    line = (rng.uniform(-2, 2), rng.uniform(-2, 2), rng.uniform(-3, 3))
    params = line_params(line, rng.uniform(0.1, 2), rng.uniform(0.1, 2), rng.uniform(0.1, 2))
    x, z = _states(rng)
    x[:, 0] = (0.0, -line[2] / line[1], params.heading)  # on the line, along it
    assert_lowerings_agree(FOLLOW_LINE, params, x, z, np.zeros(N))


@pytest.mark.parametrize("speed_limit", [math.inf, 0.4])
@pytest.mark.parametrize("seed", range(2))
def test_follow_circle_lowerings_agree(seed, speed_limit):
    rng = np.random.default_rng(10 + seed)
    params = FollowCircleParams(rng.uniform(-1, 1), rng.uniform(-1, 1), rng.uniform(0.5, 2), rng.uniform(-3, 3),
                                rng.uniform(-3, 3), rng.uniform(0.5, 2), rng.uniform(0, 1), rng.uniform(0, 0.5),
                                rng.uniform(1, 5), 0.05, 0.05, speed_limit)
    x, z = _states(rng, nz=2)
    t = rng.uniform(0, 30, N)
    t[:4] = 0.0
    assert_lowerings_agree(FOLLOW_CIRCLE, params, x, z, t)


def test_follow_circle_pid_saturates_and_stops_integrating():
    """The anti-windup branch is taken (both lowerings), so the comparison above covers it."""
    params = FollowCircleParams(0.0, 0.0, 1.0, 1.0, 0.0, 1.0, 0.5, 0.0, 5.0, 0.05, 0.05, 0.4)
    x = np.array([[0.0, 5.0], [0.0, 5.0], [0.0, 0.0]])  # far behind the pursuit point: saturated
    z = np.array([[0.0, 0.0], [-1.0, -6.0]])
    v, _, integral_dot, _ = FOLLOW_CIRCLE.modes[0].flow(x, z, FOLLOW_CIRCLE.perceived({TIME.name: 0.0}), params)
    assert np.all(v == 0.4) and np.all(integral_dot == 0.0)
    assert lower(FOLLOW_CIRCLE.modes[0].flow, scalar_xp)((5.0, 5.0, 0.0), (0.0, -6.0), FOLLOW_CIRCLE.perceived({TIME.name: 0.0}),
                                                     params)[2] == 0.0


@pytest.mark.parametrize("heading_tol, direction", [(math.inf, 0.0), (0.05, 0.0), (0.3, 1.0), (0.3, -1.0)])
def test_move_to_pose_lowerings_agree(heading_tol, direction):
    rng = np.random.default_rng(20)
    params = MoveToPoseParams(rng.uniform(-2, 2), rng.uniform(-2, 2), rng.uniform(-3, 3), 0.05, heading_tol,
                              direction, 3.0, 8.0, -3.0)
    x, _ = _states(rng)
    z = rng.choice([-1.0, 1.0], (1, N))
    # guard boundaries: at the goal radius exactly (heading on the goal's), the goal bearing at
    # exactly +-pi/2 (the initial direction's interval (-pi/2, pi/2]), and at the goal itself
    x[:, 0] = (params.goal_x + 0.05, params.goal_y, params.goal_theta)
    params = params._replace(goal_radius=math.hypot(params.goal_x - x[0, 0], 0.0))
    x[:, 1] = (params.goal_x, params.goal_y - 1.0, 0.0)
    x[:, 2] = (params.goal_x, params.goal_y + 1.0, 0.0)
    x[:, 3] = (params.goal_x, params.goal_y, 0.3)
    assert_lowerings_agree(MOVE_TO_POSE, params, x, z, np.zeros(N))
    assert_lowerings_agree(MOVE_TO_POSE_NO_STOP, params, x, z, np.zeros(N))
    margin = MOVE_TO_POSE.all_transitions[0].margin(x, z, None, params)
    assert margin[0] == 0.0  # on the boundary the guard holds (margin >= 0)


def test_move_to_pose_margin_is_the_stop_rule():
    """``margin >= 0`` exactly where ``rho <= goal_radius`` and ``|theta ⊖ theta*| <= heading_tol``."""
    rng = np.random.default_rng(21)
    params = MoveToPoseParams(0.0, 0.0, 1.0, 0.5, 0.2, 0.0, 3.0, 8.0, -3.0)
    x, z = _states(rng, nz=1, n=2000)
    x[:2] *= 0.25
    x[2] = rng.uniform(0.5, 1.5, 2000)
    margin = MOVE_TO_POSE.all_transitions[0].margin(x, z, None, params)
    rule = (np.hypot(x[0], x[1]) <= 0.5) & (np.abs(np.angle(np.exp(1j * (x[2] - 1.0)))) <= 0.2)
    assert np.array_equal(margin >= 0, rule) and rule.any() and not rule.all()


@pytest.mark.parametrize("v, omega", [(0.7, -0.2), ([[0.0, 1.0], [0.5, 0.3], [1.23, -0.2]], [[1.0, 0.5]])])
def test_open_loop_lowerings_agree(v, omega):
    rng = np.random.default_rng(30)
    params = OpenLoopParams(*time_table(v), *time_table(omega))
    x, z = _states(rng)
    t = rng.uniform(0, 2, N)
    # on a table time, a hair before it and within the tolerance of it
    t[:6] = (0.5, 1.23, 1.0, 0.5 - 1e-6, 1.23 - 1e-13, 0.0)
    assert_lowerings_agree(OPEN_LOOP, params, x, z, t)


def test_open_loop_table_holds_each_value_from_its_time():
    params = OpenLoopParams(*time_table([[0.0, 1.0], [0.5, 0.3], [1.23, -0.2]]), *time_table(0.4))
    t = np.array([-1.0, 0.0, 0.49, 0.5, 0.5 - 1e-13, 1.2299, 1.23, 9.0])
    v, omega = OPEN_LOOP.modes[0].flow(None, None, OPEN_LOOP.perceived({TIME.name: t}), params)
    assert v.tolist() == [1.0, 1.0, 1.0, 0.3, 0.3, 0.3, -0.2, -0.2]
    assert np.all(omega == 0.4)


# ----------------------------------------------------------------------------- the engines
def _one_robot(controller, *, duration, integrator="rk4", limits=None):
    robot = {"name": "robot", "model": "unicycle", "radius": 0.2, "start": [0.3, -0.2, 0.5], "controller": controller}
    if limits:
        robot["limits"] = limits
    return scenario_from_dict({"version": 1, "name": "corke", "robots": [robot],
                               "sim": {"dt": 0.01, "duration": duration, "integrator": integrator}})


def _assert_same_run(a, b, tol=1e-9):
    assert [(e.t, e.source, e.target, e.reason, e.detail) for e in a.events] == \
           [(e.t, e.source, e.target, e.reason, e.detail) for e in b.events]
    assert a.n_recorded.tolist() == b.n_recorded.tolist()
    n = int(a.n_recorded[0])
    np.testing.assert_allclose(b.pose[0, 0, :n], a.pose[0, 0, :n], rtol=tol, atol=tol)
    np.testing.assert_allclose(b.controller_state[0][0, :n], a.controller_state[0][0, :n], rtol=tol, atol=tol)
    ma, mb = a.metrics[0]["robot"], b.metrics[0]["robot"]
    for key in ("reached_goal", "t_goal", "switches", "t_end", "stop_reason"):
        assert ma[key] == mb[key], key
    assert mb["path_length"] == pytest.approx(ma["path_length"], rel=tol)


def _bundled(name, duration=None):
    scenario = load_scenario(scenario_path(name))
    if duration is None:
        return scenario
    data = scenario.spec.model_dump(mode="python")
    data["sim"]["duration"] = duration
    return scenario_from_dict(data)


@pytest.mark.parametrize("name, duration", [
    ("002-follow-line", 3.0),
    ("002-follow-circle", 3.0),
    ("002-move-to-pose", None),  # to the goal (t = 6.9 s): the goal_reached event
    pytest.param("002-follow-line", None, marks=pytest.mark.slow),
    pytest.param("002-follow-circle", None, marks=pytest.mark.slow),
])
def test_bundled_scenario_numpy_and_scalar_agree(name, duration):
    scenario = _bundled(name, duration)
    _assert_same_run(simulate(scenario, backend="numpy"), simulate(scenario, backend="scalar"))


@pytest.mark.parametrize("controller, integrator", [
    ({"type": "open_loop", "v": [[0.0, 1.0], [0.5, 0.3], [1.23, -0.2]], "omega": 0.4, "period": 0.05}, "rk4"),
    ({"type": "open_loop", "v": 0.5, "omega": [[0.0, 0.0], [0.3, 1.0]]}, "exact"),
    ({"type": "move_to_pose", "goal": [2.0, 1.0, 1.0], "heading_tol": 0.05, "direction": "forward"}, "euler"),
])
def test_time_tables_and_stop_rules_numpy_and_scalar_agree(controller, integrator):
    scenario = _one_robot(controller, duration=3.0, integrator=integrator, limits={"v_max": 1.0, "omega_max": 2.0})
    _assert_same_run(simulate(scenario, backend="numpy"), simulate(scenario, backend="scalar"))


def test_follow_circle_compiled_agrees_with_numpy():
    """The one compiled check: the time read at each RK4 stage, the PID with saturation and the
    controller states in the numba-compiled loop (cached after the first run)."""
    scenario = _one_robot({"type": "follow_circle", "center": [0.5, 0.0], "radius": 1.0, "frequency": 0.3,
                           "direction": "cw", "gains": {"K_d": 0.2}}, duration=3.0, limits={"v_max": 0.8})
    _assert_same_run(simulate(scenario, backend="numpy"), simulate(scenario, backend="compiled"))
