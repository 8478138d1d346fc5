"""The charts of Corke's laws (``verify/_corke.py``): inverse maps, the push-forward of the
definition's flow in every saturation piece, and what they prove on the bundled scenarios."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from envelope_checks import assert_poses_inside
import hybridnav

from hybridnav.robots import ModelParams
from hybridnav.scenario import load_scenario
from hybridnav.verify import verify_scenario
from hybridnav.verify._automaton import ChartHint, _check_chart, definition_system
from hybridnav.verify._corke import corke_hints
from hybridnav.xp import numpy_namespace as nxp

SCENARIOS = Path(__file__).resolve().parents[2] / "scenarios"


def _controller(kind: str):
    from hybridnav.controllers.circle import FollowCircleConfig
    from hybridnav.controllers.line import FollowLineConfig
    from hybridnav.controllers.point import MoveToPointConfig
    from hybridnav.controllers.pose import MoveToPoseConfig

    config = {
        "move_to_point": MoveToPointConfig(type="move_to_point", goal=[2.0, 1.0], goal_radius=0.05),
        "move_to_pose": MoveToPoseConfig(type="move_to_pose", goal=[2.0, 1.0, 0.5], goal_radius=0.05),
        "follow_line": FollowLineConfig(type="follow_line", line=[1.0, -2.0, 4.0], speed=0.5),
        "follow_circle": FollowCircleConfig(type="follow_circle", center=[1.0, 1.0], radius=1.5, frequency=0.1),
    }[kind]
    return config.definition, config.params()


@pytest.mark.parametrize("kind", ["move_to_point", "move_to_pose", "follow_line", "follow_circle"])
def test_chart_inverts_and_carries_the_flow_in_every_saturation_piece(kind: str) -> None:
    definition, params = _controller(kind)
    robot = ModelParams(v_max=0.4, omega_max=0.7)
    lo, hi = (-1.0, -0.5, 0.3), (-0.9, -0.4, 0.35)
    loop = definition_system(definition, params, lo, hi, model_params=robot, hints=corke_hints(kind))
    charted = [m for m in loop.system.modes if m.chart is not None]
    assert len(charted) == 9  # free / +limit / -limit for v_max and omega_max
    rng = np.random.default_rng(1)
    n = loop.system.n
    z = tuple([rng.uniform(-2, 2, 50), rng.uniform(-2, 2, 50), rng.uniform(-3, 3, 50)]
              + [rng.normal(size=50) for _ in range(n - 3)])
    p = dict(loop.system.parameters)
    for mode in charted:
        back = mode.chart.from_chart(mode.chart.to_chart(z, p, nxp), p, nxp)
        for a, b in zip(z, back):
            np.testing.assert_allclose(np.broadcast_to(b, (50,)), a, atol=1e-9)
    # a wrong field is refused (the check every location's chart passes at build time)
    mode = charted[0]
    wrong = lambda w, p, xp: tuple(1.1 * np.asarray(c) for c in mode.field(w, p, xp))  # noqa: E731
    region = (np.array([-3.0, -3.0]), np.array([3.0, 3.0]))
    with pytest.raises(ValueError, match="push-forward"):
        _check_chart(mode.chart, wrong, mode.output_field, p, region, kind, loop.system.n)


def test_chart_hint_takes_a_field_or_a_command_and_motion() -> None:
    hint = corke_hints("follow_line").chart("follow_line", None)
    with pytest.raises(ValueError, match="either field"):
        ChartHint(hint.chart)
    with pytest.raises(ValueError, match="either field"):
        ChartHint(hint.chart, field=lambda w, p, xp: w, command=hint.command, motion=hint.motion)


def test_bundled_move_to_point_is_enclosed_from_its_saturated_start() -> None:
    """Both inputs are beyond their limits at the start (v = 32 m/s, omega = 6.3 rad/s commanded):
    the set starts in the piece of both and is enclosed in the chart into ``at_goal`` (the entry
    sets pass between the saturation pieces in the chart, which the unstable heading error near
    the goal needs: K_v = 8 > K_h = 4); the simulated run (dt 0.01, within its switching delay of
    2 dt v_max, 2 dt omega_max) stays inside."""
    sc = load_scenario(SCENARIOS / "002-move-to-point.yaml")
    verdict = verify_scenario(sc)["robot"]
    env = verdict.envelope
    assert verdict.safe is True and verdict.reaches_goal is True, verdict.reason
    assert env.complete and 4.8 <= env.goal_time <= 4.9  # the simulated run arrives at 4.81 s
    trace = hybridnav.simulate(sc)
    assert_poses_inside("002-move-to-point", trace, env, np.array([0.02, 0.02, 0.04]))


def test_output_boxes_keep_the_correlation_of_a_chart_set() -> None:
    """The heading ``theta = phi - alpha`` of the goal-polar chart, from a parallelepiped whose
    ``alpha`` and ``phi`` move together: the mean-value output box holds every sampled state's
    image and is far narrower in heading than the natural image of the chart box."""
    from hybridnav.verify._integrate import LohnerSet
    from hybridnav.verify._interval import IVal
    from hybridnav.verify._reach import _convert, _Model

    definition, params = _controller("move_to_point")
    loop = definition_system(definition, params, (0.0, 0.0, 0.2), (0.1, 0.1, 0.3),
                             hints=corke_hints("move_to_point"))
    mode = next(m for m in loop.system.modes if m.chart is not None)
    fixed = {k: IVal.raw(np.asarray(v), np.asarray(v)) for k, v in loop.system.parameters.items()}
    model = _Model(loop.system, mode, fixed, ())
    # (rho, alpha, phi): a thin set along alpha = phi (the heading phi - alpha nearly fixed)
    center = np.array([[2.0, 0.1, 0.5]])
    A = np.array([[[1.0, 0.0, 0.0], [0.0, 1.0, 1e-3], [0.0, 1.0, -1e-3]]]) / np.array([1.0, 2 ** 0.5, 2 ** 0.5])
    r_lo, r_hi = np.full((1, 3), -0.05), np.full((1, 3), 0.05)
    sets = LohnerSet(center, A, r_lo, r_hi)
    lo, hi = sets.box()
    out_lo, out_hi = model.output_boxes(sets, lo, hi)
    nat_lo, nat_hi = _convert(model.to_output, lo, hi)
    assert nat_hi[0, 2] - nat_lo[0, 2] > 0.14  # the widths of alpha and phi added
    assert out_hi[0, 2] - out_lo[0, 2] < 2e-4
    assert np.all(out_lo >= nat_lo) and np.all(out_hi <= nat_hi)
    rng = np.random.default_rng(0)
    r = rng.uniform(-0.05, 0.05, (400, 3))
    r[:8] = np.array([[a, b, c] for a in (-0.05, 0.05) for b in (-0.05, 0.05) for c in (-0.05, 0.05)])
    w = center + r @ A[0].T
    z = np.stack(mode.chart.from_chart(tuple(w.T), dict(loop.system.parameters), nxp), axis=1)
    assert np.all(z >= out_lo[0]) and np.all(z <= out_hi[0])


@pytest.mark.parametrize("gains", [(0.5, 1.0), (0.1, 2.0)])  # under-damped, over-damped at speed 0.8
def test_line_chart_makes_the_linear_part_a_contraction_of_boxes(gains: tuple[float, float]) -> None:
    """At the line the ``follow_line`` chart's field has the Jacobian ``[[a, c], [disc / (4 c),
    a]]`` in ``(w_d, w_e)`` (``a = -K_h / 2``): its box log-norm ``a + |c|`` is negative where
    that of ``(d, e)``, ``max(v, -K_h + K_d)``, is not; an uncertain gain takes its midpoint."""
    from hybridnav.verify._corke import _line_basis
    from hybridnav.verify._interval import IVal

    K_d, K_h = gains
    hint = corke_hints("follow_line").chart("follow_line", None)
    p = {"a": 0.0, "b": 1.0, "c": -1.0, "norm": 1.0, "heading": 0.0, "speed": 0.8, "K_d": K_d, "K_h": K_h,
         "v_max": 1.0}

    def field(w: np.ndarray) -> np.ndarray:
        return np.array(hint.motion(tuple(w), hint.command(tuple(w), p, nxp), p, nxp)[1:3], float)

    on_line = np.array(hint.chart.to_chart((2.0, 1.0, 0.0), p, nxp), float)
    step = 1e-6
    J = np.column_stack([(field(on_line + step * e) - field(on_line - step * e)) / (2 * step)
                         for e in np.eye(3)[1:]])
    a = -K_h / 2
    np.testing.assert_allclose(np.diag(J), [a, a], atol=1e-6)
    assert a + abs(J[0, 1]) < 0 and a + abs(J[1, 0]) < 0
    assert np.isclose(J[0, 1] * J[1, 0], (K_h ** 2 - 4 * 0.8 * K_d) / 4, atol=1e-6)
    uncertain = dict(p, K_h=IVal(K_h - 0.1, K_h + 0.1))
    assert _line_basis(uncertain) == _line_basis(p)


def test_saturation_margins_read_the_chart_coordinates_of_a_chart_set() -> None:
    """A piece's margin on a chart box reads the box's own chart coordinates (``ChartPoint``), not
    the chart of its output image (a box of ``x, y`` holding the annular sector, converted back:
    wider in ``rho`` and ``alpha``): no wider than the round trip's, here under a fifth of it, and
    it still holds every sampled state's margin."""
    from hybridnav.verify._reach import _comps, _Engine, _Options

    definition, params = _controller("move_to_point")
    loop = definition_system(definition, params, (0.0, 0.0, 0.2), (0.1, 0.1, 0.3),
                             model_params=ModelParams(v_max=0.4, omega_max=0.7), hints=corke_hints("move_to_point"))
    engine = _Engine(loop.system, {}, _Options(5, "hybrid_bounding", 0.2, 1e-5, 1e-5, 0.005, 4, 32, 4, False, None))
    source = next(m.name for m in loop.system.modes if m.chart is not None and "v_max+" in m.name
                  and "omega" not in m.name.split("v_max+")[1])
    edge = next(e for e in engine.edges if e.tr.source == source and e.tr.reason == "input_unsaturated")
    model = edge.model
    lo, hi = np.array([[0.55, -0.3, 1.0]]), np.array([[0.65, 0.3, 1.6]])  # (rho, alpha, phi), v = K_v rho near v_max
    in_chart = edge.on_chart_boxes(lo, hi)
    z, p = model.margin_args(_comps(lo, hi))
    round_trip = edge.margin(tuple(z), p)  # a plain tuple: the output components only
    assert in_chart.lo[0] >= float(np.asarray(round_trip.lo).ravel()[0]) - 1e-12
    assert in_chart.hi[0] <= float(np.asarray(round_trip.hi).ravel()[0]) + 1e-12
    width = float(in_chart.hi[0] - in_chart.lo[0])
    assert width < 0.2 * float(np.asarray(round_trip.hi - round_trip.lo).ravel()[0])
    rng = np.random.default_rng(0)
    w = lo + rng.uniform(0, 1, (300, 3)) * (hi - lo)
    pn = dict(loop.system.parameters)
    zs = model.mode.chart.from_chart(tuple(w.T), pn, nxp)
    margins = np.array([min(part(tuple(float(c[k]) for c in zs), pn, nxp) for _, part in edge.parts)
                        for k in range(w.shape[0])])
    assert np.all(margins >= in_chart.lo[0] - 1e-12) and np.all(margins <= in_chart.hi[0] + 1e-12)


