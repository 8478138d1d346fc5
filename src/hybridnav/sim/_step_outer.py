"""The generated closed loop for robots that interact: step-outer.

Where the robots of a run see or touch each other (formations whose followers perceive a leader,
range rings that see other robots' bodies, robot-robot collisions), every robot of a run must
finish a step before any is sensed again. Each step, every robot integrates against a *snapshot*
of all poses taken at the step start; then every robot is sensed at its new state against the new
snapshot. The per-robot code is the robot-outer loop's (:func:`~hybridnav.sim._closed_loop.loop_blocks`),
generated for each group of robots (a ``robots`` entry of the scenario) as phase functions that
loop over the group's robots (chunks of them in a ``prange`` when compiled):

- ``begin``: at ``t = 0``, the Lyapunov values, the readings and the jumps there;
- ``advance``: one integrator step from the step start (the readings against the other bodies of
  the snapshot; the leader's state as the reference engine estimates it);
- ``settle``: at the new states, the readings against the new snapshot, the jumps and the
  Lyapunov bookkeeping;
- ``collide``: path length, clearance to the world, then to the other robots of the run (their
  nearest body over the step, found through the snapshot's neighbour grid);
- ``record``: a sample.

Between phases the driver (:func:`~hybridnav.sim._fast.run_step_outer`) takes the snapshot,
indexes the bodies once per step in a neighbour grid (a cell list: time and memory linear in the
robots), applies the stop rules run by run (:func:`bookkeeping`: loops compiled with the phases)
and flushes the event buffers when one may not hold another instant's events. The
semantics are those of the NumPy reference engine (:mod:`hybridnav.sim._simulate`): the leader's
state is its pose and speeds at the step start, with the speeds' finite differences over the last
step at the step start and zero at the Runge-Kutta stages inside it, as the engine gives them.
"""

from __future__ import annotations

import math
import textwrap
from dataclasses import dataclass
from typing import Any

import numpy as np

from hybridnav._numba import jit
from hybridnav.laws import LEADER, RANGE_RING, TIME, Definition, lower, scalar_xp
from hybridnav.sim._closed_loop import (
    _CLEARANCE_MARGIN,
    METRICS,
    _inline_finish,
    _load_module,
    _on_python_lists,
    law_globals,
    loop_blocks,
    pure_python,
)

__all__ = ["StepOuter", "step_outer", "STEP_OUTER_STAGES", "PHASES", "grid_arrays", "obstacle_arrays", "derived_widths",
           "derived_columns", "Bookkeeping", "bookkeeping", "ROBOT_OWNER"]

#: Measured perception stages the step-outer loop supplies: the time, the range ring (cast against
#: the world and the other robots' bodies) and the leader's state.
STEP_OUTER_STAGES = (TIME.name, RANGE_RING.name, LEADER.name)

#: The phase functions of a group, in the order a step calls them (``begin`` once, at ``t = 0``).
PHASES = ("begin", "advance", "settle", "collide", "record")

#: Arguments of every phase function. Beyond those of the robot-outer loop (see
#: :func:`~hybridnav.sim._closed_loop.closed_loop`): ``RUN (n,)`` each robot's run and ``MEMBER (n,)``
#: its index among the robots of its run; ``near``: the bodies' neighbour grid (:func:`grid_arrays`);
#: ``LD (n, 7)`` the leader's state at the step start (speeds' finite differences included),
#: ``LS (n, 7)`` that at the integrator's inner stages; ``XB (n, 2)`` the positions at the step
#: start; ``YK (n, K)`` the ring's readings at the end of the last step, ``YDK (n, W)`` the derived
#: stages there (see :func:`derived_widths`); ``CB (n,)`` a lower bound on
#: the clearance to the world at the position (``-inf`` until measured: the robot-outer loop's
#: ``clear_bound``, kept from step to step, so that a step it proves can change no clearance metric
#: skips the swept clearance); ``RB (n,)`` the same for the clearance to the other robots
#: (``-inf`` until measured); ``SAMPLE (n,)`` which robots record now; ``k_now`` the step (its start
#: in ``advance``, its end after it); ``first``: ``collide`` at ``t = 0`` (static clearance);
#: ``XP (R * M, 2)`` the bodies' centres at the step start (``near[0]`` at ``t = 0``) and ``travel``
#: an upper bound on how much closer two bodies come over the step (twice the largest move; 0 at
#: ``t = 0``), for the robot-robot clearance in ``collide``.
ARGS = ("X, Z, Q, UP, H, STEP, STATUS, M, LYIN, ZT, p, m, world, ring, radius, dt, rtol, atol, zeno_window, "
        "max_jumps, n_keys, RK, RX, RS, RQ, RL, RZ, NREC, EV, EVP, EVN, RUN, MEMBER, near, LD, LS, XB, YK, YDK, CB, "
        "RB, SAMPLE, k_now, first, XP, travel")

