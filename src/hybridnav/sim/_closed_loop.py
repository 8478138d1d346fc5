"""The closed loop generated from a definition: one source, run as Python or compiled.

For robots that do not interact (each run holds one robot), the whole closed loop — flows,
limits, the robot model, the integrator, guards, resets, same-instant jumps, the Zeno window,
Lyapunov and multiple-Lyapunov-function bookkeeping, clearance and collision, stop rules and
recording — is generated as the source of one function that advances every robot many steps per
call, robot by robot (robot-outer). The same source is executed

- as plain Python with the laws lowered to :data:`~hybridnav.laws.scalar_xp` (single runs: no
  compiled code, no numba import), or
- compiled by numba with the laws lowered to :func:`~hybridnav.laws.numba_xp` and the robot loop
  a ``prange`` (batches).

It returns to Python when every robot is done, or when a robot's event buffer is nearly full (the
caller flushes it and calls again). Semantics are those of :mod:`hybridnav.sim._simulate` (the
NumPy reference engine), which the tests compare it with.
"""

from __future__ import annotations

import hashlib
import importlib.util
import math
import os
import re
import sys
import textwrap
from dataclasses import dataclass
from typing import Any

import numpy as np

from hybridnav.laws import LEADER, RANGE_RING, TIME, Definition, code_digest, is_law, lower, numba_xp, scalar_xp

__all__ = ["ClosedLoop", "closed_loop", "compiled_loop_count", "METRICS", "STATUS_NAMES", "FAILURE_MESSAGES",
           "LOWERED_STAGES"]

#: Columns of the per-robot metric array ``M (n, len(METRICS))``.
METRICS = (
    "min_clear", "t_collision", "collision_with", "path_length", "switches", "t_goal", "lyap_prev",
    "initial_lyapunov", "lyap_increases", "max_lyap_increase", "first_increase_t", "min_dwell",
    "last_switch_t", "last_lyap", "last_v", "last_w", "t_end", "failure", "failure_mode", "jumps_now",
    "wrapped",
)
_M = {name: i for i, name in enumerate(METRICS)}

#: ``STATUS[i]``: 0 still going; otherwise why the run ended.
STATUS_NAMES = {1: "duration", 2: "goal_reached", 3: "collision", 4: "numerical_failure", 5: "zeno"}

#: ``M[i, failure]`` codes.
FAILURE_MESSAGES = {
    1: ("non_finite", "the state became non-finite (NaN or infinity)"),
    2: ("zeno", "{switches} mode switches within {window:g} s (Zeno behaviour)"),
    3: ("zeno", "more than {jumps} mode switches at one instant (Zeno)"),
}

#: Event record columns ``EV (n, E, 6 + D)``: step, transition, source, target, V at switch-in,
#: Lyapunov key, then the transition's detail fields; ``EVP (n, E)``: the previous switch-in
#: value when the switch-in broke the multiple-Lyapunov-function condition (NaN otherwise).
_EV_FIELDS = 6

#: Metres by which a step's lower bound on the clearance must pass both ``min_clear`` and 0 for
#: the exact swept clearance to be skipped (far above the bound's rounding, ~1e-16 m per step).
_CLEARANCE_MARGIN = 1e-9

#: Metres by which the reach margin less the travel must be positive for a ring's cast to be
#: skipped, and the slack added to the ring's reach (the world's broad-phase margin): both far
#: above the rounding of the bound and of the bounding circles (~1e-16 m).
_RING_MARGIN = 1e-9
_RING_REACH_SLACK = 1e-6

#: Length of the world tuple: ``circles, circle_owner`` and ``World._loop_arrays()``.
_WORLD_ARRAYS = 11

#: Measured perception stages the generated loop computes itself (derived stages it computes from
#: them): the time, and the range ring (cast
#: inside the loop at every state the laws are evaluated at; the ring tuple ``ring`` of the
#: generated function is ``(body_rays (K, 3), body_directions (K, 2), max_range (K,), min_range,
#: n_shape_edges)``).
LOWERED_STAGES = (TIME.name, RANGE_RING.name)


@dataclass(frozen=True)
class ClosedLoop:
    """A generated closed loop, lowered for one target.

    Attributes
    ----------
    run : callable
        The generated function (see :func:`closed_loop` for its arguments).
    source : str
        Its Python source (for ``"scalar"``, before it is rewritten to index nested lists and its
        law calls are inlined: see :func:`_on_python_lists` and :mod:`hybridnav.sim._inline`).
    target : {"scalar", "numba"}
    n_details : int
        Detail fields per event (the largest count over transitions).
    """

    run: Any
    source: str
    target: str
    n_details: int


def _law_name(kind: str, index: int, field: int | None = None) -> str:
    return f"{kind}_{index}" if field is None else f"{kind}_{index}_{field}"


def _tuple(names: list[str]) -> str:
    return "(" + "".join(f"{n}, " for n in names) + ")"


@dataclass(frozen=True)
class LoopBlocks:
    """The source builders of one definition's closed loop (see :func:`loop_blocks`), shared by the
    robot-outer loop here and the step-outer one (:mod:`hybridnav.sim._step_outer`)."""

    X: list[str]
    point: Any
    start_block: Any
    lyapunov_expr_block: Any
    end_of_step_block: Any
    clearance_block: Any
    stops_block: Any
    record_block: Any
    integrate: Any
    finite_check: Any
    load: str
    store: str
    senses: bool
    derived: list[Any]


