"""Conformance checks for robot models, controllers and bundled scenarios.

Public so users can check their own models: each ``check_*`` raises ``AssertionError`` with a
message naming what failed.
"""

from __future__ import annotations

import functools
import math
from typing import Any

import numpy as np

__all__ = ["check_controller", "check_lowerings", "check_robot", "check_scenario", "example_parameters",
           "example_perception", "example_scenario"]


def check_robot(model: Any, *, n: int = 7, seed: int = 0) -> None:
    """Shapes, finiteness and batch == loop of a :class:`hybridnav.robots.RobotModel`."""
    rng = np.random.default_rng(seed)
    poses = rng.uniform(-2, 2, size=(n, 3))
    x = model.initial_state(poses)
    if x.shape != (n, model.nx):
        raise AssertionError(f"initial_state shape {x.shape} != {(n, model.nx)}")
    if model.input_kind == "force":
        x[:, 3:] = rng.uniform(-0.5, 0.5, size=(n, model.nx - 3))
    u_cmd = rng.uniform(-1, 1, size=(n, 2))
    u_prev = model.initial_input(n)
    u = model.apply_limits(u_cmd, u_prev, 0.01)
    xdot = model.f(x, u)
    if xdot.shape != x.shape:
        raise AssertionError(f"f shape {xdot.shape} != {x.shape}")
    if not np.isfinite(xdot).all():
        raise AssertionError("f returned non-finite values")
    speeds = model.speeds(x, u)
    if speeds.shape != (n, 2):
        raise AssertionError(f"speeds shape {speeds.shape} != {(n, 2)}")
    for i in range(n):
        ui = model.apply_limits(u_cmd[i:i + 1], u_prev[i:i + 1], 0.01)
        np.testing.assert_allclose(ui, u[i:i + 1], rtol=0, atol=1e-12, err_msg="apply_limits: batch != loop")
        np.testing.assert_allclose(model.f(x[i:i + 1], ui), xdot[i:i + 1], rtol=0, atol=1e-12,
                                   err_msg="f: batch != loop")


def check_scenario(scenario: Any, *, runs: int = 3, duration: float | None = None, seed: int = 1) -> None:
    """Simulate a scenario and check what every architecture must satisfy.

    - shapes of the trace, finite poses;
    - seeded determinism (two identical calls agree exactly);
    - a batch of ``runs`` equals ``runs`` separate single runs with the same run ids;
    - the switch count of each robot equals its events, and every event names a known mode.
    """
    from hybridnav.sim import simulate

    a = simulate(scenario, runs=runs, seed=seed, duration=duration)
    b = simulate(scenario, runs=runs, seed=seed, duration=duration)
    M = len(scenario.robot_names)
    if a.pose.shape[:2] != (runs, M) or a.pose.shape[-1] != 3:
        raise AssertionError(f"pose shape {a.pose.shape} does not start with {(runs, M)}")
    for r in range(runs):
        n = int(a.n_recorded[r])
        if not np.isfinite(a.pose[r, :, :n]).all():
            raise AssertionError(f"run {r}: non-finite poses")
    np.testing.assert_array_equal(a.pose, b.pose, err_msg="same seed, different results")
    for r in range(runs):
        single = simulate(scenario, runs=1, seed=seed, duration=duration, run_ids=[r])
        n = int(single.n_recorded[0])
        np.testing.assert_allclose(single.pose[0, :, :n], a.pose[r, :, :n], rtol=0, atol=1e-9,
                                   err_msg=f"run {r} of a batch differs from the same run alone")
        for name in scenario.robot_names:
            m1, m2 = single.metrics[0][name], a.metrics[r][name]
            if m1["switches"] != m2["switches"] or m1["reached_goal"] != m2["reached_goal"]:
                raise AssertionError(f"run {r} robot {name}: metrics differ between batch and single run")
    for r in range(runs):
        for m, name in enumerate(a.robot_names):
            events = a.events_of(r, name)
            if len(events) != a.metrics[r][name]["switches"]:
                raise AssertionError(f"run {r} robot {name}: {len(events)} events but "
                                     f"{a.metrics[r][name]['switches']} switches")
            for e in events:
                if e.source not in a.mode_names[m] or e.target not in a.mode_names[m]:
                    raise AssertionError(f"event {e} names an unknown mode")


