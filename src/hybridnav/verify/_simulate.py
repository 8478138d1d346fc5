"""Sample trajectories of a :class:`VerifiableSystem` (``scipy.integrate.solve_ivp`` with events).

Used to look for counterexamples (a colliding trajectory makes ``safe`` False) and by the tests to
check that the enclosures hold every sampled trajectory. Each mode is integrated with its
``output_field`` when it has one (the simulator's form of the law, in output coordinates), else
with its field in its own chart; the effective margins of the outgoing transitions are event
functions, and a jump happens where one crosses 0 upwards (and at ``t = 0``, and again after each
jump, in priority order).
"""

from __future__ import annotations

import itertools
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy.integrate import solve_ivp

from hybridnav.errors import ZenoError
from hybridnav.verify._system import Box, Mode, Transition, VerifiableSystem
from hybridnav.xp import numpy_namespace as nxp

__all__ = ["HybridTrajectory", "envelope_violations", "sample_initial_states", "simulate_hybrid"]

_EPS = 1e-9
_TINY = 1e-300  # an event value below 0 and above any margin's rounding (see simulate_hybrid)


@dataclass(frozen=True)
class _Segment:
    mode: str
    t0: float
    t1: float
    sol: Any  # OdeSolution or None (zero length)
    chart: bool  # integrated in chart coordinates
    start: np.ndarray  # state at t0 in the integration coordinates


@dataclass(frozen=True)
class HybridTrajectory:
    """One sampled trajectory.

    Attributes
    ----------
    z0 : ndarray of shape (n,)
        Initial state (output coordinates).
    params : mapping of str to float
        Parameter values used.
    events : tuple of (float, str, str, str)
        ``(t, from, to, reason)`` for every jump.
    t_end : float
        Where the simulation stopped (the horizon unless it failed).
    """

    system: VerifiableSystem
    z0: np.ndarray
    params: Mapping[str, float]
    segments: tuple[_Segment, ...]
    events: tuple[tuple[float, str, str, str], ...]
    t_end: float

    def states(self, t: np.ndarray) -> np.ndarray:
        """Output states at times ``t`` (K,) in ``[0, t_end]`` -> (K, n) (the mode at a jump
        instant is the one entered)."""
        t = np.atleast_1d(np.asarray(t, dtype=float))
        out = np.full((t.size, self.system.n), np.nan)
        for seg in self.segments:
            sel = (t >= seg.t0) & (t <= seg.t1)
            if not sel.any():
                continue
            w = (np.repeat(seg.start[:, None], sel.sum(), axis=1) if seg.sol is None
                 else seg.sol(t[sel]))
            out[sel] = _to_output(self.system.mode(seg.mode), w, self.params, seg.chart).T
        return out

    def modes_at(self, t: np.ndarray) -> list[str]:
        """Mode names at times ``t``."""
        t = np.atleast_1d(np.asarray(t, dtype=float))
        names = []
        for ti in t:
            mode = self.segments[0].mode
            for seg in self.segments:
                if seg.t0 <= ti:
                    mode = seg.mode
            names.append(mode)
        return names


def _to_output(mode: Mode, w: np.ndarray, p: Mapping[str, float], chart: bool) -> np.ndarray:
    if not chart or mode.chart is None:
        return np.asarray(w, dtype=float)
    return np.array(mode.chart.from_chart(tuple(w), p, nxp), dtype=float)


def _margin(system: VerifiableSystem, tr: Transition, z: Sequence[Any], p: Mapping[str, float]) -> Any:
    if tr.guard is None:
        g = -system.mode(tr.source).invariant(tuple(z), p, nxp)
    else:
        g = tr.guard(tuple(z), p, nxp)
    inv = system.mode(tr.target).invariant
    return g if inv is None else np.minimum(g, inv(tuple(_reset(tr, z, p)), p, nxp))


def _reset(tr: Transition, z: Sequence[Any], p: Mapping[str, float]) -> np.ndarray:
    """The state after the jump of ``tr``."""
    if tr.reset is None:
        return np.asarray(z, dtype=float)
    return np.array([float(np.asarray(c)) for c in tr.reset(tuple(z), p, nxp)])


def _sampled(mode: Mode, z: np.ndarray, p: Mapping[str, float]) -> np.ndarray:
    """The state after a sampling instant in ``mode``."""
    if mode.sample is None:
        return z
    return np.array([float(np.asarray(c)) for c in mode.sample(tuple(z), p, nxp)])