def loop_blocks(definition: Definition, *, nx: int, integrator: str, hold: int, has_world: bool,
                force_model: bool, stages: tuple[str, ...] = LOWERED_STAGES, cast_extra: str = "") -> LoopBlocks:
    """The source builders of a definition's closed loop for robot ``i``.

    ``stages``: the measured perception stages the loop supplies (:data:`LEADER` reads the buffer
    ``{readings}L``, filled by the caller); ``cast_extra``: arguments appended to each ``cast_ring``
    call (a caller casting against other robots' bodies too)."""
    nz = definition.nz
    modes = definition.all_modes
    transitions = definition.all_transitions
    X = [f"x{k}" for k in range(nx)]
    Zs = [f"z{k}" for k in range(nz)]
    n_details = max((len(t.detail) for t in transitions), default=0)
    leaves = definition.leaves_matrix()
    at_goal = definition.mode_names.index("at_goal") if "at_goal" in definition.mode_names else -1
    force_output = definition.output_kind == "force"
    unknown = [st.name for st in definition.perception if st.derive is None and st.name not in stages]
    if unknown:
        raise ValueError(f"{definition.type}: the generated loop cannot perceive {unknown}")
    senses = RANGE_RING in definition.perception
    derived = list(definition.derived_stages)
    leads = LEADER in definition.perception

    def values_at(time: str, readings: str) -> list[str]:
        """The value of each perception stage at ``time`` with the ring's ``readings`` (the derived
        ones in the variables ``{readings}D{j}``), in the definition's order."""
        measured = {TIME.name: time, RANGE_RING.name: readings, LEADER.name: f"{readings}L"}
        derived_names = {st.name: f"{readings}D{j}" for j, st in enumerate(derived)}
        return [derived_names[st.name] if st.derive is not None else measured[st.name] for st in definition.perception]

    def y_at(time: str, readings: str = "YR") -> str:
        """The perception argument of a law evaluated at ``time`` with the ring's ``readings``
        and the derived stages computed there (an expression)."""
        if definition.perception_type is None:
            return "None"
        return "Y(" + ", ".join(values_at(time, readings)) + ")"

    def derive(xs: list[str], zs: list[str], time: str, readings: str, first: int = 0) -> list[str]:
        """The derived stages from the ``first`` on into ``{readings}D{j}``, at the state ``xs``, ``zs``."""
        values = values_at(time, readings)
        lines = []
        for j in range(first, len(derived)):
            before = values[:len(values) - len(derived) + j]
            y = f"YP{j}({', '.join(before)})" if before else "None"
            z = _tuple(zs) if derived[j].reads_state else "None"
            lines.append(f"{readings}D{j} = {_law_name('derive', j)}({_tuple(xs)}, {z}, {y}, p)")
        return lines

    def point(xs: list[str], time: str, readings: str, measure: str | None = None, zs: list[str] | None = None
              ) -> str:
        """At the state ``xs`` (controller state ``zs``, default the current one) and ``time``: the
        ring's readings into the buffer ``readings`` (cast, or the statement ``measure``), then the
        derived stages (``{readings}D{j}``), once for every law evaluated there."""
        lines = [measure if measure is not None else cast(xs, readings)] if senses else []
        lines += derive(xs, Zs if zs is None else zs, time, readings)
        return "\n".join(lines)

    def restage() -> list[str]:
        """After a jump (a new ``z`` at the same point): the derived stages that read the
        controller state, and those after them, again."""
        return derive(X, Zs, "t", "YR", first=definition.first_state_stage)

    def cast(xs: list[str], into: str) -> str:
        """The ring's readings at the pose ``xs`` into the buffer ``into`` (nothing without a ring).

        Robot-outer (no other bodies to cast against), a travel bound skips the cast where no ray
        can reach an obstacle: ``ring_free`` is :func:`~hybridnav.geometry.reach_margin` at the
        anchor ``(ring_x, ring_y)``, so the margin at the pose is within the distance travelled
        from the anchor of it; where it is surely positive the readings are the maximum ranges
        (what the cast would read, to the bit), where surely not the rays are cast, and in
        between it is measured again at the pose (the new anchor)."""
        if not senses:
            return ""
        w = ", ".join(f"world[{j}]" for j in (0, 2, 4, 5, 6, 7, 8, 9))
        circles, edges, start, stop, closed, bound, bounds, has_bounds = w.split(", ")
        call = (f"cast_ring({xs[0]}, {xs[1]}, {xs[2]}, ring[0], ring[1], ring[2], ring[3], {circles}, {edges}, "
                f"ring[4], {start}, {stop}, {closed}, {bound}, {bounds}, {has_bounds}, RSC, RNC, RNL, {into}2{cast_extra})")
        if cast_extra:
            return call
        margin = (f"reach_margin({xs[0]}, {xs[1]}, {xs[2]}, ring_reach, {circles}, {edges}, ring[4], {bound}, "
                  f"{bounds}, {has_bounds})")
        return "\n".join([
            f"ring_travel = math.hypot({xs[0]} - ring_x, {xs[1]} - ring_y)",
            f"if not (ring_free - ring_travel > {_RING_MARGIN} or ring_free + ring_travel <= {_RING_MARGIN}):",
            f"    ring_x = {xs[0]}",
            f"    ring_y = {xs[1]}",
            f"    ring_free = {margin}",
            "    ring_travel = 0.0",
            f"if ring_free - ring_travel > {_RING_MARGIN}:",
            "    for kr_ in range(n_rays):",
            f"        {into}2[0, kr_] = ring[2][kr_]",
            "else:",
            f"    {call}",
        ])

    def flow_block(xs: list[str], zs: list[str], out_u: tuple[str, str], out_zd: list[str], indent: str,
                   time: str = "t", readings: str = "YR") -> str:
        """Commanded input of mode q at state xs, zs and time, the ring reading ``readings`` (then
        the inner loop for force models)."""
        lines = []
        first = True
        for mi, mode in enumerate(modes):
            if mode.flow is None:
                continue
            lines.append(f"{'if' if first else 'elif'} q == {mi}:")
            lines.append(f"    r = {_law_name('flow', mi)}({_tuple(xs)}, {_tuple(zs)}, {y_at(time, readings)}, p)")
            lines.append(f"    {out_u[0]} = r[0]")
            lines.append(f"    {out_u[1]} = r[1]")
            for j, name in enumerate(out_zd):
                lines.append(f"    {name} = r[{2 + j}]")
            first = False
        stop = [f"{out_u[0]} = 0.0", f"{out_u[1]} = 0.0", *[f"{n} = 0.0" for n in out_zd]]
        if force_model and force_output:  # flows give the force; a stopped robot brakes by the velocity loop
            stop.append(f"{out_u[0]}, {out_u[1]} = command_law({_tuple(xs)}, 0.0, 0.0, m)")
        if first:
            lines.extend(stop)
        else:
            lines.append("else:")
            lines.extend("    " + s for s in stop)
        if force_model and not force_output:
            lines.append(f"{out_u[0]}, {out_u[1]} = command_law({_tuple(xs)}, {out_u[0]}, {out_u[1]}, m)")
        return textwrap.indent("\n".join(lines), indent)

    def derivative_block(stage: int, xs: list[str], zs: list[str], indent: str, held: bool) -> str:
        """k{stage}: state and controller-state derivatives, and the applied input."""
        zd = [f"kz{stage}_{j}" for j in range(nz)]
        lines = []
        if held:
            lines.append("uc0 = h0")
            lines.append("uc1 = h1")
            lines.extend(f"{n} = h{2 + j}" for j, n in enumerate(zd))
            body = "\n".join(lines)
        else:
            body = ""
            readings = "YR"
            time = ("t", "t + dt / 2", "t + dt / 2", "t + dt")[stage - 1]
            if stage > 1 and (senses or derived or leads):  # stage 1 is at the step's start, which YR holds
                body = point(xs, time, "YS", zs=zs) + "\n"
                readings = "YS"
            body += flow_block(xs, zs, ("uc0", "uc1"), zd, "", time, readings)
        body += f"\nua0, ua1 = limit_law(uc0, uc1, up0, up1, dt, m)"
        body += f"\nd = derivative_law({_tuple(xs)}, ua0, ua1, m)"
        body += "".join(f"\nkx{stage}_{k} = d[{k}]" for k in range(nx))
        if stage == 1:
            body += "\nu00 = ua0\nu01 = ua1"
        return textwrap.indent(body, indent)

    def lyapunov_expr_block(target: str, key: str, indent: str) -> str:
        lines = [f"{target} = math.nan", f"{key} = 0.0"]
        for mi, mode in enumerate(modes):
            if mode.lyapunov is None and mode.lyapunov_key is None:
                continue
            lines.append(f"if q == {mi}:")
            if mode.lyapunov is not None:
                lines.append(f"    {target} = {_law_name('lyap', mi)}({_tuple(X)}, {_tuple(Zs)}, {y_at('t')}, p)")
            if mode.lyapunov_key is not None:
                lines.append(f"    {key} = {_law_name('key', mi)}({_tuple(X)}, {_tuple(Zs)}, {y_at('t')}, p)")
        return textwrap.indent("\n".join(lines), indent)

    def jumps_block(indent: str) -> str:
        """Guards until none holds (the engine's jump rounds), with the switch bookkeeping."""
        lines = ["jumps_now = 0", "going = True", "while going:"]
        body = ["fired = -1"]
        for ti, tr in enumerate(transitions):
            src = [mi for mi in range(len(modes)) if leaves[ti][mi]]
            if not src:
                continue
            cond = " or ".join(f"q == {mi}" for mi in src)
            body.append(f"if fired < 0 and ({cond}):")
            body.append(f"    if {_law_name('margin', ti)}({_tuple(X)}, {_tuple(Zs)}, {y_at('t')}, p) >= 0.0:")
            body.append(f"        fired = {ti}")
            for fi, _ in enumerate(tr.detail):
                body.append(f"        det{fi} = {_law_name('detail', ti, fi)}({_tuple(X)}, {_tuple(Zs)}, {y_at('t')}, p)")
            for fi in range(len(tr.detail), n_details):
                body.append(f"        det{fi} = math.nan")
            if tr.reset is not None and nz:
                body.append(f"        r = {_law_name('reset', ti)}({_tuple(X)}, {_tuple(Zs)}, {y_at('t')}, p)")
                for j in range(nz):
                    body.append(f"        nz{j} = r[{j}]")
            else:
                for j in range(nz):
                    body.append(f"        nz{j} = z{j}")
            body.append(f"        new_q = {definition.mode_names.index(tr.target)}")
        body += [
            "if fired < 0:",
            "    break",
            "source_q = q",
            "q = new_q",
            *[f"z{j} = nz{j}" for j in range(nz)],
            *restage(),
            "jumps_now += 1",
            "M[i, SWITCHES] += 1.0",
            lyapunov_expr_block("v_in", "key_in", ""),
            "e = EVN[i]",
            "EV[i, e, 0] = k_step",
            "EV[i, e, 1] = fired",
            "EV[i, e, 2] = source_q",
            "EV[i, e, 3] = q",
            "EV[i, e, 4] = v_in",
            "EV[i, e, 5] = key_in",
            *[f"EV[i, e, {_EV_FIELDS + fi}] = det{fi}" for fi in range(n_details)],
            "EVP[i, e] = math.nan",
            "EVN[i] = e + 1",
            "dwell = t - M[i, LAST_SWITCH_T]",
            "if dwell < M[i, MIN_DWELL]:",
            "    M[i, MIN_DWELL] = dwell",
            "M[i, LAST_SWITCH_T] = t",
            "if math.isfinite(v_in):",
            "    slot = q * n_keys + min(max(int(key_in), 0), n_keys - 1)",
            "    prev = LYIN[i, slot]",
            "    if prev == prev and v_in > prev * (1.0 + rtol) + atol:",
            "        EVP[i, e] = prev",
            "    LYIN[i, slot] = v_in",
            "M[i, LYAP_PREV] = v_in",
            "for w_ in range(n_window - 1, 0, -1):",
            "    ZT[i, w_] = ZT[i, w_ - 1]",
            "ZT[i, 0] = t",
            "if t - ZT[i, n_window - 1] <= zeno_window:",
            "    finish(i, 5, t, 2, q)",
            "    going = False",
            "elif jumps_now > max_jumps:",
            "    finish(i, 5, t, 3, q)",
            "    going = False",
        ]
        lines.extend("    " + s for s in "\n".join(body).split("\n"))
        return textwrap.indent("\n".join(lines), indent)

    def end_of_step_block(indent: str) -> str:
        lines = [
            "was_going = STATUS[i] == 0",
            jumps_block(""),
        ]
        if at_goal >= 0:
            lines += [f"if q == {at_goal} and M[i, T_GOAL] != M[i, T_GOAL]:", "    M[i, T_GOAL] = t"]
        lines += [
            lyapunov_expr_block("v_now", "key_now", ""),
            "lp = M[i, LYAP_PREV]",
            "if was_going and math.isfinite(v_now) and math.isfinite(lp) and v_now > lp * (1.0 + rtol) + atol:",
            "    M[i, LYAP_INCREASES] += 1.0",
            "    if not (v_now - lp <= M[i, MAX_LYAP_INCREASE]):",
            "        M[i, MAX_LYAP_INCREASE] = v_now - lp",
            "    if M[i, FIRST_INCREASE_T] != M[i, FIRST_INCREASE_T]:",
            "        M[i, FIRST_INCREASE_T] = t",
            "if was_going:",
            "    M[i, LYAP_PREV] = v_now",
            "M[i, LAST_LYAP] = v_now",
        ]
        return textwrap.indent("\n".join(lines), indent)

    def clearance_block(first: bool, indent: str) -> str:
        """The clearance at the state (``first``) or swept over the step, into the metrics.

        ``clear_bound`` is a lower bound on the clearance at the robot's position: the last
        clearance computed minus the distance travelled since (clearance is 1-Lipschitz in the
        position). A step whose bound can neither lower ``min_clear`` nor be a collision skips the
        exact swept clearance; the margin covers the rounding of the bound."""
        if not has_world:
            return textwrap.indent("pass", indent)
        world = ", ".join(f"world[{j}]" for j in range(_WORLD_ARRAYS))  # no *args into numba's inliner
        if first:
            call = f"cl, ow = signed_distance_one(x0, x1, {world})\ncl = cl - radius"
            lines = ["if STATUS[i] == 0:", textwrap.indent(call, "    ")]
        else:
            call = f"cl, ow = swept_clearance_one(xb0, xb1, x0, x1, radius, {world})"
            lines = [
                "clear_bound -= math.hypot(x0 - xb0, x1 - xb1)",
                f"if STATUS[i] == 0 and not (clear_bound > {_CLEARANCE_MARGIN} "
                f"and clear_bound > M[i, MIN_CLEAR] + {_CLEARANCE_MARGIN}):",
                textwrap.indent(call, "    "),
            ]
        lines += [
            "    clear_bound = cl",
            "    if cl < M[i, MIN_CLEAR]:",
            "        M[i, MIN_CLEAR] = cl",
            "    if cl < 0.0 and M[i, T_COLLISION] != M[i, T_COLLISION]:",
            "        M[i, T_COLLISION] = t",
            "        M[i, COLLISION_WITH] = ow",
        ]
        return textwrap.indent("\n".join(lines), indent)

    def stops_block(last: str, indent: str) -> str:
        goal = f"stop_goal and q == {at_goal}" if at_goal >= 0 else "False"
        lines = [
            "if STATUS[i] == 0:",
            "    if stop_collision and M[i, T_COLLISION] == M[i, T_COLLISION]:",
            "        finish(i, 3, t, 0, q)",
            f"    elif {goal}:",
            "        finish(i, 2, t, 0, q)",
            f"    elif {last}:",
            "        finish(i, 1, t, 0, q)",
        ]
        return textwrap.indent("\n".join(lines), indent)

    def record_block(indent: str) -> str:
        sp = ("x3", "x4") if force_model else ("M[i, LAST_V]", "M[i, LAST_W]")
        lines = [
            "s = NREC[i]",
            "RK[i, s] = k_step",
            "if s > 0 and abs(x2 - RX[i, s - 1, 2]) >= math.pi:",
            "    M[i, WRAPPED] = 1.0",
            *[f"RX[i, s, {k}] = x{k}" for k in range(3)],
            f"RS[i, s, 0] = {sp[0]}",
            f"RS[i, s, 1] = {sp[1]}",
            "RQ[i, s] = q",
            "RL[i, s] = M[i, LAST_LYAP]",
            *[f"RZ[i, s, {j}] = z{j}" for j in range(nz)],
            "NREC[i] = s + 1",
        ]
        return textwrap.indent("\n".join(lines), indent)

    load = "\n".join([*[f"x{k} = X[i, {k}]" for k in range(nx)], *[f"z{j} = Z[i, {j}]" for j in range(nz)],
                      "q = Q[i]", "up0 = UP[i, 0]", "up1 = UP[i, 1]",
                      "clear_bound = -math.inf",  # none known yet: the first step checks exactly
                      *[f"h{j} = H[i, {j}]" for j in range(2 + nz)]])
    store = "\n".join([*[f"X[i, {k}] = x{k}" for k in range(nx)], *[f"Z[i, {j}] = z{j}" for j in range(nz)],
                       "Q[i] = q", "UP[i, 0] = up0", "UP[i, 1] = up1",
                       *[f"H[i, {j}] = h{j}" for j in range(2 + nz)], "STEP[i] = k"])

    def start_block() -> str:
        """At a run's start: the Lyapunov value, the first switch-in value of its mode and key."""
        return "\n".join([
            lyapunov_expr_block("v0", "key0", ""),
            "if math.isfinite(v0):",
            "    LYIN[i, q * n_keys + min(max(int(key0), 0), n_keys - 1)] = v0",
            "M[i, INITIAL_LYAPUNOV] = v0",
            "M[i, LYAP_PREV] = v0",
        ])

    def integrate() -> list[str]:
        """One integrator step from step ``k``: the new state and input, then ``k`` and ``t``."""
        step: list[str] = []
        if hold:
            step.append(f"if k % {hold} == 0:")
            step.append(flow_block(X, Zs, ("h0", "h1"), [f"h{2 + j}" for j in range(nz)], "    "))
        held = bool(hold)
        step.append(derivative_block(1, X, Zs, "", held))
        if integrator == "euler":
            step += [f"n{k} = x{k} + dt * kx1_{k}" for k in range(nx)]
            step += [f"nzz{j} = z{j} + dt * kz1_{j}" for j in range(nz)]
        elif integrator == "exact":
            step.append(f"e_ = exact_law({_tuple(X)}, u00, u01, dt, m)")
            step += [f"n{k} = e_[{k}]" for k in range(3)] + [f"n{k} = x{k} + dt * kx1_{k}" for k in range(3, nx)]
            step += [f"nzz{j} = z{j} + dt * kz1_{j}" for j in range(nz)]
        else:
            for stage, (frac, prev) in enumerate(((0.5, 1), (0.5, 2), (1.0, 3)), start=2):
                xs = [f"s{stage}x{k}" for k in range(nx)]
                zs = [f"s{stage}z{j}" for j in range(nz)]
                step += [f"{xs[k]} = x{k} + {frac} * dt * kx{prev}_{k}" for k in range(nx)]
                step += [f"{zs[j]} = z{j} + {frac} * dt * kz{prev}_{j}" for j in range(nz)]
                step.append(derivative_block(stage, xs, zs, "", held))
            step += [f"n{k} = x{k} + dt / 6 * (kx1_{k} + 2 * kx2_{k} + 2 * kx3_{k} + kx4_{k})" for k in range(nx)]
            step += [f"nzz{j} = z{j} + dt / 6 * (kz1_{j} + 2 * kz2_{j} + 2 * kz3_{j} + kz4_{j})" for j in range(nz)]
        # the sample at the step start shows the input applied from then on
        if not force_model:
            step += ["if NREC[i] > 0 and RK[i, NREC[i] - 1] == k:",
                     "    RS[i, NREC[i] - 1, 0] = u00",
                     "    RS[i, NREC[i] - 1, 1] = u01"]
        step += [*[f"xb{k} = x{k}" for k in range(2)]]
        step += [f"x{k} = n{k}" for k in range(nx)] + [f"z{j} = nzz{j}" for j in range(nz)]
        step += ["up0 = u00", "up1 = u01", "M[i, LAST_V] = u00", "M[i, LAST_W] = u01", "k += 1",
                 "k_step = k", "t = round(k * dt, 12)"]
        return step

    def finite_check(leave: str) -> list[str]:
        """A non-finite new state ends the run (then ``leave``: the statement that stops the robot's steps)."""
        finite = " and ".join([f"math.isfinite(x{k})" for k in range(nx)] + [f"math.isfinite(z{j})" for j in range(nz)])
        return [
            f"if not ({finite}):",
            "    finish(i, 4, t, 1, q)",
            *[f"    x{k} = 0.0 if x{k} != x{k} else min(max(x{k}, -1.7976931348623157e308), 1.7976931348623157e308)" for k in range(nx)],
            *[f"    z{j} = 0.0 if z{j} != z{j} else min(max(z{j}, -1.7976931348623157e308), 1.7976931348623157e308)" for j in range(nz)],
            f"    {leave}",
        ]

    return LoopBlocks(X, point, start_block, lyapunov_expr_block, end_of_step_block, clearance_block, stops_block, record_block,
                      integrate, finite_check, load, store, senses, derived)


