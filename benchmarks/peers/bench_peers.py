"""hybridnav against peer simulators on the same move-to-point law, gains, limits and Euler steps.

Prints steps/s of Robotics Toolbox for Python (``Unicycle.run()`` and a ``step(u)`` loop) and IR-SIM
(``env.step``), of hybridnav for one robot and for a batch of N robots (robot-steps/s), their
ratios, and whether the final points agree (they should to ~1e-9 m: same law, same integrator).

The peers are never dependencies of hybridnav: they are installed into their own virtual
environment (default ``~/.cache/hybridnav/peers-venv``, or ``--peers-venv``) with pip the first
time, and their scripts (``peer_rtb.py``, ``peer_irsim.py``) run there. Without them (no network,
``--no-install``) the script says so and still prints hybridnav's figures.

    .venv/bin/python benchmarks/peers/bench_peers.py [--batch 1000] [--peers-venv DIR] [--no-install]
"""

from __future__ import annotations

import argparse
import json
import math
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
from law import DT, GOAL, K_H, K_V, OMEGA_MAX, START, STEPS, V_MAX  # noqa: E402

PEERS = {"roboticstoolbox-python": ("roboticstoolbox-python==1.5.0", "peer_rtb.py"),
         "ir-sim": ("ir-sim==2.12.0", "peer_irsim.py")}


def hybridnav_scenario():
    from hybridnav.scenario import scenario_from_dict

    return scenario_from_dict({
        "version": 1, "name": "peers-move-to-point",
        "robots": [{"name": "r", "radius": 0.2, "limits": {"v_max": V_MAX, "omega_max": OMEGA_MAX},
                    "start": list(START),
                    "controller": {"type": "move_to_point", "goal": list(GOAL), "goal_radius": 1e-9,
                                   "gains": {"K_v": K_V, "K_h": K_H}}}],
        "sim": {"dt": DT, "duration": STEPS * DT, "integrator": "euler", "stop": "duration"},
    })


def measure_hybridnav(batch: int) -> list[dict]:
    from hybridnav.sim import simulate

    sc = hybridnav_scenario()
    simulate(sc, runs=2, record=False, duration=5 * DT)  # load compiled kernels
    t = time.perf_counter()
    single = simulate(sc, runs=1, record=False)
    single_s = time.perf_counter() - t
    poses = np.tile(np.array(START, float), (batch, 1, 1))
    t = time.perf_counter()
    batched = simulate(sc, runs=batch, record=False, initial_poses=poses)
    batch_s = time.perf_counter() - t
    finals = np.array([m["r"]["final"] for m in batched.metrics])
    return [
        {"how": "simulate(runs=1)", "steps_per_s": STEPS / single_s, "final": single.metrics[0]["r"]["final"]},
        {"how": f"simulate(runs={batch}) per robot-step", "steps_per_s": batch * STEPS / batch_s,
         "final": finals[0].tolist(), "spread": float(np.abs(finals - finals[0]).max())},
    ]


def peers_python(venv: Path, install: bool) -> tuple[Path | None, str]:
    python = venv / "bin" / "python"
    if python.exists():
        return python, "present"
    if not install:
        return None, f"no virtual environment at {venv} (and --no-install)"
    try:
        subprocess.run([sys.executable, "-m", "venv", str(venv)], check=True, capture_output=True, timeout=300)
        subprocess.run([str(python), "-m", "pip", "install", "--quiet", *(spec for spec, _ in PEERS.values())],
                       check=True, capture_output=True, text=True, timeout=1800)
    except (subprocess.CalledProcessError, subprocess.TimeoutExpired, OSError) as exc:
        detail = getattr(exc, "stderr", "") or str(exc)
        return None, f"could not install the peers into {venv}: {str(detail).strip().splitlines()[-1:]}"
    return python, "installed"


def run_peer(python: Path, script: str) -> dict:
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH",)}
    env["MPLBACKEND"] = "Agg"
    proc = subprocess.run([str(python), str(HERE / script)], capture_output=True, text=True, timeout=600, env=env)
    lines = [line for line in proc.stdout.splitlines() if line.startswith("{")]
    if proc.returncode != 0 or not lines:
        return {"error": (proc.stderr.strip().splitlines() or ["no output"])[-1]}
    return json.loads(lines[-1])


def same_point(a: list[float], b: list[float], tol: float = 1e-6) -> bool:
    dtheta = (a[2] - b[2] + math.pi) % (2 * math.pi) - math.pi
    return abs(a[0] - b[0]) < tol and abs(a[1] - b[1]) < tol and abs(dtheta) < tol


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--batch", type=int, default=1000)
    parser.add_argument("--peers-venv", type=Path, default=Path.home() / ".cache" / "hybridnav" / "peers-venv")
    parser.add_argument("--no-install", action="store_true")
    args = parser.parse_args()
    print(f"machine: {os.cpu_count()} cores; move-to-point K_v = {K_V}, K_h = {K_H}, |v| <= {V_MAX}, "
          f"|omega| <= {OMEGA_MAX}, Euler dt = {DT}, {STEPS} steps from {START} to {GOAL}")
    ours = measure_hybridnav(args.batch)
    reference = ours[0]["final"]
    rows = [("hybridnav", r) for r in ours]
    python, status = peers_python(args.peers_venv, not args.no_install)
    notes = []
    if python is None:
        notes.append(f"peers not measured: {status}")
    else:
        for name, (_, script) in PEERS.items():
            result = run_peer(python, script)
            if "error" in result:
                notes.append(f"{name}: {result['error']}")
                continue
            notes.append(f"{result['name']}: import {result['import_s']:.1f} s")
            rows += [(result["name"], r) for r in result["results"]]
    single = ours[0]["steps_per_s"]
    batched = ours[1]["steps_per_s"]
    print(f"\n{'simulator':<30s} {'how':<38s} {'steps/s':>12s} {'hn 1 / it':>10s} {'hn batch / it':>13s}  final point"
          " (agrees with hybridnav?)")
    for name, r in rows:
        rate = r["steps_per_s"]
        agree = "reference" if r is ours[0] else ("yes" if same_point(r["final"], reference) else "NO")
        final = ", ".join(f"{v:.6f}" for v in r["final"])
        print(f"{name:<30s} {r['how']:<38s} {rate:12.4g} {single / rate:10.2f} {batched / rate:13.1f}  "
              f"({final}) {agree}")
    if "spread" in ours[1]:
        print(f"\nbatched runs identical to the single run: {'yes' if ours[1]['spread'] == 0 else 'no'} "
              f"(largest difference {ours[1]['spread']:.3g})")
    for note in notes:
        print(note)


if __name__ == "__main__":
    main()