#: ``M[i, collision_with]`` of a collision with robot ``j`` of the run: ``ROBOT_OWNER - j`` (obstacles
#: are their indices ``>= 0``; ``-1``: none).
ROBOT_OWNER = -2.0

#: The robot-robot clearance of robot ``i`` over the step (from ``XP`` to the snapshot ``near``;
#: after the world's, as the reference engine), into its metrics: the nearest other body of its
#: run, through the neighbour grid of the snapshot (``nearest_disc``), a collision with robot ``j``
#: of the run kept as ``ROBOT_OWNER - j``. ``RB[i]`` is a lower bound on it at the robot's position (the
#: last one computed minus ``travel`` for each step since: no pair closes in by more over a step);
#: a step whose bound can neither lower ``min_clear`` nor be a collision skips it (as ``CB`` the
#: world's; the margin covers the bound's rounding).
_ROBOT_CLEARANCE = f"""robot_bound = RB[i] - travel
proven = robot_bound > {_CLEARANCE_MARGIN} and robot_bound > M[i, MIN_CLEAR] + {_CLEARANCE_MARGIN}
if STATUS[i] == 0 and not proven:
    gap, other = nearest_disc(run * near[3][0] + member, XP, near[0], near[0], travel, near[1], near[2][3],
                              near[3][0], near[2][0], near[2][1], near[2][2], near[3][1], near[3][2], near[4],
                              near[5])
    robot_bound = gap
    if gap < M[i, MIN_CLEAR]:
        M[i, MIN_CLEAR] = gap
    if gap < 0.0 and M[i, T_COLLISION] != M[i, T_COLLISION]:
        M[i, T_COLLISION] = t
        M[i, COLLISION_WITH] = {ROBOT_OWNER} - other if other >= 0 else -1.0
RB[i] = robot_bound"""

T_END, T_COLLISION = METRICS.index("t_end"), METRICS.index("t_collision")

#: Robots per parallel work item (one call, its work arrays allocated once).
_CHUNK = 64

#: The ring's cast (``cast_body_rays_gridded_one``), with the other bodies of the grid ``near`` and
#: the world's obstacles tested through its obstacle grid (``near[7:12]``).
_AMONG = ", run, member, near, RDS"


@dataclass(frozen=True)
class StepOuter:
    """The phase functions of one group's generated loop, for one target.

    Attributes
    ----------
    phases : dict
        ``{name: function(*ARGS)}`` for each of :data:`PHASES`.
    source : str
    target : {"scalar", "numba"}
    n_details : int
        Detail fields per event (the largest count over transitions).
    """

    phases: dict[str, Any]
    source: str
    target: str
    n_details: int


