r"""Synthesis of the follower's supervisor from plant components and a specification.

Plant ``G = init ‖ sonar ‖ leader ‖ motion ‖ sphere`` (libFAUDES ``Parallel``), each component one
concern of the follower; specification ``E = no_motion_in_sphere ‖ stop_only_on_intrusion``; the
supervisor is ``SupCon(G, E)`` (libFAUDES), the supremal controllable nonblocking sublanguage.

Components (controllable events ``ec*``, ``stop``; uncontrollable ``e1``, ``eu*``):

``init``
    i0 -e1-> i1 -ec0-> i2 (end of initialisation, then the start command). Marked: i2.
``sonar`` (reading and validation)
    off -ec0-> read; read -eu3-> read (reading error, read again); read -ec4-> valid;
    valid -ec2/eu3-> valid (the data are being analysed pair by pair); valid -eu1/eu4/stop-> stale
    (an intrusion or a stop makes the reading stale); stale -eu1/eu4/stop-> stale;
    valid, stale -ec1-> read (cycle closed, read again); stale -ec2-> read (resume after STOP).
    Marked: read.
``leader`` (leader tracking over the sonar pairs)
    idle -ec4-> ready; ready -ec2-> p1 (start the distance evaluation);
    p_k -ec2-> sel_k (pair k detects the leader); p_k -eu3-> p_(k+1) (no valid echo on pair k);
    p5 -eu2-> lost (leader lost); sel_k -ec3-> sel_k (motion on the case-k references);
    sel_k, lost -ec1/stop-> idle; ready -eu1/eu4-> idle (case 6 at the nearest-limit check);
    sel_k, lost -eu1/eu4-> self; idle -eu3/ec2-> idle. Marked: idle.
``motion`` (robot motion phases)
    halted -ec3-> driving; driving -ec3-> driving (a new motion command: keep moving);
    driving -ec1-> halted (segment done, distance respected); halted -eu2-> searching (the
    search manoeuvre starts when the leader is lost); searching -ec1-> halted;
    driving, searching, halted -stop-> halted. Marked: halted.
``sphere`` (obstacles and other leaders in the sensitivity sphere)
    clear -eu1/eu4-> occupied (uncontrollable); occupied -eu1/eu4-> occupied;
    clear -ec3/ec4-> clear; occupied -ec4-> clear (a fresh valid reading re-evaluates the sphere);
    occupied -ec3-> collision (moving on with something inside: the forbidden plant state).
    Marked: clear, occupied.

Specification:

``no_motion_in_sphere``
    free -eu1/eu4-> inside; inside -eu1/eu4-> inside; free -ec3/ec4-> free; inside -ec4-> free —
    no motion command ec3 while an obstacle or another leader is inside the sphere.
``stop_only_on_intrusion`` (the distance is respected before moving on)
    idle -ec3-> moving -ec3-> moving; idle, moving -ec1-> idle; idle -ec4-> idle;
    idle, moving, alarm -eu1/eu4-> alarm; alarm -stop/ec1/ec4-> idle — a motion segment ends
    with ec1 (inter-robot distance respected) unless an intrusion forces a stop.

"Every cycle returns to sonar reading" is the marking: the plant's marked states are those with
the sonar reading and the leader tracker idle, and SupCon's result is nonblocking.

Result (libFAUDES 2.34f): plant 41 states / 131 transitions (7 of them with a collision),
specification 4 / 18, supervisor 35 / 100 (15 states when minimised; the paper's 22-state
supervisor minimises to 12), controllable and nonblocking, collision unreachable. Compared with the
plant the supervisor disables ec3 in the 10 intrusion states (T_k or M_k with something inside the
sphere — the paper's "ec3 disabled in q21") and stop in the 11 states without an intrusion
(T_k, M_k, q19).

Differences from the reconstruction (``compare(sup, reconstructed_supervisor())``; neither
language contains the other):

* only in the reconstruction: q1's e1 self-loop lets ec0 come before e1 and e1 repeat (an
  artefact of keeping 22 states); the plant orders e1 then ec0 once. Prefixed with "e1 ec0", the
  reconstruction's generated and marked languages are contained in the synthesised ones — the
  synthesised supervisor is the more permissive;
* only in the synthesised supervisor: eu1/eu4 in T_k (an obstacle or another leader can enter the
  sphere while the trajectory is computed; Fig. 3 samples the sphere only in q3 and during
  motion) leading to an intrusion state; ec3 in M_k (a repeated motion command while moving,
  harmless while the sphere is free); and in q21, ec1 (closing the cycle — the robot halts anyway
  and the next reading re-checks the sphere) and further eu1/eu4.
"""

