"""The wheel-speed saturation of a differential drive as pieces (verify/_automaton.py): each
piece's input is the simulator's wheel law wherever the piece's invariant holds, and the pieces
cover every input the caps let through."""

from __future__ import annotations

import numpy as np

from hybridnav.laws import numpy_xp
from hybridnav.robots import ModelParams, wheel_limits
from hybridnav.verify._automaton import _WHEEL_PIECES, _wheel_pieces_apply, wheel_piece_input, wheel_piece_margin

ROBOT = ModelParams(v_max=1.0, omega_max=2.0, wheel_radius=0.05, track=0.3, wheel_speed_max=20.0)


def test_wheel_pieces_are_the_wheel_law_on_their_invariants() -> None:
    assert _wheel_pieces_apply(ROBOT)
    rng = np.random.default_rng(3)
    v = rng.uniform(-ROBOT.v_max, ROBOT.v_max, 4000)
    omega = rng.uniform(-ROBOT.omega_max, ROBOT.omega_max, 4000)
    v[:8], omega[:8] = [1.0, 1.0, -1.0, -1.0, 0.8, 0.0, 1.0, -1.0], [2.0, -2.0, 2.0, -2.0, 0.0, 0.0, 0.0, 0.0]
    want_v, want_omega = (np.asarray(a) for a in wheel_limits(v, omega, ROBOT))
    covered = np.zeros(v.shape, bool)
    for piece in _WHEEL_PIECES:
        inside = np.asarray(wheel_piece_margin(v, omega, piece, ROBOT, numpy_xp)) >= 0.0
        got_v, got_omega = wheel_piece_input(v, omega, piece, ROBOT, numpy_xp)
        got_v = np.broadcast_to(np.asarray(got_v, float), v.shape)
        np.testing.assert_allclose(got_v[inside], want_v[inside], atol=1e-12, err_msg=str(piece))
        np.testing.assert_allclose(np.broadcast_to(got_omega, v.shape)[inside], want_omega[inside], atol=1e-12)
        covered |= inside
    assert covered.all()
    saturated = np.asarray(wheel_piece_margin(v, omega, 0, ROBOT, numpy_xp)) < 0.0
    assert 0.1 < saturated.mean() < 0.9  # both kinds of input are drawn


def test_wheel_pieces_only_within_the_wheels_own_clips() -> None:
    assert not _wheel_pieces_apply(ModelParams(v_max=1.2, omega_max=2.0, wheel_radius=0.05, track=0.3,
                                               wheel_speed_max=20.0))
    assert not _wheel_pieces_apply(ModelParams(omega_max=2.0, wheel_radius=0.05, track=0.3, wheel_speed_max=20.0))


def test_the_soundness_scene_starts_with_the_faster_wheel_at_its_limit() -> None:
    """The automaton of tests/verify/test_soundness_simulate.py's ``move_to_point_wheels``: wheel
    pieces in every moving location, the start in ``v_max+, wheels+``, and no location with the
    speed held at ``v_max = R w_max`` and the wheels free (there only at ``omega = 0``)."""
    from envelope_checks import soundness_scenario
    from test_soundness_simulate import CASES

    from hybridnav.scenario import build_group, build_world, scenario_from_dict
    from hybridnav.verify._automaton import definition_system
    from hybridnav.verify._scenario import _hints

    sc = scenario_from_dict(soundness_scenario(CASES["move_to_point_wheels"], 0.002))
    robot = sc.spec.robots[0]
    group = build_group(robot, sc.controllers[0], build_world(sc.spec.world), sc.robot_names)
    start = np.asarray(robot.start, float)
    half = np.asarray(CASES["move_to_point_wheels"]["half"])
    loop = definition_system(group.controller.definition, group.controller.params, start - half, start + half,
                             model="diffdrive", model_params=group.model.params, hints=_hints(group))
    names = {m.name for m in loop.system.modes}
    assert loop.system.initial_mode == "move_to_point:v_max+,wheels+"
    assert {"move_to_point", "move_to_point:wheels+", "move_to_point:wheels-", "move_to_point:v_max-,wheels-"} <= names
    assert "move_to_point:v_max+" not in names and "move_to_point:v_max-" not in names