def generate_step_outer_source(definition: Definition, *, nx: int, integrator: str, hold: int, has_world: bool,
                               force_model: bool, parallel: bool, widths: tuple[int, ...] | None = None) -> str:
    """The source of the phase functions of a definition (see :func:`step_outer`)."""
    b = loop_blocks(definition, nx=nx, integrator=integrator, hold=hold, has_world=has_world,
                    force_model=force_model, stages=STEP_OUTER_STAGES, cast_extra=_AMONG)
    X = b.X
    # the readings at the step start are those at the end of the last step (same state, same
    # snapshot): kept from there in YK, not cast again; so are the derived stages (in YDK) when
    # their widths are known
    kept = "for r_ in range(n_rays):\n    YR[r_] = YK[i, r_]"
    keep = "for r_ in range(n_rays):\n    YK[i, r_] = YR[r_]" if b.senses else ""
    if widths is None:
        here = b.point(X, "t", "YR", measure=kept)
        keep_derived = ""
    else:  # (after the jumps, which evaluate the stages that read the controller state again)
        here = "\n".join(([kept] if b.senses else []) + _derived_load(widths))
        keep_derived = "\n".join(_derived_store(widths))
    if hold and here:  # held flows read the readings only at their samples
        here = f"if k % {hold} == 0:\n" + textwrap.indent(here, "    ")
    prelude = "\n".join([
        "if STATUS[i] != 0:",
        "    continue",
        "YR = YR2[0]",
        "YS = YS2[0]",
        "run = RUN[i]",
        "member = MEMBER[i]",
        "YRL = LD[i]",
        "YSL = LS[i]",
        b.load,
        "k = k_now",
        "k_step = k",
        "t = round(k * dt, 12)",
    ])
    bodies = {
        "begin": [prelude, b.point(X, "t", "YR"), keep, b.start_block(), b.end_of_step_block(""), keep_derived,
                  b.store],
        "advance": [prelude, here, *b.integrate(), *b.finite_check("pass"), "XB[i, 0] = xb0", "XB[i, 1] = xb1",
                    b.store],
        "settle": [prelude, b.point(X, "t", "YR"), keep, b.end_of_step_block(""), keep_derived, b.store],
        "collide": [prelude, "clear_bound = CB[i]", "if first:", b.clearance_block(True, "    "), "else:",
                    "    xb0 = XB[i, 0]", "    xb1 = XB[i, 1]",
                    "    M[i, PATH_LENGTH] += math.hypot(x0 - xb0, x1 - xb1)", b.clearance_block(False, "    "),
                    "CB[i] = clear_bound", _ROBOT_CLEARANCE],
        "record": ["if not SAMPLE[i]:", "    continue", b.load, "k_step = k_now", b.record_block("")],
    }
    buffers = "\n".join([
        "n_window = ZT.shape[1]",
        "n_rays = ring[0].shape[0]",
        "YR2 = np.empty((1, n_rays))",
        "YS2 = np.empty((1, n_rays))",
        "RSC = np.empty((5, n_rays))",
        "RNC = np.empty(world[0].shape[0], np.int64)",
        "RNL = np.empty(world[4].shape[0], np.int64)",
        "RDS = np.empty((3, near[1].shape[0]))",
    ])
    loop = "prange" if parallel else "range"
    metric_constants = "\n".join(f"{name.upper()} = {j}" for j, name in enumerate(METRICS))
    parts = [f"import math\n\nimport numpy as np\n\n{metric_constants}\nCHUNK = {_CHUNK}\n"]
    for name, body in bodies.items():
        text = textwrap.indent("\n".join(part for part in body if part), " " * 8)
        parts.append(f'''
def {name}_chunk(lo, hi, {ARGS}):
{textwrap.indent(buffers, " " * 4)}
    for i in range(lo, hi):
{text}


def {name}({ARGS}):
    n = X.shape[0]
    for c in {loop}((n + CHUNK - 1) // CHUNK):
        {name}_chunk(c * CHUNK, min(n, (c + 1) * CHUNK), {ARGS})


def {name}_serial({ARGS}):
    n = X.shape[0]
    for c in range((n + CHUNK - 1) // CHUNK):
        {name}_chunk(c * CHUNK, min(n, (c + 1) * CHUNK), {ARGS})
''')
    return _inline_finish("\n".join(parts))


