"""hybridnav.diagnostics: chattering, multiple-Lyapunov-function and Zeno diagnostics, checked on
constructed traces (exact numbers) and against the simulator's online checks."""

from __future__ import annotations

import json
import math
from typing import Literal

import numpy as np
import pytest

from hybridnav.controllers._registry import ControllerConfig, RobotBuild, register_controller
from hybridnav.diagnostics import CHATTER_SWITCHES, CHATTER_WINDOW, DWELL_EDGES, switching_report
from hybridnav.errors import ZenoError
from hybridnav.hybrid import Context, Controller, HybridAutomaton, Mode, Transition
from hybridnav.scenario import scenario_from_dict
from hybridnav.sim import Event, Trace, simulate


def _trace(times, modes, lyap, events, *, names=("a", "b"), t_end=None, failure=None, robot="r") -> Trace:
    """A one-run, one-robot trace with the given samples and events."""
    times = np.asarray(times, float)
    S = times.size
    return Trace(
        t=times, robot_names=(robot,), pose=np.zeros((1, 1, S, 3)), speed=np.zeros((1, 1, S, 2)),
        mode=np.array([[[names.index(m) for m in modes]]], dtype=np.int16),
        lyapunov=np.asarray(lyap, float).reshape(1, 1, S), mode_names=(tuple(names),), n_recorded=np.array([S]),
        events=tuple(Event(0, t, robot, src, dst, reason, detail, v) for t, src, dst, reason, detail, v in events),
        metrics=({robot: {"t_end": float(times[-1] if t_end is None else t_end)}},), failure=(failure,),
    )


def _alternating(switch_times, t_end=10.0, dt=0.01):
    """Samples every ``dt`` with the mode alternating a/b at ``switch_times``; V = 1 everywhere."""
    times = np.round(np.arange(0.0, t_end + dt / 2, dt), 10)
    flips = np.searchsorted(np.asarray(switch_times), times, side="right")
    modes = ["a" if k % 2 == 0 else "b" for k in flips]
    events = [(t, "a" if k % 2 == 0 else "b", "b" if k % 2 == 0 else "a", "g", "", 1.0)
              for k, t in enumerate(switch_times)]
    return _trace(times, modes, np.ones(times.size), events)


# ------------------------------------------------------------------------------ chattering
def test_switch_rate_dwell_times_histogram_and_chattering():
    trace = _alternating([1.0, 2.0, 2.3, 2.5, 2.55, 5.0])
    r = switching_report(trace)
    assert r.switches == 6 and r.t_end == 10.0
    assert r.switches_per_second == pytest.approx(0.6)
    np.testing.assert_allclose(r.dwell_times, [1.0, 0.3, 0.2, 0.05, 2.45], atol=1e-12)
    assert r.min_dwell == pytest.approx(0.05)
    assert r.dwell_edges == DWELL_EDGES
    assert r.dwell_counts == (0, 0, 1, 2, 2, 0)
    assert r.peak_switches == 4  # 2.0, 2.3, 2.5, 2.55 within one second
    assert (r.chatter_window, r.chatter_switches) == (CHATTER_WINDOW, CHATTER_SWITCHES)
    assert r.chattering
    assert r.activations == {"a": 4, "b": 3}
    assert [(v.mode, v.t_in, v.t_out, v.censored) for v in r.visits][:2] == [("a", 0.0, 1.0, False),
                                                                             ("b", 1.0, 2.0, False)]
    assert r.visits[-1] == type(r.visits[-1])("a", 5.0, 10.0, True) and r.visits[-1].duration == 5.0
    assert r.dwell_quantiles() == pytest.approx((0.05, 0.11, 0.3, 1.87, 2.45))


def test_no_chattering_below_the_threshold_and_a_closed_window():
    r = switching_report(_alternating([1.0, 2.0, 3.0]))
    assert r.peak_switches == 2 and not r.chattering  # 1.0 and 2.0 are exactly one window apart
    r = switching_report(_alternating([1.0, 2.0, 3.0]), chatter_window=2.0)
    assert r.peak_switches == 3 and r.chattering
    r = switching_report(_alternating([]))
    assert r.switches == 0 and r.min_dwell is None and r.dwell_quantiles() is None and r.peak_switches == 0
    assert r.dwell_counts == (0,) * (len(DWELL_EDGES) - 1) and r.activations == {"a": 1}