def _jumps_now(system: VerifiableSystem, mode: str, z: np.ndarray, p: Mapping[str, float],
               t: float, events: list, limit: int) -> str:
    """Take every jump enabled at this instant (priority order). A margin within ``_EPS`` of 0
    (the one that just crossed, rounding) does not count: event functions take over from here."""
    for _ in range(limit):
        for tr in system.outgoing(mode):
            if float(_margin(system, tr, z, p)) > _EPS:
                events.append((t, mode, tr.target, tr.reason))
                mode = tr.target
                z[:] = _reset(tr, z, p)
                break
        else:
            return mode
    raise ZenoError(f"more than {limit} jumps at one instant", t=t, mode=mode)


def simulate_hybrid(system: VerifiableSystem, z0: Sequence[float], horizon: float, *,
                    params: Mapping[str, float] | None = None, rtol: float = 1e-10,
                    atol: float = 1e-12, max_jumps: int = 1000,
                    max_step: float = 0.02) -> HybridTrajectory:
    """Simulate one trajectory of ``system`` from ``z0`` over ``[0, horizon]``.

    Parameters
    ----------
    system : VerifiableSystem
    z0 : sequence of float
        Initial state in output coordinates, shape (n,).
    horizon : float
    params : mapping, optional
        Values overriding the nominal parameters.
    rtol, atol : float
        ``solve_ivp`` (DOP853) tolerances.
    max_jumps : int
        Bound on the number of jumps (raises ``ZenoError`` beyond, and for more than 50 jumps at
        one instant).
    max_step : float
        Longest integration step (s): events are looked for between steps, so a margin that
        rises above 0 and falls back within one step would be missed.

    Returns
    -------
    HybridTrajectory
    """
    p = dict(system.parameters)
    p.update(params or {})
    z = np.asarray(z0, dtype=float).copy()
    events: list[tuple[float, str, str, str]] = []
    segments: list[_Segment] = []
    mode = _jumps_now(system, system.initial_mode, z, p, 0.0, events, 50)
    t = 0.0
    period = system.period
    k_sample = 0
    if period is not None:
        z = _sampled(system.mode(mode), z, p)
    while t < horizon and len(events) <= max_jumps:
        stop = horizon if period is None else min(horizon, (k_sample + 1) * period)
        m = system.mode(mode)
        chart = m.output_field is None and m.chart is not None
        field = m.output_field or m.field
        w0 = np.array(m.chart.to_chart(tuple(z), p, nxp), dtype=float) if chart else z.copy()
        outgoing = system.outgoing(mode)

        def rhs(_t: float, w: np.ndarray, field=field) -> np.ndarray:
            return np.asarray(field(tuple(w), p, nxp), dtype=float)

        def make_event(tr: Transition, m=m, chart=chart):
            def ev(_t: float, w: np.ndarray) -> float:
                zz = _to_output(m, w, p, chart)
                g = float(_margin(system, tr, zz, p))
                # a margin exactly 0 has not become positive: solve_ivp would report a margin that
                # stays at 0 (a robot at rest on the zero level) as crossed at every step
                return g if g != 0.0 else -_TINY
            ev.terminal = True
            ev.direction = 1.0
            return ev

        evs = [make_event(tr) for tr in outgoing]
        # events are located between accepted steps: a step over a whole margin excursion (a
        # straight run past an obstacle, which DOP853 takes in one step) would miss it
        sol = solve_ivp(rhs, (t, stop), w0, method="DOP853", rtol=rtol, atol=atol,
                        events=evs or None, dense_output=True, max_step=max_step)
        if sol.status < 0:
            break
        t_new = float(sol.t[-1])
        segments.append(_Segment(mode, t, t_new, sol.sol, chart, w0))
        z = _to_output(m, sol.y[:, -1], p, chart)
        t = t_new
        if sol.status == 1:  # an event: the first transition (priority order) that fired
            fired = [k for k, te in enumerate(sol.t_events) if te.size]
            tr = outgoing[fired[0]]
            events.append((t, mode, tr.target, tr.reason))
            z = _reset(tr, z, p)
            mode = _jumps_now(system, tr.target, z, p, t, events, 50)
        if period is not None and stop < horizon and t >= stop:  # a sampling instant (after its jumps)
            k_sample += 1
            z = _sampled(system.mode(mode), z, p)
    if len(events) > max_jumps:
        raise ZenoError(f"more than {max_jumps} jumps", t=t, mode=mode)
    if not segments or segments[-1].t1 < t:
        segments.append(_Segment(mode, t, t, None, False, z.copy()))
    return HybridTrajectory(system, np.asarray(z0, dtype=float), p, tuple(segments), tuple(events), t)