def test_keep_shape_carries_a_parallelogram_through_a_linear_map() -> None:
    """The parallelepiped method: under a point linear map ``S`` (a rotation with decay) the set
    ``{c + A r}`` becomes ``{S c + (S A) r}`` with ``r`` unchanged up to rounding, where the QR
    coordinates wrap the parallelogram into a box of ``Q`` (wider: its hull here 1.04 times
    that of the image at least in one coordinate)."""
    from hybridnav.verify._integrate import affine_update, matmat

    angle, decay = 0.3, 0.9
    S = decay * np.array([[np.cos(angle), -np.sin(angle)], [np.sin(angle), np.cos(angle)]])[None]
    A = np.array([[[1.0, 0.0], [-4.0, 0.5]]])  # a skewed parallelogram
    r_lo, r_hi = np.array([[-0.05, -0.02]]), np.array([[0.05, 0.02]])
    c = np.array([[0.3, -0.1]])
    SA = matmat((S, S), (A, A))
    v = (S[0] @ c[0])[None]
    kept, end_lo, end_hi, finite = affine_update(SA, r_lo, r_hi, v, v, keep_shape=True)
    assert finite.all()
    np.testing.assert_allclose(kept.A, SA[0], rtol=1e-15)
    np.testing.assert_allclose(kept.r_lo, r_lo, atol=1e-12)
    np.testing.assert_allclose(kept.r_hi, r_hi, atol=1e-12)
    # its hull is the hull of the image's vertices; the QR set's (a box of Q holding the image) wider
    corners = np.array([[a, b] for a in (r_lo[0, 0], r_hi[0, 0]) for b in (r_lo[0, 1], r_hi[0, 1])])
    image = v[0] + corners @ SA[0][0].T
    kept_lo, kept_hi = kept.box()
    np.testing.assert_allclose(kept_lo[0], image.min(axis=0), atol=1e-12)
    np.testing.assert_allclose(kept_hi[0], image.max(axis=0), atol=1e-12)
    qr, _, _, _ = affine_update(SA, r_lo, r_hi, v, v)
    qr_lo, qr_hi = qr.box()
    assert np.all(qr_hi - qr_lo >= kept_hi - kept_lo - 1e-12)
    assert np.max((qr_hi - qr_lo) / (kept_hi - kept_lo)) > 1.02