def test_custom_histogram_edges():
    r = switching_report(_alternating([1.0, 1.5, 4.0]), dwell_edges=(0.0, 1.0, 3.0))
    assert r.dwell_counts == (1, 1)


# ------------------------------------------------------------------------------ MLF
def _mlf_trace():
    times = np.arange(0.0, 6.01, 0.5)
    # switch-ins: a at t=0 (V=5, from the first sample), b at 1 (3), a at 2 (4), b at 3 (3.5: violation),
    # a at 4 (4.0000001: within the relative tolerance), b at 5 (2)
    events = [(1.0, "a", "b", "g", "", 3.0), (2.0, "b", "a", "g", "", 4.0), (3.0, "a", "b", "g", "", 3.5),
              (4.0, "b", "a", "g", "", 4.0000001), (5.0, "a", "b", "g", "", 2.0)]
    flips = np.searchsorted([1.0, 2.0, 3.0, 4.0, 5.0], times, side="right")
    modes = ["a" if k % 2 == 0 else "b" for k in flips]
    return _trace(times, modes, np.full(times.size, 5.0), events)


def test_mlf_violations_with_times_values_and_the_relative_tolerance():
    r = switching_report(_mlf_trace())
    assert [(s.t, s.mode, s.value, s.reason) for s in r.switch_ins][:2] == [(0.0, "a", 5.0, "initial"),
                                                                            (1.0, "b", 3.0, "g")]
    (v,) = r.mlf_violations
    assert (v.t, v.mode, v.key, v.value, v.previous, v.previous_t) == (3.0, "b", "b", 3.5, 3.0, 1.0)
    assert v.excess == pytest.approx(0.5) and v.ratio == pytest.approx(3.5 / 3.0)
    assert not r.mlf_satisfied and (r.rtol, r.atol) == (1e-6, 1e-9)
    strict = switching_report(_mlf_trace(), rtol=0.0, atol=0.0)
    assert [x.t for x in strict.mlf_violations] == [3.0, 4.0]
    loose = switching_report(_mlf_trace(), rtol=0.2)
    assert loose.mlf_satisfied
    assert r.switch_in_values("a") == [(0.0, 5.0), (2.0, 4.0), (4.0, 4.0000001)]


def test_switch_ins_are_keyed_by_obstacle_when_every_entry_names_one():
    times = np.arange(0.0, 4.01, 0.5)
    events = [(1.0, "a", "b", "enter", "obstacle=A direction=cw", 0.1),
              (2.0, "b", "a", "leave", "cleared=A", 2.0),
              (3.0, "a", "b", "enter", "obstacle=B direction=ccw", 0.5)]
    flips = np.searchsorted([1.0, 2.0, 3.0], times, side="right")
    trace = _trace(times, ["a" if k % 2 == 0 else "b" for k in flips], np.full(times.size, 3.0), events)
    keyed = switching_report(trace)
    assert [s.key for s in keyed.switch_ins] == ["a", "b[A]", "a", "b[B]"]
    assert keyed.mlf_satisfied
    plain = switching_report(trace, key_by_obstacle=False)
    assert [(v.t, v.key) for v in plain.mlf_violations] == [(3.0, "b")]


def test_a_mode_left_at_t0_has_no_initial_value():
    times = np.arange(0.0, 2.01, 0.5)
    events = [(0.0, "a", "b", "g", "", 1.0), (1.0, "b", "a", "g", "", 7.0)]
    trace = _trace(times, ["b", "b", "a", "a", "a"], [1.0, 0.5, 7.0, 6.0, 5.0], events)
    r = switching_report(trace)
    assert r.switch_ins[0].mode == "a" and math.isnan(r.switch_ins[0].value)
    assert r.visits[0] == type(r.visits[0])("a", 0.0, 0.0, False)
    assert r.mlf_satisfied and r.max_jumps_at_instant == 1


