"""Discrete-event synthesis: the seed-004 follower supervisor and a transfer line of growing size.

Plain script (not part of the test run)::

    .venv/bin/python benchmarks/bench_des.py [--max-n 7] [--repeat 5]

Prints

1. the follower synthesis (sizes, libFAUDES time, pure-Python time) and the batch runtime's cost
   per control cycle;
2. a transfer line of n machines (idle/working/down, start and repair controllable, finish and
   breakdown not) with n−1 one-slot buffers as the specification (no overflow, no underflow):
   libFAUDES ``Parallel`` + ``SupCon`` alone ("core"), the same through ``hybridnav.des``
   (including conversion to and from libFAUDES), and the pure-Python reference, with ratios.

Reference (PERFORMANCE.md, libFAUDES 2.34.5): 729 plant states → 3 072 supervisor states in
0.07 s; a pure-Python implementation (DESops) ≈ 380× slower.
"""

from __future__ import annotations

import argparse
import time
from collections.abc import Callable

import numpy as np

from hybridnav import des
from hybridnav.des import Automaton
from hybridnav.des import _reference as ref
from hybridnav.des._faudes import faudes_module, to_faudes
from hybridnav.des.formation import (
    SupervisorRuntime,
    plant_components,
    specification_components,
    synthesize_follower_supervisor,
)


def best_of(repeat: int, fn: Callable[[], object]) -> tuple[float, object]:
    """Minimum wall time over ``repeat`` calls, and the last result."""
    times = []
    out = None
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t0)
    return min(times), out


def machine(i: int) -> Automaton:
    return Automaton.build(
        transitions=[
            ("I", f"s{i}", "W"),
            ("W", f"f{i}", "I"),
            ("W", f"b{i}", "D"),
            ("D", f"r{i}", "I"),
        ],
        initial="I",
        marked=["I"],
        controllable=[f"s{i}", f"r{i}"],
        name=f"M{i}",
    )


def buffer(i: int) -> Automaton:
    return Automaton.build(
        transitions=[("E", f"f{i}", "F"), ("F", f"s{i + 1}", "E")],
        initial="E",
        marked=["E"],
        name=f"B{i}",
    )


def follower(repeat: int) -> None:
    faudes_module()
    t_fa, res = best_of(repeat, synthesize_follower_supervisor)
    sizes = res.sizes()  # type: ignore[union-attr]
    comps, specs = plant_components(), specification_components()

    def pure() -> Automaton:
        return ref.supcon(ref.sync(*comps), ref.sync(*specs))

    t_py, sup_py = best_of(repeat, pure)
    same = des.language_equal(sup_py, res.supervisor) and des.language_equal(  # type: ignore[union-attr]
        sup_py,
        res.supervisor,
        marked=True,  # type: ignore[union-attr]
    )
    print("== follower supervisor (seed 004) ==")
    print(
        f"plant {sizes['plant_states']} states / {sizes['plant_transitions']} transitions, "
        f"spec {sizes['spec_states']} / {sizes['spec_transitions']}, "
        f"supervisor {sizes['supervisor_states']} / {sizes['supervisor_transitions']} "
        f"(minimal {des.minimize(res.supervisor).n_states} states)"  # type: ignore[union-attr]
    )
    print(
        f"controllable {res.controllable}, nonblocking {res.nonblocking}, "  # type: ignore[union-attr]
        f"collision reachable in plant {res.forbidden_reachable_in_plant}, "  # type: ignore[union-attr]
        f"in closed loop {res.forbidden_reachable}"  # type: ignore[union-attr]
    )
    print(
        f"synthesis: libFAUDES {t_fa * 1e3:.2f} ms (compose + SupCon + conversion), "
        f"pure Python {t_py * 1e3:.2f} ms, ratio {t_py / t_fa:.1f}x, same language {same}"
    )
    rt = SupervisorRuntime.from_synthesis(res)  # type: ignore[arg-type]
    rng = np.random.default_rng(0)
    for n in (1, 100, 10_000):
        q = rt.initial_states(n)
        cases = rng.integers(1, 8, size=(50, n))
        valid = rng.random((50, n)) > 0.05
        t0 = time.perf_counter()
        for k in range(50):
            q, _ = rt.advance(q, cases[k], valid[k])
        dt = (time.perf_counter() - t0) / 50
        print(
            f"runtime.advance: N={n:>6}: {dt * 1e6:8.1f} µs per cycle "
            f"({dt / n * 1e9:8.1f} ns/robot)"
        )


def transfer_line_problem(n: int) -> dict[str, Callable[[], object]]:
    """Synthesis of the n-machine line three ways: libFAUDES core, hybridnav API, pure Python."""
    fa = faudes_module()
    machines = [machine(i) for i in range(1, n + 1)]
    buffers = [buffer(i) for i in range(1, n)]
    g_machines = [to_faudes(m) for m in machines]
    g_buffers = [to_faudes(b) for b in buffers]
    controllable = [e for m in machines for e in m.controllable]

    def core() -> int:
        plant = g_machines[0]
        for g in g_machines[1:]:
            nxt = fa.System()
            fa.Parallel(plant, g, nxt)
            plant = nxt
        for e in controllable:
            plant.SetControllable(e)
        spec = fa.Generator()
        spec.Assign(g_buffers[0])
        for g in g_buffers[1:]:
            spec = fa.Parallel(spec, g)
        fa.InvProject(spec, plant.Alphabet())
        sup = fa.Generator()
        fa.SupCon(plant, spec, sup)
        return int(sup.Size())

    def api() -> Automaton:
        return des.supcon(des.sync(*machines), des.sync(*buffers))

    def pure() -> Automaton:
        return ref.supcon(ref.sync(*machines), ref.sync(*buffers))

    def sizes() -> tuple[int, int]:
        return des.sync(*machines).n_states, des.sync(*buffers).n_states

    return {"core": core, "api": api, "pure": pure, "sizes": sizes}


def transfer_line(max_n: int, repeat: int) -> None:
    print("\n== transfer line: n machines, n-1 one-slot buffers (monolithic SupCon) ==")
    print(
        f"{'n':>2} {'plant':>6} {'spec':>5} {'sup':>7} {'core [s]':>9} {'api [s]':>9} "
        f"{'python [s]':>10} {'py/core':>8} {'py/api':>7}"
    )
    for n in range(2, max_n + 1):
        problem = transfer_line_problem(n)
        reps = repeat if n <= 6 else 1
        t_core, sup_size = best_of(reps, problem["core"])
        t_api, sup = best_of(reps, problem["api"])
        t_py, sup_py = best_of(reps, problem["pure"])
        plant_states, spec_states = problem["sizes"]()  # type: ignore[misc]
        assert isinstance(sup, Automaton) and isinstance(sup_py, Automaton)
        assert sup.n_states == sup_size == sup_py.n_states
        if n <= 5:
            assert des.language_equal(sup, sup_py) and des.language_equal(sup, sup_py, marked=True)
        print(
            f"{n:>2} {plant_states:>6} {spec_states:>5} {sup_size:>7} {t_core:>9.4f} "
            f"{t_api:>9.4f} {t_py:>10.4f} {t_py / t_core:>7.1f}x {t_py / t_api:>6.1f}x"
        )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--max-n", type=int, default=7, help="largest transfer line (default 7)")
    parser.add_argument("--repeat", type=int, default=5, help="best of this many runs")
    args = parser.parse_args()
    follower(args.repeat)
    transfer_line(args.max_n, args.repeat)
    print(
        f"\n({faudes_module().Version()}; times are the best of {args.repeat} runs, "
        f"one run for n > 6)"
    )


if __name__ == "__main__":
    main()