def test_line_start_box_is_carried_as_its_exact_chart_image() -> None:
    """``follow_line``'s chart is affine: the start box becomes a parallelogram of ``(w_d, w_e)``
    (``_Model.chart_sets``) whose output box is the start box again, where the hull of the image
    (what a box of the chart carries) is about 4 times as wide in heading."""
    from hybridnav.verify._interval import IVal
    from hybridnav.verify._reach import _convert, _Model

    definition, params = _controller("follow_line")
    lo0, hi0 = np.array([-0.05, -0.05, 0.28]), np.array([0.05, 0.05, 0.32])
    loop = definition_system(definition, params, tuple(lo0), tuple(hi0), hints=corke_hints("follow_line"))
    mode = next(m for m in loop.system.modes if m.chart is not None)
    assert mode.parallelepiped
    fixed = {k: IVal.raw(np.asarray(v), np.asarray(v)) for k, v in loop.system.parameters.items()}
    model = _Model(loop.system, mode, fixed, ())
    sets = model.chart_sets(lo0[None], hi0[None])
    out_lo, out_hi = model.output_boxes(sets, *sets.box())
    np.testing.assert_allclose(out_lo[0], lo0, atol=1e-12)
    np.testing.assert_allclose(out_hi[0], hi0, atol=1e-12)
    hull = _convert(model.from_output, lo0[None], hi0[None])
    back_lo, back_hi = _convert(model.to_output, *hull)
    assert back_hi[0, 2] - back_lo[0, 2] > 3.0 * (hi0[2] - lo0[2])


def test_follow_circle_with_speed_limits_integrates_its_held_speed_integral() -> None:
    """With ``v_max`` the speed PID's integral is held (conditional integration) wherever the
    following error saturates the speed, which is almost everywhere in the region about the start:
    it is still an integrated state of the verifier (not a memory column), the chart applies, and
    the simulated run stays inside the enclosure."""
    import yaml

    from hybridnav.scenario import scenario_from_dict

    doc = yaml.safe_load((SCENARIOS / "002-follow-circle.yaml").read_text())
    doc["robots"][0]["limits"] = {"v_max": 2.0, "omega_max": 6.0}
    doc["sim"]["duration"] = 2.0
    doc["verify"] = {"horizon": 2.0}
    sc = scenario_from_dict(doc)
    verdict = verify_scenario(sc)["robot"]
    env = verdict.envelope
    assert verdict.safe is True and env.complete, verdict.reason
    assert len(env.state_names) == 6, env.state_names  # x, y, theta, both controller states, t
    trace = hybridnav.simulate(sc)
    assert_poses_inside("follow-circle-limits", trace, env, np.array([1e-3, 1e-3, 1e-3]))