from __future__ import annotations

import time
from collections import deque
from collections.abc import Sequence
from dataclasses import dataclass

from hybridnav.des._automaton import Automaton
from hybridnav.des._faudes import faudes_module
from hybridnav.des._operations import is_controllable, is_nonblocking, supcon, sync
from hybridnav.des.formation._reconstruction import Phase, PhaseKind, paper_label
from hybridnav.errors import HybridnavError

__all__ = [
    "plant_components",
    "specification_components",
    "component_states",
    "SynthesisResult",
    "synthesize_follower_supervisor",
]

_INTRUSIONS = ("eu1", "eu4")


def _init() -> Automaton:
    return Automaton.build(
        transitions=[("i0", "e1", "i1"), ("i1", "ec0", "i2")],
        initial="i0",
        marked=["i2"],
        controllable=["ec0"],
        name="init",
    )


def _sonar() -> Automaton:
    arcs = [
        ("off", "ec0", "read"),
        ("read", "eu3", "read"),
        ("read", "ec4", "valid"),
        ("valid", "ec2", "valid"),
        ("valid", "eu3", "valid"),
        ("valid", "ec1", "read"),
        ("valid", "stop", "stale"),
        ("stale", "stop", "stale"),
        ("stale", "ec1", "read"),
        ("stale", "ec2", "read"),
    ]
    arcs += [(s, e, "stale") for s in ("valid", "stale") for e in _INTRUSIONS]
    return Automaton.build(
        transitions=arcs,
        initial="off",
        marked=["read"],
        controllable=["ec0", "ec4", "ec2", "ec1", "stop"],
        name="sonar",
    )


def _leader() -> Automaton:
    arcs = [
        ("idle", "ec4", "ready"),
        ("idle", "eu3", "idle"),
        ("idle", "ec2", "idle"),
        ("ready", "ec2", "p1"),
        ("p5", "eu2", "lost"),
        ("lost", "ec1", "idle"),
        ("lost", "stop", "idle"),
    ]
    arcs += [("ready", e, "idle") for e in _INTRUSIONS]
    arcs += [("lost", e, "lost") for e in _INTRUSIONS]
    for k in range(1, 6):
        arcs += [(f"p{k}", "ec2", f"sel{k}")]
        if k < 5:
            arcs += [(f"p{k}", "eu3", f"p{k + 1}")]
        arcs += [
            (f"sel{k}", "ec3", f"sel{k}"),
            (f"sel{k}", "ec1", "idle"),
            (f"sel{k}", "stop", "idle"),
        ]
        arcs += [(f"sel{k}", e, f"sel{k}") for e in _INTRUSIONS]
    return Automaton.build(
        transitions=arcs,
        initial="idle",
        marked=["idle"],
        controllable=["ec4", "ec2", "ec3", "ec1", "stop"],
        name="leader",
    )


def _motion() -> Automaton:
    return Automaton.build(
        transitions=[
            ("halted", "ec3", "driving"),
            ("driving", "ec3", "driving"),
            ("driving", "ec1", "halted"),
            ("halted", "eu2", "searching"),
            ("searching", "ec1", "halted"),
            ("driving", "stop", "halted"),
            ("searching", "stop", "halted"),
            ("halted", "stop", "halted"),
        ],
        initial="halted",
        marked=["halted"],
        controllable=["ec3", "ec1", "stop"],
        name="motion",
    )


