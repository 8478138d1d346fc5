"""Environment steps per second for 1 and 1 000 environments, side by side in this process.

The agent is the same law everywhere: Corke's move-to-point (``benchmarks/peers/law.py``:
``v = K_v d``, ``omega = K_h (bearing of the goal)``, clipped), fed from each framework's own
state or observation, one simulator step of 0.01 s per environment step. Rates are CPU time
(``time.process_time``, every thread of this process), so a loaded machine slows every row alike.

Comparable rows (a unicycle, no sensors, no obstacles: the bare cost of an environment step):

- ``NavigationEnv``: the single Gymnasium environment (1 000 environments: a Python loop over
  1 000 of them, as Gymnasium's ``SyncVectorEnv``);
- ``NavigationVectorEnv``: ``gymnasium.make_vec`` of the same id, the environments being the runs
  of one batched simulation stepped in one call (autoreset included);
- a plain Python loop of the law and the unicycle in ``math`` (1 000: a loop over the robots),
  and the same law as a hand-written NumPy batch: the floors of per-step Python overhead;
- IR-SIM 2.12.0 ``env.step`` (``pip install ir-sim``; 1 000: one world of 1 000 robots,
  collisions off), if installed.

Then the sensing task of ``scenarios/002-office-map.yaml`` (9 IR rays cast on the office map's
polygons every step, range observations): ours only, single and vector.

Not a test; run it as a script (about a minute of CPU time):

    .venv/bin/python benchmarks/bench_envs.py [--envs 1000] [--steps 200]
"""

from __future__ import annotations

import argparse
import os
import math
import sys
import tempfile
import time
import warnings
from collections.abc import Callable
from pathlib import Path

import numpy as np

os.environ.setdefault("MPLBACKEND", "Agg")  # IR-SIM tries interactive back-ends otherwise
sys.path.insert(0, str(Path(__file__).parent / "peers"))
import gymnasium  # noqa: E402
from gymnasium.vector import SyncVectorEnv  # noqa: E402
from law import DT, GOAL, K_H, K_V, OMEGA_MAX, START, V_MAX, clip, law  # noqa: E402

import hybridnav.envs  # noqa: E402,F401  (registers hybridnav/Navigation-v0)
from hybridnav.data import SCENARIO_DIR  # noqa: E402
from hybridnav.envs import NavigationEnv  # noqa: E402
from hybridnav.scenario import load_scenario, scenario_from_dict  # noqa: E402

BARE = scenario_from_dict({
    "version": 1, "name": "bench-env-bare",
    "robots": [{"name": "r", "start": list(START), "limits": {"v_max": V_MAX, "omega_max": OMEGA_MAX},
                "controller": {"type": "move_to_point", "goal": list(GOAL), "goal_radius": 0.01}}],
    "sim": {"dt": DT, "duration": 6.0, "integrator": "euler"},
})
OFFICE = load_scenario(SCENARIO_DIR / "002-office-map.yaml")  # loaded once: the map becomes polygons once


def cpu_rate(env_steps: int, run: Callable[[], None]) -> float:
    """Environment steps per CPU second of ``run``."""
    start = time.process_time()
    run()
    return env_steps / (time.process_time() - start)


def policy(obs: np.ndarray) -> np.ndarray:
    """The law on observations ``(n, obs_dim)`` (goal in the robot frame first): actions ``(n, 2)``."""
    v = np.clip(K_V * obs[:, 2], -V_MAX, V_MAX)
    omega = np.clip(K_H * np.arctan2(obs[:, 1], obs[:, 0]), -OMEGA_MAX, OMEGA_MAX)
    return np.column_stack([v, omega]).astype(np.float32)


def single_envs(scenario, n: int, steps: int) -> float:
    envs = SyncVectorEnv([lambda: NavigationEnv(scenario, steps_per_action=1) for _ in range(n)])
    obs, _ = envs.reset(seed=0)
    obs, *_ = envs.step(policy(obs))  # warm up

    def run() -> None:
        nonlocal obs
        for _ in range(steps):
            obs, *_ = envs.step(policy(obs))

    return cpu_rate(n * steps, run)


def vector_env(scenario, n: int, steps: int) -> float:
    envs = gymnasium.make_vec("hybridnav/Navigation-v0", num_envs=n, scenario=scenario, steps_per_action=1)
    obs, _ = envs.reset(seed=0)
    envs.step(policy(obs))  # warm up

    def run() -> None:
        nonlocal obs
        for _ in range(steps):
            obs, *_ = envs.step(policy(obs))

    return cpu_rate(n * steps, run)