def derived_widths(definition: Definition, nx: int, params: Any, max_range: np.ndarray) -> tuple[int, ...] | None:
    """How each derived stage of ``definition`` is kept from the end of a step to the next step's
    start: ``0`` a number, ``w > 0`` a tuple of ``w`` numbers (read off the stages evaluated once
    in plain Python with ``params``, at rest at the origin, the ring reading ``max_range``);
    ``None`` when some stage gives anything else (e.g. a buffer): then they are evaluated again."""
    measured = {TIME.name: 0.0, RANGE_RING.name: [float(r) for r in max_range], LEADER.name: [0.0] * 7}
    values = [measured[st.name] for st in definition.perception if st.derive is None]
    x, z = (0.0,) * nx, (0.0,) * definition.nz
    widths = []
    for stage, before in zip(definition.derived_stages, definition.stage_types):
        try:
            value = lower(stage.derive, scalar_xp)(x, z if stage.reads_state else None,
                                                   before(*values) if values else None, params)
        except Exception:  # noqa: BLE001 - a stage that cannot be evaluated there is evaluated in the loop
            return None
        if type(value) is float:
            widths.append(0)
        elif isinstance(value, tuple) and value and all(type(v) is float for v in value):
            widths.append(len(value))
        else:
            return None
        values.append(value)
    return tuple(widths)


def _derived_columns(widths: tuple[int, ...]) -> list[tuple[int, int, int]]:
    """Per derived stage: its index, first column of ``YDK`` and width (see :func:`derived_widths`)."""
    out, column = [], 0
    for j, w in enumerate(widths):
        out.append((j, column, w))
        column += max(w, 1)
    return out


def _derived_store(widths: tuple[int, ...]) -> list[str]:
    """Statements keeping the derived stages ``YRD{j}`` in ``YDK[i]``."""
    lines = []
    for j, column, w in _derived_columns(widths):
        lines += [f"YDK[i, {column}] = YRD{j}"] if w == 0 else [f"YDK[i, {column + c}] = YRD{j}[{c}]" for c in range(w)]
    return lines


def _derived_load(widths: tuple[int, ...]) -> list[str]:
    """Statements reading the derived stages ``YRD{j}`` back from ``YDK[i]``."""
    return [f"YRD{j} = YDK[i, {column}]" if w == 0 else
            f"YRD{j} = ({''.join(f'YDK[i, {column + c}], ' for c in range(w))})"
            for j, column, w in _derived_columns(widths)]


def derived_columns(widths: tuple[int, ...] | None) -> int:
    """The columns ``W`` of ``YDK (n, W)`` for ``widths``."""
    return sum(max(w, 1) for w in widths) if widths else 0


_PROGRAMS: dict[tuple[Any, ...], StepOuter] = {}


def step_outer(definition: Definition, model: Any, *, integrator: str, hold: int, has_world: bool,
               target: str, widths: tuple[int, ...] | None = None) -> StepOuter:
    """The step-outer phase functions of ``definition`` on ``model``'s laws, for ``target``
    (``"scalar"``: plain Python, no numba import; ``"numba"``: compiled, robots in parallel);
    ``widths``: those of its derived stages (:func:`derived_widths`; ``None``: evaluated again at
    each step's start)."""
    key = (id(definition), type(model), integrator, hold, has_world, target, widths)
    hit = _PROGRAMS.get(key)
    if hit is not None:
        return hit
    n_details = max((len(t.detail) for t in definition.all_transitions), default=0)
    source = generate_step_outer_source(definition, nx=model.nx, integrator=integrator, hold=hold,
                                        has_world=has_world, force_model=model.input_kind == "force",
                                        parallel=target == "numba", widths=widths)
    glb = law_globals(definition, model, has_world=has_world, target=target, cast="cast_body_rays_among_one")
    if "cast_ring" in glb:  # the ring's cast with the world's obstacles tested through the grid
        from hybridnav import geometry

        cast = geometry.cast_body_rays_gridded_one
        if target == "numba":
            from hybridnav._numba import Kernel, compiled

            glb["cast_ring"] = compiled(cast) if isinstance(cast, Kernel) else cast
        else:
            glb["cast_ring"] = pure_python(cast)
    from hybridnav import geometry

    nearest = geometry.nearest_disc_one
    if target == "numba":
        from hybridnav._numba import Kernel, compiled

        glb["nearest_disc"] = compiled(nearest) if isinstance(nearest, Kernel) else nearest
    else:
        glb["nearest_disc"] = pure_python(nearest)
    phases: dict[str, Any] = {}
    if target == "numba":
        import numba

        glb["prange"] = numba.prange
        module, cached = _load_module(source, glb, to_file=True)
        for name in PHASES:  # the robots' bodies in numba's plain pipeline, the loop over chunks parallel
            chunk = numba.njit(error_model="numpy", cache=cached)(getattr(module, f"{name}_chunk"))
            setattr(module, f"{name}_chunk", chunk)
            phases[name] = _serial_below(
                numba.njit(parallel=True, error_model="numpy", cache=cached)(getattr(module, name)),
                numba.njit(error_model="numpy", cache=cached)(getattr(module, f"{name}_serial")))
    else:  # run on nested lists (see _on_python_lists), which the caller keeps for the whole run
        glb["prange"] = range
        source = _on_python_lists(source)
        module, _ = _load_module(source, glb, to_file=False)
        phases = {name: getattr(module, name) for name in PHASES}
    program = StepOuter(phases, source, target, n_details)
    _PROGRAMS[key] = program
    return program