def test_lyapunov_increases_within_a_stay_but_not_across_a_switch():
    times = [0.0, 1.0, 2.0, 3.0, 4.0, 5.0]
    modes = ["a", "a", "a", "a", "b", "b"]
    lyap = [5.0, 4.0, 4.5, 9.0, 1.0, 1.0 + 1e-12]
    # a switch a -> b -> a between the samples at 2 and 3 (recorded every K steps): not one stay
    events = [(2.5, "a", "b", "g", "", 0.1), (2.6, "b", "a", "g", "", 9.0), (3.5, "a", "b", "g", "", 1.0)]
    r = switching_report(_trace(times, modes, lyap, events))
    assert [(i.t, i.mode, i.before, i.after) for i in r.lyapunov_increases] == [(2.0, "a", 4.0, 4.5)]
    assert r.to_dict()["max_lyapunov_increase"] == pytest.approx(0.5)


# ------------------------------------------------------------------------------ Zeno
def test_zeno_failure_and_same_instant_jumps():
    times = np.arange(0.0, 1.01, 0.1)
    events = [(0.5, "a", "b", "g", "", 1.0), (0.5, "b", "a", "g", "", 1.0), (0.5, "a", "b", "g", "", 1.0),
              (0.55, "b", "a", "g", "", 1.0)]
    modes = ["a"] * 5 + ["a"] * 6
    failure = {"t": 0.55, "robot": "r", "mode": "a", "message": "Zeno", "kind": "zeno"}
    r = switching_report(_trace(times, modes, np.ones(times.size), events, failure=failure))
    assert r.zeno and r.zeno_failure == failure
    assert r.max_jumps_at_instant == 3 and r.peak_switches_zeno_window == 4
    assert (r.zeno_window, r.zeno_switches) == (0.1, 20)
    np.testing.assert_allclose(r.dwell_times, [0.0, 0.0, 0.05], atol=1e-12)
    other = {"t": 0.55, "robot": "someone_else", "mode": "a", "message": "Zeno", "kind": "zeno"}
    assert not switching_report(_trace(times, modes, np.ones(times.size), events, failure=other)).zeno


def test_report_is_strict_json_and_rejects_bad_arguments():
    r = switching_report(_mlf_trace())
    data = json.loads(json.dumps(r.to_dict(), allow_nan=False))
    assert data["mlf_violations"][0]["t"] == 3.0 and data["dwell_histogram"]["edges"][-1] is None
    assert data["chattering"] is False and data["switches"] == 5
    trace = _mlf_trace()
    with pytest.raises(ValueError, match="run must be"):
        switching_report(trace, run=1)
    with pytest.raises(ValueError, match="unknown robot 'x'"):
        switching_report(trace, robot="x")
    with pytest.raises(ValueError, match="robot index"):
        switching_report(trace, robot=3)
    with pytest.raises(ValueError, match="chatter_window"):
        switching_report(trace, chatter_window=0.0)
    with pytest.raises(ValueError, match="dwell_edges"):
        switching_report(trace, dwell_edges=(1.0, 0.5))