# ---------------------------------------------------------------------- controllers
def _parts(definition: Any) -> list[tuple[str, Any]]:
    """Every law of a definition, named for messages."""
    parts: list[tuple[str, Any]] = []
    for mode in definition.all_modes:
        for kind in ("flow", "lyapunov", "lyapunov_key"):
            fn = getattr(mode, kind)
            if fn is not None:
                parts.append((f"mode {mode.name!r} {kind}", fn))
    for stage in definition.perception:
        if stage.derive is not None:
            parts.append((f"derived stage {stage.name!r}", stage.derive))
    for tr in definition.all_transitions:
        parts.append((f"transition {tr.reason!r} margin", tr.margin))
        if tr.reset is not None:
            parts.append((f"transition {tr.reason!r} reset", tr.reset))
        for name, fn in tr.detail:
            parts.append((f"transition {tr.reason!r} detail {name!r}", fn))
    return parts


def _values(value: Any, row: bool) -> list[Any]:
    """A law's result as a flat list of values: tuples (nested) unpacked, and buffers
    (``xp.buffer``: ``(k, n)`` on NumPy, a list or an array ``(k,)`` lowered to one ``row``)."""
    if isinstance(value, (tuple, list)):
        return [v for item in value for v in _values(item, row)]
    if isinstance(value, np.ndarray) and (value.ndim == 2 or (row and value.ndim == 1)):
        return list(value)
    return [value]


def _as_rows(value: Any, n: int, row: bool = False) -> np.ndarray:
    """A law's result on ``n`` rows (columns on NumPy; one lowered ``row``) as ``(n, values)``."""
    return np.stack([np.broadcast_to(np.asarray(v, dtype=float), (n,)) for v in _values(value, row)], axis=1)


def _perception(definition: Any, x: np.ndarray, z: np.ndarray, params: Any, t: np.ndarray,
                ranges: np.ndarray | None, leader: np.ndarray | None = None) -> Any:
    """The laws' ``y`` of the sampled states ``x (n, nx)``, ``z (n, nz)`` on NumPy (derived
    stages evaluated)."""
    from hybridnav.laws import LEADER, RANGE_RING, TIME

    return definition.perceived({TIME.name: t, RANGE_RING.name: None if ranges is None else ranges.T,
                                 LEADER.name: None if leader is None else leader.T}, x.T, params, z.T)


def _row(y: Any, i: int, lists: bool = False) -> Any:
    """Row ``i`` of a NumPy ``y`` as the scalar lowerings take it: floats, tuples of floats, and
    the ring's readings (or a buffer) as an array ``(K,)`` -- as a list of floats with ``lists``,
    as the generated loop in plain Python holds them."""
    if y is None:
        return None

    def item(value: Any) -> Any:
        if isinstance(value, tuple):
            return tuple(item(v) for v in value)
        array = np.asarray(value, dtype=float)
        if array.ndim == 2:  # (K, n) readings
            return array[:, i].tolist() if lists else np.ascontiguousarray(array[:, i])
        return float(array) if array.ndim == 0 else float(array[i])

    return type(y)(*(item(v) for v in y))