def _sphere() -> Automaton:
    arcs = [(s, e, "occupied") for s in ("clear", "occupied") for e in _INTRUSIONS]
    arcs += [
        ("clear", "ec3", "clear"),
        ("clear", "ec4", "clear"),
        ("occupied", "ec4", "clear"),
        ("occupied", "ec3", "collision"),
    ]
    return Automaton.build(
        transitions=arcs,
        initial="clear",
        states=["clear", "occupied", "collision"],
        marked=["clear", "occupied"],
        controllable=["ec3", "ec4"],
        name="sphere",
    )


def plant_components() -> tuple[Automaton, ...]:
    """The plant components ``(init, sonar, leader, motion, sphere)`` (module docstring)."""
    return (_init(), _sonar(), _leader(), _motion(), _sphere())


def specification_components() -> tuple[Automaton, ...]:
    """The specification components ``(no_motion_in_sphere, stop_only_on_intrusion)``."""
    sphere = [(s, e, "inside") for s in ("free", "inside") for e in _INTRUSIONS]
    sphere += [("free", "ec3", "free"), ("free", "ec4", "free"), ("inside", "ec4", "free")]
    no_motion = Automaton.build(
        transitions=sphere,
        initial="free",
        marked=["free", "inside"],
        controllable=["ec3", "ec4"],
        name="no_motion_in_sphere",
    )
    stop = [(s, e, "alarm") for s in ("idle", "moving", "alarm") for e in _INTRUSIONS]
    stop += [
        ("idle", "ec3", "moving"),
        ("moving", "ec3", "moving"),
        ("idle", "ec1", "idle"),
        ("moving", "ec1", "idle"),
        ("idle", "ec4", "idle"),
        ("alarm", "stop", "idle"),
        ("alarm", "ec1", "idle"),
        ("alarm", "ec4", "idle"),
    ]
    stop_only = Automaton.build(
        transitions=stop,
        initial="idle",
        marked=["idle", "moving", "alarm"],
        controllable=["ec3", "ec1", "ec4", "stop"],
        name="stop_only_on_intrusion",
    )
    return (no_motion, stop_only)


def component_states(
    automaton: Automaton, components: Sequence[Automaton]
) -> tuple[tuple[str, ...], ...]:
    """The state of every component in every reachable state of ``automaton``.

    ``automaton`` must generate only strings the components can all execute (a product of them,
    or a supervisor synthesised on such a product); each component is deterministic and ignores
    events outside its alphabet.

    Returns
    -------
    tuple of tuple of str
        Entry ``i`` is ``(state of components[0], state of components[1], …)`` in
        ``automaton.states[i]``; an empty tuple for unreachable states.

    Raises
    ------
    HybridnavError
        A string of ``automaton`` that a component cannot execute, or a state reached with two
        different component states.
    """
    if automaton.is_empty:
        return ()
    adj = automaton.successors()
    start = automaton.state_index(automaton.initial)  # type: ignore[arg-type]
    tuples: dict[int, tuple[str, ...]] = {start: tuple(c.initial for c in components)}  # type: ignore[misc]
    queue = deque([start])
    while queue:
        s = queue.popleft()
        here = tuples[s]
        for e_idx, d in adj[s]:
            ev = automaton.events[e_idx]
            nxt = []
            for comp, q in zip(components, here):
                if ev in comp.events:
                    q2 = comp.successor(q, ev)
                    if q2 is None:
                        raise HybridnavError(
                            f"{automaton.name}: {automaton.states[s]} --{ev}--> is impossible in "
                            f"component {comp.name!r} (state {q!r})"
                        )
                    q = q2
                nxt.append(q)
            tn = tuple(nxt)
            if d in tuples:
                if tuples[d] != tn:
                    raise HybridnavError(
                        f"{automaton.name}: state {automaton.states[d]!r} is reached with "
                        "component "
                        f"states {tuples[d]} and {tn}"
                    )
                continue
            tuples[d] = tn
            queue.append(d)
    return tuple(tuples.get(i, ()) for i in range(automaton.n_states))