#: Robots of a group from which a phase runs in parallel: below, one step of a few robots is shorter
#: than a parallel region's start and its threads' wait (which spins, burning CPU, between regions).
PARALLEL_FROM = 4096


def _serial_below(parallel: Any, serial: Any) -> Any:
    """``parallel`` (a phase with its chunks in a ``prange``), but ``serial`` for fewer than
    :data:`PARALLEL_FROM` robots."""

    def phase(X: Any, *args: Any) -> None:
        (parallel if X.shape[0] >= PARALLEL_FROM else serial)(X, *args)

    return phase


def obstacle_arrays(world: Any, target: str, reach: float) -> tuple[Any, ...]:
    """The world's obstacles as the ``near`` tuple's tail (see :func:`grid_arrays`): ``(use_grid,
    frame, shape, cell_start, items)`` of the :class:`~hybridnav.geometry._obstacle_grid.ObstacleGrid`
    of its circles and edge loops grown by ``reach`` (the largest of the rings', see
    :func:`~hybridnav.geometry.ring_reach`), used (``use_grid``) by the compiled loop
    from :data:`~hybridnav.geometry.GRID_FROM_OBSTACLES` obstacles on (plain Python and fewer
    obstacles scan them all)."""
    from hybridnav.geometry import GRID_FROM_OBSTACLES, ObstacleGrid

    obstacles = world.circles.shape[0] + world.loop_start.shape[0]
    use = target == "numba" and obstacles >= GRID_FROM_OBSTACLES
    grid = ObstacleGrid.of_world(world, reach) if use else ObstacleGrid(np.zeros((0, 3)), np.zeros((0, 3)))
    return (use, *grid.arrays())


def grid_arrays(centers: np.ndarray, radii: np.ndarray, bodies: Any = None,
                obstacles: tuple[Any, ...] = ()) -> tuple[Any, ...]:
    """The bodies of every run as the phase functions' ``near`` tuple: ``(centers (R * M, 2),
    radii (M,), frame [x0, y0, cell, r_max], shape [M, nx, ny], cell_start, order, sorted_centers)``
    of the :class:`~hybridnav.geometry.DiscGrid` ``bodies`` over ``centers (R, M, 2)``, or without
    one, of one cell per run (every body a candidate, in robot order, as the reference engine's
    dense discs; built without compiled code, for a few robots); then the world's ``obstacles``
    (:func:`obstacle_arrays`)."""
    runs, m = centers.shape[:2]
    r_max = float(radii.max(initial=0.0))
    if bodies is not None:
        nx, ny = bodies.shape
        return (bodies.centers, bodies.radii, np.array([bodies.origin[0], bodies.origin[1], bodies.cell, r_max]),
                np.array([m, nx, ny], np.int64), bodies.cell_start, bodies.order, bodies.sorted_centers, *obstacles)
    flat = np.ascontiguousarray(centers.reshape(-1, 2), dtype=float)
    return (flat, np.ascontiguousarray(radii, dtype=float), np.array([0.0, 0.0, 1.0, r_max]),
            np.array([m, 1, 1], np.int64), np.arange(runs + 1, dtype=np.int64) * m,
            np.arange(runs * m, dtype=np.int64), flat, *obstacles)