def generate_source(definition: Definition, *, nx: int, integrator: str, hold: int, has_world: bool,
                    force_model: bool, parallel: bool) -> str:
    """The source of ``run_robots`` for a definition (see :func:`closed_loop`)."""
    b = loop_blocks(definition, nx=nx, integrator=integrator, hold=hold, has_world=has_world, force_model=force_model)
    X, point, end_of_step_block, clearance_block = b.X, b.point, b.end_of_step_block, b.clearance_block
    stops_block, record_block, lyapunov_expr_block = b.stops_block, b.record_block, b.lyapunov_expr_block
    load, store, senses, derived = b.load, b.store, b.senses, b.derived
    step = [
        *b.integrate(),
        *b.finite_check("break"),
        point(X, "t", "YR"),
        end_of_step_block(""),
        f"if STATUS[i] == 0:\n    M[i, PATH_LENGTH] += math.hypot(x0 - xb0, x1 - xb1)",
        clearance_block(False, ""),
        "going_before = STATUS[i] == 0",
        stops_block("k == n_steps", ""),
        "if going_before and (STATUS[i] != 0 or (record_all and (every == 1 or k % every == 0))):",
        record_block("    "),
        "if STATUS[i] != 0:",
        "    break",
    ]
    step_src = textwrap.indent("\n".join(step), " " * 12)

    init = "\n".join([
        "if k < 0:",
        "    k = 0",
        "    k_step = 0",
        "    t = 0.0",
        textwrap.indent(b.start_block(), "    "),
        textwrap.indent(end_of_step_block(""), "    "),
        textwrap.indent(clearance_block(True, ""), "    "),
        "    going_before = STATUS[i] == 0",
        textwrap.indent(stops_block("False", ""), "    "),
        textwrap.indent(record_block(""), "    "),
    ])

    buffers = "pass"
    if senses:  # the ring's readings at the state (YR) and at an integrator stage (YS), work arrays
        buffers = "\n".join([
            "n_rays = ring[0].shape[0]",
            "YR2 = np.empty((1, n_rays))",
            "YR = YR2[0]",
            "YS2 = np.empty((1, n_rays))",
            "YS = YS2[0]",
            "RSC = np.empty((5, n_rays))",
            "RNC = np.empty(world[0].shape[0], np.int64)",
            "RNL = np.empty(world[4].shape[0], np.int64)",
            # the ring's reach from the body centre (the travel bound of the casts, see loop_blocks)
            "ring_reach = 0.0",
            "for kr_ in range(n_rays):",
            "    ring_reach = max(ring_reach, math.hypot(ring[0][kr_, 0], ring[0][kr_, 1]) + ring[2][kr_])",
            f"ring_reach += {_RING_REACH_SLACK}",
            "ring_x = 0.0",
            "ring_y = 0.0",
            "ring_free = math.nan  # not measured yet",
        ])
    if senses or derived:
        buffers += "\n" + point(X, "t", "YR")

    metric_constants = "\n".join(f"{name.upper()} = {j}" for j, name in enumerate(METRICS))
    loop = "prange" if parallel else "range"
    # numba's parallel loop counts in uint64: the robot body takes an int64 index from it as from
    # a single robot's call (one compiled signature of the body, not two)
    index = "np.int64(i)" if parallel else "i"
    src = f'''
import math

import numpy as np

{metric_constants}


def run_one(i, X, Z, Q, UP, H, STEP, STATUS, M, LYIN, ZT, p, m, world, ring, radius, n_steps, dt, every,
            record_all, stop_goal, stop_collision, rtol, atol, zeno_window, max_jumps, n_keys,
            RK, RX, RS, RQ, RL, RZ, NREC, EV, EVP, EVN, room):
    n_window = ZT.shape[1]
    if STATUS[i] != 0:
        return
{textwrap.indent(load, " " * 4)}
    k = STEP[i]
    k_step = k
    t = round(k * dt, 12)
{textwrap.indent(buffers, " " * 4)}
{textwrap.indent(init, " " * 4)}
    if STATUS[i] == 0:
        while k < n_steps and EVN[i] <= room:
{step_src}
{textwrap.indent(store, " " * 4)}
    if STATUS[i] != 0:  # the samples after a run's end repeat its last one
        last = max(NREC[i], 1) - 1
        for s in range(last + 1, RK.shape[1]):
            RK[i, s] = RK[i, last]
            RQ[i, s] = RQ[i, last]
            RL[i, s] = RL[i, last]
            for c in range(3):
                RX[i, s, c] = RX[i, last, c]
            for c in range(2):
                RS[i, s, c] = RS[i, last, c]
            for c in range(RZ.shape[2]):
                RZ[i, s, c] = RZ[i, last, c]


def run_robots(X, Z, Q, UP, H, STEP, STATUS, M, LYIN, ZT, p, m, world, ring, radius, n_steps, dt, every,
               record_all, stop_goal, stop_collision, rtol, atol, zeno_window, max_jumps, n_keys,
               RK, RX, RS, RQ, RL, RZ, NREC, EV, EVP, EVN, room):
    for i in {loop}(X.shape[0]):
        run_one({index}, X, Z, Q, UP, H, STEP, STATUS, M, LYIN, ZT, p, m, world, ring, radius, n_steps, dt, every,
                record_all, stop_goal, stop_collision, rtol, atol, zeno_window, max_jumps, n_keys,
                RK, RX, RS, RQ, RL, RZ, NREC, EV, EVP, EVN, room)
'''
    # `finish(...)` lines are a macro over the status and metric arrays (numba and Python alike)
    src = _inline_finish(src)
    return src