def check_lowerings(definition: Any, params: Any, x: np.ndarray, z: np.ndarray, *, t: np.ndarray | None = None,
                    ranges: np.ndarray | None = None, leader: np.ndarray | None = None, namespaces: Any = None,
                    rtol: float = 1e-11, atol: float = 1e-11) -> None:
    """Every law of ``definition`` evaluated batched on NumPy agrees, row by row, with its
    lowerings to scalars.

    Parameters
    ----------
    definition : hybridnav.laws.Definition
    params : NamedTuple
        The laws' ``p``.
    x : ndarray of shape (n, nx)
        Robot states; ``z (n, nz)`` controller states.
    t : ndarray of shape (n,), optional
        Times, for definitions that perceive ``TIME`` (default: zeros).
    ranges : ndarray of shape (n, K), optional
        Range-ring readings, for definitions that perceive ``RANGE_RING``.
    leader : ndarray of shape (n, 7), optional
        The leader's state, for definitions that perceive ``LEADER``.
    namespaces : sequence of namespace, optional
        The scalar namespaces to compare with NumPy (default: plain Python floats, and numba's
        when numba imports).
    rtol, atol : float
        Tolerances of values (lowerings may differ in the last bits of transcendental functions);
        guard decisions must agree wherever ``|margin|`` exceeds ``atol``, and on a margin that is
        exactly zero the guard holds.
    """
    from hybridnav.laws import lower, numba_xp, scalar_xp

    if namespaces is None:
        namespaces = [scalar_xp]
        try:
            namespaces.append(numba_xp())
        except ImportError:  # pragma: no cover - numba is a core dependency
            pass
    n = x.shape[0]
    t = np.zeros(n) if t is None else np.asarray(t, dtype=float)
    y = _perception(definition, x, z, params, t, ranges, leader)
    for label, fn in _parts(definition):
        reference = _as_rows(fn(x.T, z.T, y, params), n)
        if label.endswith("margin"):
            on_boundary = reference[:, 0] == 0.0
            if on_boundary.any() and not (reference[on_boundary, 0] >= 0.0).all():  # pragma: no cover
                raise AssertionError(f"{definition.type}: {label}: a zero margin must hold")
        for ns in namespaces:
            compiled = getattr(ns, "name", "") == "numba"
            low = lower(fn, ns, compile=_numba_compile if compiled else None)
            for i in range(n):
                row = _as_rows(low(tuple(x[i].tolist()), tuple(z[i].tolist()), _row(y, i, lists=not compiled), params),
                               1, row=True)[0]
                ref = reference[i]
                if row.shape != ref.shape:
                    raise AssertionError(f"{definition.type}: {label}: {ns.name} lowering returns {row.size} "
                                         f"values, NumPy {ref.size}")
                close = np.isclose(row, ref, rtol=rtol, atol=atol, equal_nan=True)
                if not close.all():
                    raise AssertionError(
                        f"{definition.type}: {label}: {ns.name} lowering differs from NumPy at row {i}: "
                        f"{row.tolist()} != {ref.tolist()} (x={x[i].tolist()}, z={z[i].tolist()})")
                if label.endswith("margin") and abs(ref[0]) > atol and (row[0] >= 0.0) != (ref[0] >= 0.0):
                    raise AssertionError(f"{definition.type}: {label}: {ns.name} guard decision differs at row {i}")


def _numba_compile(fn: Any) -> Any:
    import numba

    return numba.njit(error_model="numpy")(fn)


