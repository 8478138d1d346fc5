"""``hybridnav verify``: verify the robots of a scenario and write ``envelope.csv``, ``verdict.json``.

Every robot is analysed through its controller's definition (the one the simulator runs,
:func:`~hybridnav.verify._automaton.definition_system`) on its robot model. Supported: the
controller types of :data:`SUPPORTED` on the ``unicycle`` and ``diffdrive`` models, with the
continuous closed loop or a sampled controller (``controller.period``: the command held between
samples), the saturations ``v_max``, ``omega_max``, the wheel-speed limit and the rate limits
``accel_max``, ``alpha_max`` (of the continuous loop), and the range ring of ``gtg_ao_fw`` (noise-free: its readings enclosed as
functions of the pose, :mod:`hybridnav.verify._ranges`); other perception than the
time and the ring, and other controller types get ``safe: null`` naming what is missing. Clearance is to the world's true shapes (circles,
polygons, segments) and the arena walls. Robots are verified one at a time: in a scene with
several robots the others are not modelled, so ``safe`` is left undecided. Each robot's
enclosure has a CPU budget (``verify.cpu_budget``, :data:`~hybridnav.scenario.
DEFAULT_CPU_BUDGET` by default); the sampled trajectories of a verdict for a controller reading a
range ring run in :func:`hybridnav.simulate` (:func:`simulator_sampler`), whose ``solve_ivp``
field would cast every ray in Python at every evaluation.
"""

from __future__ import annotations

import os
from collections.abc import Callable
from pathlib import Path
from typing import Any

from hybridnav.verify._system import Box
from hybridnav.verify._verdict import (
    METHOD,
    RobotVerdict,
    Verdict,
    verify_system,
    write_envelopes_csv,
)

__all__ = ["SUPPORTED", "scenario_verdict", "verify_scenario", "verify_scenario_to_dir"]

_ORDER = 5

#: Controller types ``hybridnav verify`` encloses.
SUPPORTED = ("move_to_point", "move_to_pose", "follow_line", "follow_circle", "reactive_limit_cycle",
             "gtg_ao_fw", "tracking_limit_cycle", "formation_follower")


def _unsupported(reason: str, horizon: float) -> RobotVerdict:
    return RobotVerdict(None, None, None, (), f"not supported: {reason}", horizon, METHOD.format(order=_ORDER))


def _horizon(scenario: Any) -> float:
    return float(scenario.spec.verify.horizon) if scenario.spec.verify is not None else 5.0


def _hints(group: Any) -> Any:
    """The enclosure hints of a controller type (charts, invariant exits), if it has any."""
    from hybridnav.verify._automaton import Hints

    controller = group.controller
    if controller.type == "reactive_limit_cycle":
        from hybridnav.verify._reactive import reactive_hints

        return reactive_hints(controller.params.obstacles.shape[0], float(controller.params.d_detect))
    if controller.type == "gtg_ao_fw":
        from hybridnav.verify._gtg import gtg_hints

        return gtg_hints()
    if controller.type == "tracking_limit_cycle":
        from hybridnav.verify._tracking import tracking_hints

        return tracking_hints(controller.params, group.controller.config.switching == "regularized")
    from hybridnav.verify._corke import CORKE_TYPES, corke_hints

    if controller.type in CORKE_TYPES:
        return corke_hints(controller.type, controller.params)
    return Hints()


def _region(scenario: Any, box: Box) -> tuple[Any, Any]:
    bounds = scenario.spec.world.bounds
    if bounds is not None:
        (x0, y0), (x1, y1) = bounds
        return (min(x0, box.lo[0]), min(y0, box.lo[1])), (max(x1, box.hi[0]), max(y1, box.hi[1]))
    return (box.lo[0] - 100.0, box.lo[1] - 100.0), (box.hi[0] + 100.0, box.hi[1] + 100.0)


#: Largest step of the simulator runs that sample a verdict's trajectories (s).
SAMPLE_DT = 0.002


def simulator_sampler(scenario: Any, index: int, horizon: float) -> Callable[[Any], tuple[Any, Any, Any]]:
    """The sampled trajectories of robots entry ``index`` run by :func:`hybridnav.simulate`: the
    robot alone, ``horizon`` long, at the scenario's step or :data:`SAMPLE_DT` if smaller
    (``stop: duration``, failed runs marked), all starts in one batch (the simulator's choice of
    engine: the generated loop for a few runs, the NumPy engine casting every run's rays at once
    for more).

    Returns
    -------
    callable
        ``sampler(poses (M, 3)) -> (min_clearance (M,), reached_goal (M,), failed (M,))``.
    """
    import dataclasses

    import numpy as np

    from hybridnav.sim import simulate

    spec = scenario.spec
    robot = spec.robots[index].model_copy(update={"count": 1})
    sim = spec.sim.model_copy(update={"dt": min(float(spec.sim.dt), SAMPLE_DT), "stop": "duration",
                                      "on_collision": "continue"})
    alone = dataclasses.replace(scenario, spec=spec.model_copy(update={"robots": [robot], "sim": sim}),
                                controllers=(scenario.controllers[index],))

    def sampler(poses: Any) -> tuple[Any, Any, Any]:
        poses = np.asarray(poses, float)
        trace = simulate(alone, runs=poses.shape[0], initial_poses=poses[:, None, :], duration=horizon,
                         record=False, on_failure="mark")
        rows = [m[robot.name] for m in trace.metrics]
        clearance = np.array([float(r["min_clearance"]) for r in rows])
        reached = np.array([bool(r.get("reached_goal")) for r in rows])
        failed = np.array([f is not None for f in trace.failure])
        return clearance, reached, failed

    return sampler