def _phase(init: str, sonar: str, leader: str, motion: str, sphere: str) -> Phase:
    """Meaning of a plant state ``(init, sonar, leader, motion, sphere)``."""
    if sphere == "collision":
        return Phase(PhaseKind.COLLISION)
    if init != "i2":
        return Phase(PhaseKind.INIT)
    if leader == "idle":
        return Phase(PhaseKind.READ) if sonar == "read" else Phase(PhaseKind.STOPPED)
    if leader == "ready":
        return Phase(PhaseKind.CHECK)
    if leader.startswith("p"):
        return Phase(PhaseKind.PAIR, int(leader[1:]))
    if sphere == "occupied":
        return Phase(PhaseKind.INTRUSION)
    if leader == "lost":
        return Phase(PhaseKind.LOST)
    case = int(leader[3:])
    return Phase(PhaseKind.MOVE, case) if motion == "driving" else Phase(PhaseKind.PLAN, case)


@dataclass(frozen=True, slots=True)
class SynthesisResult:
    """The synthesised follower supervisor and what was checked about it.

    Attributes
    ----------
    supervisor : Automaton
        ``SupCon(plant, specification)``, states named ``plant|spec`` by libFAUDES.
    plant, specification : Automaton
        The compositions of :attr:`components` and :attr:`spec_components`.
    components, spec_components : tuple of Automaton
    phases : tuple of Phase
        Meaning of each supervisor state (from its plant component states).
    labels : tuple of str
        The paper's name (q1 … q22) of each supervisor state's phase; several synthesised states
        can share one label (e.g. q21 reached from T_k or from M_k).
    seconds : float
        Wall time of the composition and ``SupCon`` (libFAUDES).
    controllable, nonblocking : bool
        ``is_controllable(plant, supervisor)``; ``is_nonblocking(supervisor)``.
    forbidden_reachable_in_plant, forbidden_reachable : bool
        Whether the collision (sphere component ``collision``, the paper's q22) is reachable in
        the plant, and in the closed loop.
    """

    supervisor: Automaton
    plant: Automaton
    specification: Automaton
    components: tuple[Automaton, ...]
    spec_components: tuple[Automaton, ...]
    phases: tuple[Phase, ...]
    labels: tuple[str, ...]
    seconds: float
    controllable: bool
    nonblocking: bool
    forbidden_reachable_in_plant: bool
    forbidden_reachable: bool

    def sizes(self) -> dict[str, int]:
        """State and transition counts of plant, specification and supervisor."""
        return {
            "plant_states": self.plant.n_states,
            "plant_transitions": self.plant.n_transitions,
            "spec_states": self.specification.n_states,
            "spec_transitions": self.specification.n_transitions,
            "supervisor_states": self.supervisor.n_states,
            "supervisor_transitions": self.supervisor.n_transitions,
        }


def synthesize_follower_supervisor() -> SynthesisResult:
    """Compose the plant and the specification and synthesise the follower supervisor.

    Returns
    -------
    SynthesisResult

    Raises
    ------
    DependencyNotInstalled
        Without libFAUDES (``pip install 'hybridnav[des]'``).
    """
    components = plant_components()
    spec_components = specification_components()
    faudes_module()  # import libFAUDES (about 1 s) outside the timed part
    t0 = time.perf_counter()
    plant = sync(*components, name="follower_plant")
    spec = sync(*spec_components, name="follower_spec")
    sup = supcon(plant, spec, name="follower_supervisor")
    seconds = time.perf_counter() - t0
    plant_tuples = component_states(plant, components)
    sup_tuples = component_states(sup, components)
    phases = tuple(_phase(*t) for t in sup_tuples)  # type: ignore[arg-type]
    return SynthesisResult(
        supervisor=sup,
        plant=plant,
        specification=spec,
        components=components,
        spec_components=spec_components,
        phases=phases,
        labels=tuple(paper_label(p) for p in phases),
        seconds=seconds,
        controllable=is_controllable(plant, sup),
        nonblocking=is_nonblocking(sup),
        forbidden_reachable_in_plant=any(t and t[4] == "collision" for t in plant_tuples),
        forbidden_reachable=any(p.kind == PhaseKind.COLLISION for p in phases),
    )