def _boundary_states(definition: Any, params: Any, x: np.ndarray, z: np.ndarray,
                     ranges: np.ndarray | None = None,
                     leader: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray | None, np.ndarray]:
    """States on (to the last bit) each guard's boundary: bisection between sampled states of
    opposite margin sign, down to neighbouring doubles (at time 0, with the readings and leader
    of the state the margin holds at). Returns their ``x``, ``z``, readings and the rows whose
    perception they have. (Every pair is bisected at once, as rows of one NumPy evaluation: the
    laws are row by row, so each row's result is its own bisection's.)"""
    n = x.shape[0]
    y = _perception(definition, x, z, params, np.zeros(n), ranges, leader)
    transitions = definition.all_transitions
    pairs = []  # (transition, a, b): margin > 0 at a, < 0 at b
    for ti, tr in enumerate(transitions):
        m = _as_rows(tr.margin(x.T, z.T, y, params), n)[:, 0]
        pairs += [(ti, a, b) for a, b in list(zip(np.flatnonzero(m > 0), np.flatnonzero(m < 0)))[:3]]
    if not pairs:
        rows_ = np.zeros(0, dtype=np.intp)
        return np.zeros((0, x.shape[1])), np.zeros((0, z.shape[1])), None if ranges is None else ranges[:0], rows_
    which, a, b = (np.array(v, dtype=np.intp) for v in zip(*pairs))
    xa, xb, za, zb = x[a], x[b], z[a], z[b]
    readings = None if ranges is None else ranges[a]
    lead = None if leader is None else leader[a]
    for _ in range(80):
        xm, zm = (xa + xb) / 2, (za + zb) / 2
        ym = _perception(definition, xm, zm, params, np.zeros(len(pairs)), readings, lead)
        mm = np.empty(len(pairs))
        for ti in np.unique(which).tolist():
            mine = which == ti
            mm[mine] = _as_rows(transitions[ti].margin(xm.T, zm.T, ym, params), len(pairs))[mine, 0]
        holds = (mm >= 0)[:, None]
        xa, za = np.where(holds, xm, xa), np.where(holds, zm, za)
        xb, zb = np.where(holds, xb, xm), np.where(holds, zb, zm)
    def both(at_a: np.ndarray, at_b: np.ndarray) -> np.ndarray:  # per pair: the state at a, then at b
        return np.stack([at_a, at_b], axis=1).reshape(2 * len(pairs), *at_a.shape[1:])

    return both(xa, xb), both(za, zb), None if ranges is None else both(readings, readings), both(a, a)


def check_controller(controller_type: str, *, samples: int = 64, seed: int = 0, compiled: bool = True,
                     namespaces: Any = None, duration: float = 1.5) -> None:
    """Conformance of a registered controller type that has a definition.

    - every law's lowerings agree with the NumPy reference, row by row (random states and
      parameters, and states on each guard's boundary), see :func:`check_lowerings`;
    - simulating its example scenario gives the same events and (to 1e-9) poses with the NumPy
      engine, the generated loop in plain Python and, with ``compiled``, compiled by numba;
    - a batch of runs equals the runs alone, and a seed gives the same results twice
      (:func:`check_scenario`).

    The configuration class provides ``examples`` (controller entries, without ``type``) and
    ``definition``; its ``params()`` gives the laws' parameters.

    Raises
    ------
    AssertionError
        Naming the controller, the law and the row that differ.
    """
    from hybridnav.controllers import controller_config_class
    from hybridnav.scenario import build_world

    cls = controller_config_class(controller_type)
    if cls is None:
        raise AssertionError(f"no controller type {controller_type!r} is registered")
    definition = getattr(cls, "definition", None)
    if definition is None:
        raise AssertionError(f"controller type {controller_type!r} has no definition")
    examples = getattr(cls, "examples", ())
    if not examples:
        raise AssertionError(f"{cls.__name__} gives no examples to check")
    rng = np.random.default_rng(seed)
    for example in examples:
        scenario = example_scenario(controller_type, example, duration=duration)
        group = _built_group(scenario)
        world = build_world(scenario.spec.world)
        params = group.controller.params
        for trial in range(3):
            p = params if trial == 0 else _perturbed(params, rng)
            x = np.column_stack([rng.uniform(-4, 4, samples), rng.uniform(-4, 4, samples),
                                 rng.uniform(-np.pi, np.pi, samples)])
            z = rng.uniform(-2, 2, (samples, definition.nz))
            seen = _sampled_perception(group, world, x, rng)
            ranges, leader = seen["ranges"], seen["leader"]
            bx, bz, br, rows = _boundary_states(definition, p, x, z, ranges, leader)
            t = np.concatenate([_sampled_times(samples, getattr(p, "period", None), rng), np.zeros(bx.shape[0])])
            check_lowerings(definition, p, np.vstack([x, bx]), np.vstack([z, bz]), t=t,
                            ranges=None if ranges is None else np.vstack([ranges, br]),
                            leader=None if leader is None else np.vstack([leader, leader[rows]]), namespaces=namespaces)
        _compare_backends(scenario, ("scalar", "compiled") if compiled else ("scalar",))
        check_scenario(scenario, runs=2, duration=min(duration, 0.3))