def _inline_finish(src: str) -> str:
    """Replace ``finish(i, status, t, failure, q)`` lines by their statements."""
    out = []
    for line in src.split("\n"):
        stripped = line.lstrip()
        if stripped.startswith("finish(i, "):
            indent = line[: len(line) - len(stripped)]
            args = [a.strip() for a in stripped[len("finish("):-1].split(",")]
            _, status, t, failure, q = args
            body = [
                "if STATUS[i] == 0:",
                f"    STATUS[i] = {status}",
                f"    M[i, T_END] = {t}",
            ]
            if failure != "0":
                body += [f"    M[i, FAILURE] = {failure}", f"    M[i, FAILURE_MODE] = {q}"]
            out.extend(indent + b for b in body)
        else:
            out.append(line)
    return "\n".join(out)


def law_globals(definition: Definition, model: Any, *, has_world: bool, target: str,
                cast: str = "cast_body_rays_one") -> dict[str, Any]:
    """The names a generated loop calls: the definition's and the model's laws lowered for ``target``,
    the clearance kernels (with ``has_world``) and the ring's ``cast_ring`` (the kernel ``cast`` of
    :mod:`hybridnav.geometry`).

    With ``"numba"`` the mode flows and the guards' margins, and every law they call, are inlined
    into the loop's body by numba (``inline="always"``). A law call left to LLVM's inliner stays a
    call where the law is large (the ``gtg_ao_fw`` flows, its progress guard), and such a call
    passes the parameter tuple flattened through the stack: ~100 machine words for
    ``GtgAoFwParams`` (each array 7), copied from the body's frame at every step, several times
    slower than it needs where the copy's loads alias its stores modulo 4 KiB (docs/seed002.md,
    Limits: "Law calls in the generated loop")."""
    if target == "numba":
        from hybridnav._numba import configure

        configure()  # the cache directory and the compile notice, before numba is imported
        namespace = numba_xp()
        import numba

        def compile_law(fn: Any) -> Any:
            return numba.njit(error_model="numpy")(fn)

        def inline_law(fn: Any) -> Any:
            return numba.njit(error_model="numpy", inline="always")(fn)

        inline_law.lowering_key = "inline"  # type: ignore[attr-defined]  # lowered apart from compile_law's
    else:
        namespace = scalar_xp
        compile_law = inline_law = None  # type: ignore[assignment]

    def low(fn: Any) -> Any:
        return lower(fn, namespace, compile=compile_law)

    def low_inline(fn: Any) -> Any:
        return lower(fn, namespace, compile=inline_law)

    glb: dict[str, Any] = {}
    for mi, mode in enumerate(definition.all_modes):
        for kind, fn in (("flow", mode.flow), ("lyap", mode.lyapunov), ("key", mode.lyapunov_key)):
            if fn is not None:
                glb[_law_name(kind, mi)] = (low_inline if kind == "flow" else low)(fn)
    for ti, tr in enumerate(definition.all_transitions):
        glb[_law_name("margin", ti)] = low_inline(tr.margin)
        if tr.reset is not None:
            glb[_law_name("reset", ti)] = low(tr.reset)
        for fi, (_, fn) in enumerate(tr.detail):
            glb[_law_name("detail", ti, fi)] = low(fn)
    glb["limit_law"] = low(model.limit_law)
    glb["derivative_law"] = low(model.derivative_law)
    if model.exact_law is not None:
        glb["exact_law"] = low(model.exact_law)
    if model.command_law is not None:
        glb["command_law"] = low(model.command_law)
    if has_world:
        from hybridnav import geometry

        if target == "numba":
            from hybridnav._numba import Kernel, compiled

            for name in ("signed_distance_one", "swept_clearance_one"):
                fn = getattr(geometry, name)  # a lazy kernel until the first kernel compiles
                glb[name] = compiled(fn) if isinstance(fn, Kernel) else fn
        else:
            glb["signed_distance_one"] = pure_python(geometry.signed_distance_one)
            glb["swept_clearance_one"] = pure_python(geometry.swept_clearance_one)
    if definition.perception_type is not None:
        glb["Y"] = definition.perception_type
        for j, (stage, before) in enumerate(zip(definition.derived_stages, definition.stage_types)):
            glb[f"YP{j}"] = before
            glb[_law_name("derive", j)] = low(stage.derive)
    if RANGE_RING in definition.perception:
        from hybridnav import geometry

        if target == "numba":
            from hybridnav._numba import Kernel, compiled

            fn = getattr(geometry, cast)
            glb["cast_ring"] = compiled(fn) if isinstance(fn, Kernel) else fn
            fn = geometry.reach_margin
            glb["reach_margin"] = compiled(fn) if isinstance(fn, Kernel) else fn
        else:
            glb["cast_ring"] = pure_python(getattr(geometry, cast))
            glb["reach_margin"] = pure_python(geometry.reach_margin)
    return glb