def verify_robot(scenario: Any, index: int, world: Any, *, n_split: int, horizon: float,
                 cpu_budget: float | None = None) -> RobotVerdict:
    """The verdict of robots entry ``index`` (its first copy's start); ``cpu_budget``: CPU
    seconds its enclosure may take (see :func:`verify_scenario`)."""
    from hybridnav.scenario import build_group
    from hybridnav.verify._automaton import DISTURBANCES, Unsupported, definition_system
    from hybridnav.verify._ranges import controller_ranges

    spec = scenario.spec
    robot, config = spec.robots[index], scenario.controllers[index]
    kind = getattr(config, "type", None)
    if kind not in SUPPORTED:
        return _unsupported(f"controller {kind}", horizon)
    if kind == "formation_follower":  # a sampled closed loop, enclosed sample by sample
        from hybridnav.verify._formation import verify_follower

        return verify_follower(scenario, index, world, n_split=n_split, horizon=horizon)
    group = build_group(robot, config, world, scenario.robot_names)
    period = None
    if getattr(config, "period", None) is not None:  # the simulator samples every round(period / dt) steps
        steps = int(round(config.period / spec.sim.dt))
        period = steps * float(spec.sim.dt)
    vspec = spec.verify
    half = vspec.initial_box.get(robot.name) if vspec is not None else None
    widths = [half.x, half.y, half.theta] if half is not None else [0.0, 0.0, 0.0]
    pose_box = Box.around(robot.start, widths)
    dist = vspec.disturbance.get(robot.name) if vspec is not None else None
    bounds = (dist.v, dist.omega) if dist is not None else (0.0, 0.0)
    noisy = sorted(name for name, b in (vspec.noise.get(robot.name, {}) if vspec is not None else {}).items()
                   if b > 0.0 and name in getattr(group.controller, "sensors", ()))
    if noisy:
        return _unsupported(f"a noise bound on the sensors {noisy} the controller reads (its readings are "
                            "enclosed noise-free)", horizon)
    ranges = controller_ranges(group.controller, world)
    try:
        loop = definition_system(group.controller.definition, group.controller.params, pose_box.lo, pose_box.hi,
                                 model=robot.model, model_params=group.model.params, hints=_hints(group),
                                 region=_region(scenario, pose_box), disturbance=bounds, period=period,
                                 ranges=ranges)
    except Unsupported as exc:
        return _unsupported(str(exc), horizon)
    params = dict(vspec.parameters.get(robot.name, {})) if vspec is not None else {}
    params.update({name: (-b, b) for name, b in zip(DISTURBANCES, bounds) if b > 0.0})
    unknown = sorted(set(params) - set(loop.system.parameters))
    if unknown:
        return _unsupported(f"uncertain parameters {unknown} (the definition's are "
                            f"{sorted(loop.system.parameters)})", horizon)
    v = verify_system(loop.system, Box(loop.lo, loop.hi), horizon, world=world,
                      robot_radius=float(group.model.radius), params=params, lift=loop.lift,
                      n_split=n_split, tol=1e-5, order=_ORDER, cpu_budget=cpu_budget,
                      sampler=simulator_sampler(scenario, index, horizon) if ranges is not None else None)
    reasons = [v.reason] if v.reason else []
    safe = v.safe
    several = len(spec.robots) > 1 or any(r.count > 1 for r in spec.robots)
    if several and safe is not None:
        safe = None
        reasons.append("other robots are not modelled")
    return RobotVerdict(safe, v.min_clearance_lower_bound, v.reaches_goal, v.modes_visited,
                        "; ".join(reasons) if reasons else None, horizon, v.method, v.envelope,
                        v.counterexample, v.sample_min_clearance, v.details)