def example_perception(controller_type: str, x: np.ndarray, *, seed: int = 0) -> dict[str, np.ndarray | None]:
    """Perceptions of robots at states ``x (n, nx)`` for a type's first example, as
    :func:`check_controller` draws them: the keyword arguments ``ranges`` and ``leader`` of
    :func:`check_lowerings`."""
    group, world = _example_setup(controller_type)
    return _sampled_perception(group, world, np.asarray(x, dtype=float), np.random.default_rng(seed))


@functools.lru_cache(maxsize=None)
def _example_setup(controller_type: str) -> tuple[Any, Any]:
    """The built robot group and world of a type's first example scenario (cached)."""
    from hybridnav.controllers import controller_config_class
    from hybridnav.scenario import build_world

    scenario = example_scenario(controller_type, controller_config_class(controller_type).examples[0])
    return _built_group(scenario), build_world(scenario.spec.world)


def _sampled_perception(group: Any, world: Any, x: np.ndarray, rng: np.random.Generator) -> dict[str, np.ndarray | None]:
    """``ranges (n, K)`` and ``leader (n, 7)`` of robots at ``x (n, nx)`` (``None`` for the stages
    the group's controller does not perceive): readings of its ring (:func:`_sampled_readings`);
    a leader drawn around each robot (pose, speeds, accelerations), and for a quarter of the rows
    the readings the ring measures in the example world with that leader's body in it (its echoes)."""
    from hybridnav.laws import LEADER, RANGE_RING

    stages = group.controller.definition.perception
    n = x.shape[0]
    ring = group.sensors[group.controller.sensors[0]] if group.controller.sensors else None
    ranges = _sampled_readings(ring, n, rng) if ring is not None and RANGE_RING in stages else None
    leader = None
    if LEADER in stages:
        angle = rng.uniform(-np.pi, np.pi, n)
        dist = rng.uniform(0.3, 4.0, n)
        leader = np.column_stack([x[:, 0] + dist * np.cos(angle), x[:, 1] + dist * np.sin(angle),
                                  rng.uniform(-np.pi, np.pi, n), rng.uniform(-0.6, 0.6, n), rng.uniform(-1.0, 1.0, n),
                                  rng.uniform(-0.5, 0.5, n), rng.uniform(-0.5, 0.5, n)])
        if ranges is not None:
            discs = np.column_stack([leader[:, :2], np.full(n, group.model.radius)])[:, None, :]
            measured = ring.measure(x[:, :3], world, discs=discs)
            ranges = np.where((np.arange(n) % 4 == 1)[:, None], measured, ranges)
    return {"ranges": ranges, "leader": leader}


def _sampled_times(n: int, period: float | None, rng: np.random.Generator) -> np.ndarray:
    """Times in [0, 30) s; for a sampled controller half of them sample instants (multiples of
    ``period``)."""
    t = rng.uniform(0.0, 30.0, n)
    if period is None:
        return t
    return np.where(np.arange(n) % 2 == 0, rng.integers(0, int(30.0 / period) + 1, n) * period, t)


def _sampled_readings(ring: Any, n: int, rng: np.random.Generator) -> np.ndarray:
    """Readings ``(n, K)`` of a ring: uniform up to past the maximum range, clipped to it (so a
    reading often is the maximum: nothing sensed on that ray), every fourth row sensing nothing."""
    reach = np.asarray(ring.max_range, dtype=float)
    readings = np.clip(rng.uniform(ring.min_range, 1.3 * reach, (n, reach.size)), ring.min_range, reach)
    readings[::4] = reach
    return readings