_PROGRAMS: dict[tuple[Any, ...], ClosedLoop] = {}


def parallel_params(params: Any) -> bool:
    """Whether numba's parallel loop over robots takes ``params`` as its ``p``: a named tuple whose
    fields are numbers or arrays (its parallel region does not take a tuple among them, e.g. a
    nested named tuple)."""
    return not any(isinstance(value, tuple) for value in params)


def closed_loop(definition: Definition, model: Any, *, integrator: str, hold: int, has_world: bool,
                target: str, parallel: bool = True) -> ClosedLoop:
    """The generated closed loop of ``definition`` on ``model``'s laws, for ``target``.

    Parameters
    ----------
    definition : Definition
    model : RobotModel
        Its class's laws (``limit_law``, ``derivative_law``, ``exact_law``, ``command_law``).
    integrator : {"euler", "rk4", "exact"}
    hold : int
        Steps per controller sample (0: evaluated at every integrator stage).
    has_world : bool
        Whether there are obstacles or walls to measure clearance against.
    target : {"scalar", "numba"}
    parallel : bool
        With ``"numba"``: the robots in parallel (see :func:`parallel_params`), else one after the other.

    Returns
    -------
    ClosedLoop
        ``run(X, Z, Q, UP, H, STEP, STATUS, M, LYIN, ZT, p, m, world, ring, radius, n_steps, dt, every,
        record_all, stop_goal, stop_collision, rtol, atol, zeno_window, max_jumps, n_keys, RK, RX,
        RS, RQ, RL, RZ, NREC, EV, EVP, EVN, room)`` advances robot ``i`` (rows of the state arrays)
        until it ends or its event count passes ``room``.
    """
    force_model = model.input_kind == "force"
    parallel = parallel and target == "numba"
    key = (id(definition), type(model), integrator, hold, has_world, target, parallel)
    hit = _PROGRAMS.get(key)
    if hit is not None:
        return hit
    n_details = max((len(t.detail) for t in definition.all_transitions), default=0)
    source = generate_source(definition, nx=model.nx, integrator=integrator, hold=hold, has_world=has_world,
                             force_model=force_model, parallel=target == "numba")
    glb = law_globals(definition, model, has_world=has_world, target=target)
    if target == "numba":
        import numba

        glb["prange"] = numba.prange
        module, cached = _load_module(source, glb, to_file=True)
        # the robot body compiles in numba's plain pipeline; only the small loop over robots
        # goes through the (slow to compile) parallel one
        module.run_one = numba.njit(error_model="numpy", cache=cached)(module.run_one)
        if parallel:
            run = _one_robot_serially(numba.njit(parallel=True, error_model="numpy", cache=cached)(module.run_robots),
                                      module.run_one)
        else:  # the same source (so the same cached robot body), its prange a plain range: a small compile
            run = numba.njit(error_model="numpy")(module.run_robots)
    else:
        from hybridnav.sim._inline import INLINER_DIGEST, inline_laws

        laws = {name for name, value in glb.items() if is_law(value)}
        # file-backed with its bytecode, so a later process neither rewrites, inlines nor compiles
        # again (the rewrites are the cache key's salt)
        module, _ = _load_module(source, glb, to_file=True, lists=True,
                                 rewrite=lambda text: inline_laws(text, glb, laws),
                                 salt=INLINER_DIGEST, prefix="scalar_loop")
        run = _with_lists(module.run_robots)
    program = ClosedLoop(run, source, target, n_details)
    _PROGRAMS[key] = program
    return program