# The driver's bookkeeping between the phase functions, run by run (compiled with the "numba"
# target, plain Python with the "scalar" one: see :func:`bookkeeping`). Rows are a group's robots,
# ``RUN (n,)`` their runs; ``run_status (runs,)`` 0 while a run goes, else why it ended.

@jit(error_model="numpy")
def first_finished(STATUS, RUN, run_status, ended):  # pragma: no cover - compiled
    """Into ``ended (runs,)`` (left as it is where already set), for each run still going, the
    ``STATUS`` of its first robot that finished (a non-finite state, Zeno)."""
    for i in range(STATUS.shape[0]):
        run = RUN[i]
        if STATUS[i] != 0 and run_status[run] == 0 and ended[run] == 0:
            ended[run] = STATUS[i]


@jit(error_model="numpy")
def finish_with_run(STATUS, RUN, M, run_status, t):  # pragma: no cover - compiled
    """The robots still going of the runs that ended take their run's ``run_status`` and end at ``t``
    (their metric ``t_end``)."""
    for i in range(STATUS.shape[0]):
        code = run_status[RUN[i]]
        if STATUS[i] == 0 and code != 0:
            STATUS[i] = code
            M[i, T_END] = t


@jit(error_model="numpy")
def run_outcomes(M, Q, RUN, with_goal, at_goal, collided, reached):  # pragma: no cover - compiled
    """Per run (``collided``, ``reached``: ``(runs,)`` booleans, or-ed / and-ed into): a robot has
    collided; ``with_goal``: every robot is in the mode ``at_goal`` (-1: none is)."""
    for i in range(Q.shape[0]):
        run = RUN[i]
        if M[i, T_COLLISION] == M[i, T_COLLISION]:
            collided[run] = True
        if with_goal and Q[i] != at_goal:
            reached[run] = False


@jit(error_model="numpy")
def largest_travel(starts, ends):  # pragma: no cover - compiled
    """Twice the largest finite move of a body from ``starts`` to ``ends`` (both ``(R * M, 2)``): how
    much closer two bodies can come over the step (as :meth:`DiscGrid.nearest` bounds it).

    ``math.hypot`` (the move's length) only for the moves whose squared length comes within a
    relative 1e-12 of the largest finite one or overflows: the rounded
    squares are within a few ulps of the exact ones, so no other move can have the largest
    length, and the result is the largest ``hypot`` of all, bit for bit (a fraction of the time
    of a ``hypot`` per move)."""
    largest_square = 0.0
    for d in range(starts.shape[0]):
        dx = ends[d, 0] - starts[d, 0]
        dy = ends[d, 1] - starts[d, 1]
        square = dx * dx + dy * dy
        if square > largest_square and square < math.inf:  # (not NaN, not inf)
            largest_square = square
    # (below 1e-280 the squares may have lost precision to underflow: every move is measured)
    near_largest = largest_square * (1.0 - 1e-12) if largest_square > 1e-280 else 0.0
    largest = 0.0
    for d in range(starts.shape[0]):
        dx = ends[d, 0] - starts[d, 0]
        dy = ends[d, 1] - starts[d, 1]
        square = dx * dx + dy * dy
        if square >= near_largest:  # (inf too; a NaN square has a move that is not finite)
            moved = math.hypot(dx, dy)
            if moved > largest and math.isfinite(moved):
                largest = moved
    return 2.0 * largest


@dataclass(frozen=True)
class Bookkeeping:
    """The driver's bookkeeping functions for one target (compiled for ``"numba"``)."""

    first_finished: Any
    finish_with_run: Any
    run_outcomes: Any
    largest_travel: Any


def bookkeeping(target: str) -> Bookkeeping:
    """The bookkeeping functions above, compiled (``"numba"``) or as plain Python (``"scalar"``: no
    numba import)."""
    kernels = (first_finished, finish_with_run, run_outcomes, largest_travel)
    if target == "numba":
        from hybridnav._numba import Kernel, compiled

        return Bookkeeping(*(compiled(k) if isinstance(k, Kernel) else k for k in kernels))
    return Bookkeeping(*(pure_python(k) for k in kernels))