def example_scenario(controller_type: str, example: dict[str, Any], *, duration: float = 1.5) -> Any:
    """The one-robot scenario :func:`check_controller` runs an example configuration in: a
    unicycle among one circle, RK4 at dt = 0.01. A configuration class may give the robot more
    (``example_robot``, e.g. a sensor preset), another world (``example_world``) and other robots
    (``example_peers``, e.g. a leader; the checked robot stays the first, ``r``)."""
    from hybridnav.controllers import controller_config_class
    from hybridnav.scenario import scenario_from_dict

    cls = controller_config_class(controller_type)
    world = getattr(cls, "example_world", None) or {"obstacles": [{"circle": {"center": [2.5, 2.5], "radius": 0.3}}]}
    robot = {"name": "r", "start": [0.0, 0.0, 0.3], "limits": {"v_max": 1.0, "omega_max": 2.0},
             **(getattr(cls, "example_robot", None) or {}), "controller": {"type": controller_type, **example}}
    return scenario_from_dict({
        "version": 1, "name": f"check-{controller_type}", "world": world,
        "robots": [robot, *(getattr(cls, "example_peers", None) or ())],
        "sim": {"dt": 0.01, "duration": duration, "integrator": "rk4", "stop": "duration"},
    })


def example_parameters(controller_type: str) -> Any:
    """The laws' parameters of a type's first example, as the example scenario builds them."""
    from hybridnav.controllers import controller_config_class

    cls = controller_config_class(controller_type)
    return _built_group(example_scenario(controller_type, cls.examples[0])).controller.params


def _built_group(scenario: Any) -> Any:
    """The (single) robot group of a scenario as it is built (controller, sensors)."""
    from hybridnav.scenario import build_groups, build_world

    world = build_world(scenario.spec.world)
    return build_groups(scenario, world)[0]


def _perturbed(params: Any, rng: np.random.Generator) -> Any:
    values = {}
    for name, value in params._asdict().items():
        values[name] = value * float(rng.uniform(0.5, 2.0)) if isinstance(value, float) and math.isfinite(value) \
            else value
    return type(params)(**values)


def _compare_backends(scenario: Any, backends: tuple[str, ...], runs: int = 3) -> None:
    from hybridnav.sim import simulate

    rng = np.random.default_rng(1)
    starts = np.array([robot.start for robot in scenario.spec.robots], dtype=float)
    poses = np.repeat(starts[None], runs, axis=0)  # (runs, M, 3): the checked robot drawn, its peers at their starts
    poses[:, 0] = np.column_stack([rng.uniform(-1, 1, runs), rng.uniform(-1, 1, runs), rng.uniform(-3, 3, runs)])
    reference = simulate(scenario, runs=runs, initial_poses=poses, backend="numpy", on_failure="mark")
    ref_events = [(e.run, e.t, e.source, e.target, e.reason, e.detail) for e in reference.events]
    for backend in backends:
        other = simulate(scenario, runs=runs, initial_poses=poses, backend=backend, on_failure="mark")
        events = [(e.run, e.t, e.source, e.target, e.reason, e.detail) for e in other.events]
        if events != ref_events:
            raise AssertionError(f"{scenario.name}: events of backend {backend!r} differ from NumPy's:\n"
                                 f"{events[:5]}\n{ref_events[:5]}")
        if other.pose.shape != reference.pose.shape:
            raise AssertionError(f"{scenario.name}: backend {backend!r} records {other.pose.shape[2]} samples, "
                                 f"NumPy {reference.pose.shape[2]}")
        worst = float(np.abs(other.pose - reference.pose).max(initial=0.0))
        if not worst <= 1e-9:
            raise AssertionError(f"{scenario.name}: poses of backend {backend!r} differ from NumPy's by {worst:.3g}")
        for run in range(runs):
            a, b = other.metrics[run]["r"], reference.metrics[run]["r"]
            for key in ("switches", "reached_goal", "collided", "stop_reason", "t_goal", "t_end"):
                if a[key] != b[key]:
                    raise AssertionError(f"{scenario.name}: run {run} {key} of backend {backend!r}: {a[key]} != {b[key]}")