# ------------------------------------------------------------------------------ against the simulator
class _Schedule(Controller):
    """Switches a <-> b at given times; the active mode's Lyapunov value is a level set at each
    switch-in (so values at switch-ins are chosen by the test)."""

    type = "test_switch_schedule"
    state_names = ("count", "level")

    def __init__(self, times: tuple[float, ...], levels: tuple[float, ...], initial: float, always: bool):
        self.times = np.array([*times, np.inf])
        self.levels = np.array([*levels, 0.0])
        self.initial = initial
        self.always = always
        modes = (Mode("a", self._stop, lyapunov=self._level), Mode("b", self._stop, lyapunov=self._level))
        self.automaton = HybridAutomaton(modes, (
            Transition(("a",), "b", self._due, "scheduled", reset=self._next),
            Transition(("b",), "a", self._due, "scheduled", reset=self._next),
        ))

    def initial_state(self, x0: np.ndarray, ctx: Context) -> np.ndarray:
        return np.column_stack([np.zeros(x0.shape[0]), np.full(x0.shape[0], self.initial)])

    def _stop(self, ctx: Context):
        return np.zeros((ctx.n, 2)), None

    def _level(self, ctx: Context) -> np.ndarray:
        return ctx.z[:, 1]

    def _due(self, ctx: Context) -> np.ndarray:
        if self.always:
            return np.ones(ctx.n, bool)
        return ctx.t >= self.times[ctx.z[:, 0].astype(int)] - 1e-9

    def _next(self, ctx: Context) -> np.ndarray:
        k = np.minimum(ctx.z[:, 0].astype(int), len(self.levels) - 1)
        return np.column_stack([ctx.z[:, 0] + 1, self.levels[k]])


@register_controller
class _ScheduleConfig(ControllerConfig):
    type: Literal["test_switch_schedule"]
    times: tuple[float, ...] = ()
    levels: tuple[float, ...] = ()
    initial: float = 1.0
    always: bool = False

    def build(self, robot: RobotBuild) -> _Schedule:
        return _Schedule(self.times, self.levels, self.initial, self.always)


def _schedule_scenario(sim=None, **controller):
    return scenario_from_dict({
        "version": 1, "name": "schedule",
        "robots": [{"name": "r", "start": [0, 0, 0], "controller": {"type": "test_switch_schedule", **controller}}],
        "sim": {"dt": 0.01, "duration": 3.0, "stop": "duration", **(sim or {})},
    })


def test_report_agrees_with_the_simulators_online_checks():
    scenario = _schedule_scenario(times=[0.5, 1.0, 1.2, 1.3, 2.0], levels=[2.0, 0.5, 3.0, 0.7, 0.6], initial=1.0)
    trace = simulate(scenario)
    core = trace.metrics[0]["r"]["diagnostics"]
    report = switching_report(trace, key_by_obstacle=False)
    # a: 1.0 (t=0), 0.5 (1.0), 0.7 (1.3, violation); b: 2.0 (0.5), 3.0 (1.2, violation), 0.6 (2.0)
    assert [(v["t"], v["mode"], v["previous"], v["value"]) for v in core["mlf_violations"]] == \
           [(pytest.approx(1.2), "b", 2.0, 3.0), (pytest.approx(1.3), "a", 0.5, 0.7)]
    assert [(v.t, v.mode, v.previous, v.value) for v in report.mlf_violations] == \
           [(v["t"], v["mode"], v["previous"], v["value"]) for v in core["mlf_violations"]]
    assert report.switches == trace.metrics[0]["r"]["switches"] == 5
    assert report.min_dwell == pytest.approx(core["min_dwell_time"])
    assert report.switches_per_second == pytest.approx(core["switches_per_second"])
    assert len(report.lyapunov_increases) == core["lyapunov_increases"] == 0


def test_zeno_stops_the_run_and_the_report_says_so():
    with pytest.raises(ZenoError, match="at one instant"):
        simulate(_schedule_scenario(always=True))
    trace = simulate(_schedule_scenario(always=True), on_failure="mark")
    report = switching_report(trace)
    assert report.zeno and report.zeno_failure["kind"] == "zeno"
    assert report.max_jumps_at_instant > 10
    # a switch at every step: 11 within the 0.1 s window, beyond a bound of 5
    fast = _schedule_scenario(times=[round(0.5 + 0.01 * k, 10) for k in range(30)], levels=[1.0] * 30,
                              sim={"zeno_switches": 5})
    with pytest.raises(ZenoError, match="5 mode switches within 0.1 s"):
        simulate(fast)
    trace = simulate(fast, on_failure="mark")
    report = switching_report(trace)
    assert report.zeno and "within" in report.zeno_failure["message"]
    assert report.switches == 5 and report.zeno_switches == 5
    assert report.peak_switches_zeno_window == 5 and report.zeno_failure["t"] == pytest.approx(0.54)