def plain_loop(n: int, steps: int) -> float:
    robots = [list(START) for _ in range(n)]

    def run() -> None:
        for _ in range(steps):
            for r in robots:
                v, w = clip(*law(*r))
                r[0] += DT * v * math.cos(r[2])
                r[1] += DT * v * math.sin(r[2])
                r[2] += DT * w
                _reward = -math.hypot(GOAL[0] - r[0], GOAL[1] - r[1])

    return cpu_rate(n * steps, run)


def numpy_loop(n: int, steps: int) -> float:
    pose = np.tile(np.array(START), (n, 1))
    goal = np.array(GOAL)

    def run() -> None:
        for _ in range(steps):
            d = goal - pose[:, :2]
            bearing = np.arctan2(d[:, 1], d[:, 0]) - pose[:, 2]
            v = np.clip(K_V * np.hypot(d[:, 0], d[:, 1]), -V_MAX, V_MAX)
            w = np.clip(K_H * np.arctan2(np.sin(bearing), np.cos(bearing)), -OMEGA_MAX, OMEGA_MAX)
            pose[:, 0] += DT * v * np.cos(pose[:, 2])
            pose[:, 1] += DT * v * np.sin(pose[:, 2])
            pose[:, 2] += DT * w

    return cpu_rate(n * steps, run)


def irsim_world(n: int, steps: int) -> float | None:
    try:
        import irsim
    except ImportError:
        return None
    world = f"""
world: {{height: 12, width: 12, step_time: {DT}, sample_time: {DT}, offset: [0, 0], collision_mode: unobstructed}}
robot:
  - number: {n}
    distribution: {{name: manual}}
    kinematics: {{name: diff}}
    shape: {{name: circle, radius: 0.2}}
    state: [{START[0]}, {START[1]}, {START[2]}]
    vel_min: [-{V_MAX}, -{OMEGA_MAX}]
    vel_max: [{V_MAX}, {OMEGA_MAX}]
"""
    with tempfile.TemporaryDirectory() as tmp, warnings.catch_warnings():
        warnings.simplefilter("ignore")
        path = Path(tmp) / "world.yaml"
        path.write_text(world)
        env = irsim.make(str(path), headless=True, log_level="ERROR")
        robots = env.robot_list

        def run() -> None:
            for _ in range(steps):
                actions = [np.array([[v], [w]]) for v, w in
                           (clip(*law(*(float(c) for c in r.state[:3, 0]))) for r in robots)]
                env.step(actions, action_id=0)

        rate = cpu_rate(n * steps, run)
        env.end(0)
    return rate


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--envs", type=int, default=1000)
    parser.add_argument("--steps", type=int, default=200, help="environment steps with one environment")
    args = parser.parse_args()
    n, steps = args.envs, args.steps
    many = max(steps // 20, 5)  # steps with n environments
    plain = plain_loop(1, 50 * steps)
    rows = [
        ("NavigationEnv (n: a loop over n)", single_envs(BARE, 1, steps), single_envs(BARE, n, max(many // 5, 2))),
        ("NavigationVectorEnv (make_vec, one batch)", vector_env(BARE, 1, steps), vector_env(BARE, n, many)),
        ("plain Python loop of the law", plain, plain_loop(n, 50 * many)),
        ("hand-written NumPy batch of the law", numpy_loop(1, 10 * steps), numpy_loop(n, 10 * many)),
    ]
    ir = irsim_world(1, steps)
    if ir is not None:
        rows.append(("IR-SIM 2.12.0 env.step (n: one world)", ir, irsim_world(n, max(many // 5, 2))))
    print(f"environment steps per CPU second; unicycle, no sensors, dt = {DT} s; n = {n}")
    print(f"{'':44s} {'1 env':>12s} {f'{n} envs':>12s} {'1: vs plain':>12s} {'n: vs plain':>12s}")
    for label, one, batch in rows:
        print(f"{label:44s} {one:12,.0f} {batch:12,.0f} {one / plain:12.4f} {batch / plain:12.4f}")
    if ir is None:
        print("IR-SIM: not installed (pip install ir-sim==2.12.0)")
    print(f"\nsensing: {OFFICE.name} (9 IR rays on the office map's polygons), ours only")
    print(f"{'':44s} {'1 env':>12s} {f'{n} envs':>12s}")
    print(f"{'NavigationEnv (n: a loop over n)':44s} {single_envs(OFFICE, 1, steps // 2):12,.0f} "
          f"{single_envs(OFFICE, n, 2):12,.0f}")
    print(f"{'NavigationVectorEnv (make_vec, one batch)':44s} {vector_env(OFFICE, 1, steps // 2):12,.0f} "
          f"{vector_env(OFFICE, n, max(many // 2, 3)):12,.0f}")


if __name__ == "__main__":
    main()
