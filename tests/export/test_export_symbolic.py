"""The symbolic lowering agrees with the NumPy one, law by law, on random states."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from hybridnav.laws import TIME, lower
from hybridnav.laws.symbolic import Expr, apply, const, evaluate, symbolic_xp, var

SCENARIOS = Path(__file__).resolve().parents[2] / "scenarios"

OPEN_LOOP = {
    "version": 1, "name": "open-loop-table",
    "robots": [{"name": "r1", "model": "unicycle", "start": [0.0, 0.0, 0.0],
                "controller": {"type": "open_loop", "v": [[0.0, 0.3], [0.5, -0.2]], "omega": 0.4}}],
}


def _controllers():
    """(label, controller, model) of one robot per ported type."""
    from hybridnav.scenario import build_world, load_scenario
    from hybridnav.scenario._build import build_group

    sources = [SCENARIOS / f"{name}.yaml" for name in (
        "000-reactive-limit-cycle", "001-tracking-hard", "001-tracking-regularized", "002-move-to-point",
        "002-move-to-pose", "002-follow-line", "002-follow-circle")] + [OPEN_LOOP]
    out = []
    for source in sources:
        scenario = load_scenario(source)
        robot, config = scenario.spec.robots[0], scenario.controllers[0]
        group = build_group(robot, config, build_world(scenario.spec.world), scenario.robot_names)
        out.append(pytest.param(group.controller, id=scenario.name))
    return out


def _tuple(v):
    return v if isinstance(v, tuple) else (v,)


def _states(controller, rng, n=400):
    """Random poses around the scene, and controller states the definition can be in (its
    initial state and every reset's result, from random poses)."""
    d = controller.definition
    x = np.stack([rng.uniform(-2.0, 11.0, n), rng.uniform(-3.0, 3.0, n), rng.uniform(-4.0, 4.0, n)])
    p = controller.params
    pool = []
    if d.nz:
        init = d.initial_state
        pool.append(np.stack(np.broadcast_arrays(*_tuple(init(x, p)), x[0])[:-1]) if init else np.zeros((d.nz, n)))
        for tr in d.all_transitions:
            if tr.reset is not None:
                t = _time(d, n, rng)
                y = d.perceived({TIME.name: t}) if t is not None else None
                z = np.stack(np.broadcast_arrays(*_tuple(tr.reset(x, pool[0], y, p)), x[0])[:-1])
                pool.append(z)
        pool_all = np.concatenate(pool, axis=1)
        z = pool_all[:, rng.integers(0, pool_all.shape[1], n)]
        z = z + np.where(np.isin(np.arange(d.nz), _integrated(controller))[:, None], rng.normal(0, 0.3, (d.nz, n)), 0.0)
    else:
        z = np.zeros((0, n))
    return x, z


def _integrated(controller):
    return [k for k, name in enumerate(controller.definition.state_names) if name in ("speed_integral", "range_filter")]


def _time(definition, n, rng):
    return rng.uniform(0.0, 20.0, n) if TIME in definition.perception else None


def _laws(definition):
    for mode in definition.all_modes:
        if mode.flow is not None:
            yield f"flow {mode.name}", mode.flow
    for tr in definition.all_transitions:
        yield f"margin {tr.reason}", tr.margin
        if tr.reset is not None:
            yield f"reset {tr.reason}", tr.reset


@pytest.mark.parametrize("controller", _controllers())
def test_symbolic_lowering_evaluates_as_numpy(controller):
    rng = np.random.default_rng(3)
    d = controller.definition
    x, z = _states(controller, rng)
    t = _time(d, x.shape[1], rng)
    names_x, names_z = ("x", "y", "theta"), d.state_names
    env = {**dict(zip(names_x, x)), **dict(zip(names_z, z)), "t": t}
    xs, zs = tuple(var(n) for n in names_x), tuple(var(n) for n in names_z)
    ys = d.perceived({TIME.name: var("t")}) if t is not None else None
    checked = 0
    for label, fn in _laws(d):
        expected = _tuple(fn(x, z, d.perceived({TIME.name: t}) if t is not None else None, controller.params))
        got = _tuple(lower(fn, symbolic_xp)(xs, zs, ys, controller.params))
        assert len(got) == len(expected), label
        for k, (e, g) in enumerate(zip(expected, got)):
            value = np.broadcast_to(np.asarray(evaluate(g, env), dtype=float), x.shape[1:])
            np.testing.assert_allclose(value, np.broadcast_to(np.asarray(e, dtype=float), x.shape[1:]),
                                       rtol=1e-9, atol=1e-9, err_msg=f"{d.type}: {label}[{k}]")
            checked += 1
    if d.initial_state is not None:
        expected = _tuple(d.initial_state(x, controller.params))
        got = _tuple(lower(d.initial_state, symbolic_xp)(xs, controller.params))
        for e, g in zip(expected, got):
            np.testing.assert_allclose(np.broadcast_to(evaluate(g, env), x.shape[1:]),
                                       np.broadcast_to(e, x.shape[1:]), rtol=1e-9, atol=1e-9)
    assert checked >= 1


def test_constants_fold_and_shared_subexpressions_stay_shared():
    x = var("x")
    assert apply("add", 2.0, 3.0) is const(5.0)
    assert 0.0 * x is const(0.0) and (x + 0.0) is x and (1.0 * x) is x
    d = symbolic_xp.hypot(x - 1.0, 2.0)
    assert symbolic_xp.hypot(x - 1.0, 2.0) is d  # hash-consed: built twice, one node
    assert symbolic_xp.where(True, x, d) is x
    assert symbolic_xp.minimum(x, math.inf) is x and symbolic_xp.clip(x, -math.inf, math.inf) is x


def test_python_branch_on_a_symbolic_value_is_a_clear_error():
    with pytest.raises(TypeError, match="xp.where"):
        bool(var("x") > 0.0)


def test_wrap_angle_and_where_evaluate_like_numpy():
    a = np.linspace(-12.0, 12.0, 1001)
    w = symbolic_xp.wrap_angle(var("a"))
    np.testing.assert_allclose(evaluate(w, {"a": a}), np.arctan2(np.sin(a), np.cos(a)), atol=1e-12)
    piece = symbolic_xp.where(var("a") > 0.0, var("a"), -2.0 * var("a"))
    assert isinstance(piece, Expr) and piece.op == "ite"
    np.testing.assert_array_equal(evaluate(piece, {"a": a}), np.where(a > 0, a, -2 * a))


def test_a_wrong_symbolic_function_is_caught():
    """The comparison above is not vacuous: a namespace whose wrap_angle forgets to wrap gives
    another heading command on random states."""
    import types

    from hybridnav.controllers.point import MOVE_TO_POINT, MoveToPointParams

    broken = types.SimpleNamespace(**{**vars(symbolic_xp), "wrap_angle": lambda a: a, "name": "symbolic-broken"})
    p = MoveToPointParams(2.0, 1.5, 0.1, 0.5, 4.0)
    rng = np.random.default_rng(0)
    x = np.stack([rng.uniform(-3, 3, 200), rng.uniform(-3, 3, 200), rng.uniform(-4, 4, 200)])
    env = dict(zip(("x", "y", "theta"), x))
    flow = MOVE_TO_POINT.modes[0].flow
    symbols = (var("x"), var("y"), var("theta"))
    expected = flow(x, None, None, p)[1]
    good = evaluate(lower(flow, symbolic_xp)(symbols, (), None, p)[1], env)
    bad = evaluate(lower(flow, broken)(symbols, (), None, p)[1], env)
    np.testing.assert_allclose(good, expected, rtol=1e-12)
    assert not np.allclose(bad, expected)