def compiled_loop_count() -> int:
    """How many closed loops this process has compiled (or loaded from the cache) with numba."""
    return sum(program.target == "numba" for program in _PROGRAMS.values())


def _one_robot_serially(run_robots: Any, run_one: Any) -> Any:
    """``run_robots`` (the parallel loop over robots), but a single robot through ``run_one``
    directly: one robot cannot be shared between threads, and entering the parallel region costs
    more than a short run (the threads' start and spin, milliseconds on a loaded machine)."""

    def run(X: np.ndarray, *args: Any) -> None:
        if X.shape[0] == 1:
            run_one(0, X, *args)
        else:
            run_robots(X, *args)

    return run


def _on_python_lists(source: str) -> str:
    """The generated source rewritten to index nested Python lists instead of arrays:
    ``A[i, j]`` becomes ``A[i][j]`` and ``A.shape[k]`` becomes ``len(A[0]...[0])`` (``k`` zeros).

    In plain Python, reading an array element makes a NumPy scalar, and arithmetic on NumPy
    scalars is several times slower than on floats; lists hold Python floats and ints. (A text
    rewrite: the generated source has no list displays, only subscripts, after a name or a
    closing bracket.)"""
    out: list[str] = []
    stack: list[str] = []  # open brackets; "," in a subscript at its own depth becomes "]["
    comment = False
    for pos, char in enumerate(source):
        comment = (comment or char == "#") and char != "\n"
        if comment:
            pass
        elif char in "([":
            subscript = char == "[" and pos > 0 and (source[pos - 1].isalnum() or source[pos - 1] in "_])")
            stack.append("s" if subscript else char)
        elif char in ")]":
            stack.pop()
        elif char == "," and stack and stack[-1] == "s":
            out.append("][")
            continue
        out.append(char)
    assert not stack, "unbalanced brackets in the generated source"
    text = "".join(out)
    return re.sub(r"(\w+)\.shape\[(\d)\]", lambda m: f"len({m[1]}{'[0]' * int(m[2])})", text)