def verify_scenario(scenario: Any, *, n_split: int | None = None,
                    progress: Callable[[int, int], None] | None = None,
                    cpu_budget: float | None = None) -> dict[str, RobotVerdict]:
    """Verdicts of every robot of a loaded scenario (see the module notes for what is supported).

    Parameters
    ----------
    scenario : hybridnav.scenario.Scenario
    n_split : int, optional
        Initial splits (default: ``verify.max_splits``, at most 32).
    progress : callable, optional
        Called with ``(robots entries done, robots entries)`` after each one.
    cpu_budget : float, optional
        CPU seconds each robot's enclosure may take (default: ``verify.cpu_budget``, 600 s unless
        the scenario sets it, ``null`` there for unbounded); once spent its verdict is null with
        ``"budget exhausted at t=..."``.

    Returns
    -------
    dict of str to RobotVerdict
    """
    from hybridnav.scenario import build_world

    spec = scenario.spec
    vspec = spec.verify
    horizon = _horizon(scenario)
    world = build_world(spec.world)
    splits = n_split if n_split is not None else min(32, vspec.max_splits if vspec else 32)
    if cpu_budget is None:
        from hybridnav.scenario import DEFAULT_CPU_BUDGET

        cpu_budget = vspec.cpu_budget if vspec is not None else DEFAULT_CPU_BUDGET
    from hybridnav.verify._formation import formation_verdicts

    formation = formation_verdicts(scenario, world, n_split=splits, horizon=horizon)  # followers enclosed together
    out: dict[str, RobotVerdict] = {}
    for done, robot in enumerate(spec.robots):
        if progress is not None:
            progress(done, len(spec.robots))
        out[robot.name] = formation[robot.name] if robot.name in formation else \
            verify_robot(scenario, done, world, n_split=splits, horizon=horizon, cpu_budget=cpu_budget)
    if progress is not None:
        progress(len(spec.robots), len(spec.robots))
    return out


def scenario_verdict(scenario: Any, *, progress: Callable[[int, int], None] | None = None,
                     cpu_budget: float | None = None) -> Verdict:
    """The :class:`Verdict` of a loaded scenario: every robot's and every supervisor's.

    Parameters
    ----------
    scenario : hybridnav.scenario.Scenario
    progress : callable, optional
        Called as ``progress(done, total)`` before each robots entry.
    cpu_budget : float, optional
        As in :func:`verify_scenario`.

    Returns
    -------
    Verdict
    """
    return Verdict(robots=verify_scenario(scenario, progress=progress, cpu_budget=cpu_budget),
                   horizon=_horizon(scenario),
                   method=METHOD.format(order=_ORDER), supervisors=supervisor_checks(scenario))


def verify_scenario_to_dir(scenario: Any, out_dir: str | os.PathLike[str], *,
                           progress: Callable[[int, int], None] | None = None,
                           cpu_budget: float | None = None) -> dict[str, Any]:
    """Verify a scenario and write ``envelope.csv`` and ``verdict.json`` into ``out_dir``
    (``cpu_budget`` as in :func:`verify_scenario`).

    ``envelope.csv`` holds the robots whose enclosure reached the horizon (and is absent when
    none did); each file appears complete or not at all.

    Returns
    -------
    dict
        The ``verdict.json`` document.
    """
    verdict = scenario_verdict(scenario, progress=progress, cpu_budget=cpu_budget)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    envelopes = {name: v.envelope for name, v in verdict.items()
                 if v.envelope is not None and v.envelope.complete}
    if envelopes:
        write_envelopes_csv(out / "envelope.csv", envelopes)
    doc = verdict.to_dict()
    from hybridnav.io import write_json

    write_json(out / "verdict.json", doc)
    return doc


def supervisor_checks(scenario: Any) -> dict[str, dict[str, Any]]:
    """Properties of the discrete-event supervisor of every supervised robot (``verdict.json``).

    The follower supervisor is synthesised by libFAUDES (``SupCon`` of the plant composition and
    the specification, :func:`hybridnav.des.formation.synthesize_follower_supervisor`); with
    ``supervisor.automaton: reconstructed`` the paper's 22-state reconstruction is checked against
    its own model instead. ``forbidden_reachable`` is whether the collision state is reachable in
    the closed loop.
    """
    from hybridnav.scenario import robot_copy_names

    out: dict[str, dict[str, Any]] = {}
    synthesis = None
    for robot, config in zip(scenario.spec.robots, scenario.controllers):
        if getattr(config, "type", None) != "formation_follower":
            continue
        kind = config.supervisor.automaton
        if kind == "reconstructed":
            from hybridnav.des import is_controllable, is_nonblocking, reachable
            from hybridnav.des.formation import reconstructed_model, reconstructed_supervisor

            model, sup = reconstructed_model(), reconstructed_supervisor()
            entry = {"automaton": "reconstructed", "controllable": is_controllable(model, sup),
                     "nonblocking": is_nonblocking(sup), "forbidden_reachable": reachable(sup, "q22"),
                     "states": sup.n_states, "transitions": sup.n_transitions}
        else:
            if synthesis is None:
                from hybridnav.des.formation import synthesize_follower_supervisor

                synthesis = synthesize_follower_supervisor()
            sizes = synthesis.sizes()
            entry = {"automaton": "synthesized", "controllable": bool(synthesis.controllable),
                     "nonblocking": bool(synthesis.nonblocking),
                     "forbidden_reachable": bool(synthesis.forbidden_reachable),
                     "states": sizes["supervisor_states"], "transitions": sizes["supervisor_transitions"],
                     "plant_states": sizes["plant_states"], "spec_states": sizes["spec_states"],
                     "synthesis_seconds": float(synthesis.seconds)}
        for name in robot_copy_names(robot):
            out[name] = dict(entry)
    return out