def sample_initial_states(box: Box, *, params: Mapping[str, tuple[float, float]] | None = None,
                          grid: int = 2, random: int = 0,
                          rng: np.random.Generator | None = None) -> tuple[np.ndarray, list[dict[str, float]]]:
    """Sample states (and parameter values) from a box: a grid on every face (corners with
    ``grid = 2``), the centre, and uniform random points.

    Parameters
    ----------
    box : Box
    params : mapping of str to (float, float), optional
        Parameter intervals; grid points take their ends, random points uniform values.
    grid : int
        Points per coordinate on the face grids (``>= 2``).
    random : int
        Uniform samples from the interior.
    rng : numpy.random.Generator, optional

    Returns
    -------
    states : ndarray of shape (M, n)
    param_values : list of dict
        One mapping per state.
    """
    rng = rng if rng is not None else np.random.default_rng(0)
    params = dict(params or {})
    lo = np.concatenate([box.lo, [v[0] for v in params.values()]])
    hi = np.concatenate([box.hi, [v[1] for v in params.values()]])
    n = box.lo.shape[0]
    axes = [np.linspace(a, b, grid) if b > a else np.array([a]) for a, b in zip(lo, hi)]
    pts = []
    for combo in itertools.product(*[range(len(a)) for a in axes]):
        on_face = any(c in (0, len(axes[k]) - 1) and len(axes[k]) > 1 for k, c in enumerate(combo))
        if on_face or all(len(a) == 1 for a in axes):
            pts.append([axes[k][c] for k, c in enumerate(combo)])
    pts.append(0.5 * (lo + hi))
    if random:
        pts.extend(lo + (hi - lo) * rng.random((random, lo.size)))
    P = np.unique(np.asarray(pts, dtype=float), axis=0)
    names = list(params)
    return P[:, :n], [dict(zip(names, row[n:])) for row in P]


def envelope_violations(system: VerifiableSystem, box: Box, envelope: Any, *,
                        params: Mapping[str, tuple[float, float]] | None = None, grid: int = 2,
                        random: int = 8, seed: int = 0, per_step: int = 3,
                        tol: float = 1e-7) -> tuple[int, list[str]]:
    """Check an :class:`~hybridnav.verify.Envelope` against sampled trajectories.

    Trajectories from :func:`sample_initial_states` are simulated by :func:`simulate_hybrid`
    and compared with each step's enclosure at ``per_step`` times (ends included) and with the
    enclosure at each step end.

    Parameters
    ----------
    system, box : VerifiableSystem, Box
    envelope : Envelope
    params : mapping, optional
        Uncertain parameters (sampled like the states).
    grid, random, seed : int
        Sampling (see :func:`sample_initial_states`).
    per_step : int
        Times checked per step.
    tol : float
        Slack for the sampler's own error (m, rad).

    Returns
    -------
    count : int
        Trajectories simulated.
    violations : list of str
        One message per trajectory that leaves the envelope (empty when sound).
    """
    env = envelope
    states, pvals = sample_initial_states(box, params=params, grid=grid, random=random,
                                          rng=np.random.default_rng(seed))
    frac = np.linspace(0.0, 1.0, per_step)
    times = (env.t0[:, None] + (env.t1 - env.t0)[:, None] * frac[None, :]).reshape(-1)
    step = np.repeat(np.arange(env.n_steps), per_step)
    out: list[str] = []
    for z0, pv in zip(states, pvals):
        traj = simulate_hybrid(system, z0, float(env.t1[-1]), params=pv)
        sel = times <= traj.t_end
        z = traj.states(times[sel])
        lo = env.lo[step[sel]] - tol
        hi = env.hi[step[sel]] + tol
        bad = np.flatnonzero(~np.all((z >= lo) & (z <= hi), axis=1))
        if bad.size:
            b = bad[0]
            out.append(f"from {z0.tolist()} (params {pv}) at t={times[sel][b]:.6g}: {z[b].tolist()} "
                       f"outside [{lo[b].tolist()}, {hi[b].tolist()}]")
            continue
        k = np.flatnonzero(env.t1 <= traj.t_end)
        ze = traj.states(env.t1[k])
        bad = np.flatnonzero(~np.all((ze >= env.end_lo[k] - tol) & (ze <= env.end_hi[k] + tol), axis=1))
        if bad.size:
            b = bad[0]
            out.append(f"from {z0.tolist()} (params {pv}) at the end of step {k[b]} "
                       f"(t={env.t1[k[b]]:.6g}): {ze[b].tolist()}")
    return int(states.shape[0]), out