def _with_lists(run: Any) -> Any:
    """``run`` (generated by :func:`_on_python_lists`) called with the array arguments as nested
    lists, whose contents are copied back into the arrays afterwards (the arrays are the
    in-out buffers of the compiled target)."""

    def run_on_lists(*args: Any) -> None:
        lists = [a.tolist() if isinstance(a, np.ndarray) else a for a in args]
        try:
            run(*lists)
        finally:
            for array, values in zip(args, lists):
                if isinstance(array, np.ndarray) and array.size:
                    array[...] = values

    return run_on_lists


def _load_module(source: str, glb: dict[str, Any], *, to_file: bool, rewrite: Any = None,
                 salt: str = "", prefix: str = "closed_loop", lists: bool = False) -> tuple[Any, bool]:
    """Execute the generated source as a module: from a file in the cache directory when
    ``to_file`` (so numba can cache the compiled kernel next to it, and Python the bytecode),
    else in memory. With ``lists``, the module is the source rewritten by :func:`_on_python_lists`
    (its arguments nested lists); ``rewrite`` (text to text, e.g. inlining, the same results) is
    applied after it. Both rewrite the source once, before it is written (``rewrite`` not in
    memory: it would cost every process); ``salt`` names ``rewrite``'s version; ``prefix`` starts
    the module's name.

    The file name carries a digest of the source, of the rewrites and of every function it calls
    (the laws and their callees, to their bytecode, and the options numba compiles them with, e.g.
    inlining), so a changed law never meets a stale compiled kernel. Returns the module and whether
    it is file-backed."""
    digest = hashlib.sha256(source.encode())
    digest.update(salt.encode())
    if lists:
        digest.update(code_digest(_on_python_lists).encode())
    for name in sorted(glb):
        digest.update(code_digest(glb[name]).encode())
        options = getattr(glb[name], "targetoptions", None)
        if options:
            digest.update(repr(sorted(options.items())).encode())
    name = f"{prefix}_{digest.hexdigest()[:24]}"
    rewrite = rewrite if rewrite is not None else (lambda text: text)
    if to_file:
        try:
            from hybridnav._numba import generated_dir

            path = generated_dir() / f"{name}.py"
            if not path.exists():
                tmp = path.with_suffix(f".{os.getpid()}.tmp")
                tmp.write_text(rewrite(_on_python_lists(source) if lists else source))
                os.replace(tmp, path)
            spec = importlib.util.spec_from_file_location(name, path)
            assert spec is not None and spec.loader is not None
            module = importlib.util.module_from_spec(spec)
            module.__dict__.update(glb)
            sys.modules[name] = module  # numba's cached kernels name their module
            spec.loader.exec_module(module)
            return module, True
        except OSError:
            pass  # no writable cache: compile in memory, every process
    module = type(sys)(name)
    module.__dict__.update(glb)
    exec(compile(_on_python_lists(source) if lists else source, f"<{name}>", "exec"), module.__dict__)
    return module, False


def pure_python(fn: Any) -> Any:
    """A numba-compiled function as plain Python: its ``py_func`` with every compiled function it
    calls replaced likewise (so it runs without compiling anything)."""
    import types

    py = getattr(fn, "py_func", fn)
    glb = dict(py.__globals__)
    for name in py.__code__.co_names:
        value = glb.get(name)
        if value is not None and hasattr(value, "py_func"):
            glb[name] = pure_python(value)
    return types.FunctionType(py.__code__, glb, py.__name__, py.__defaults__, py.__closure__)
