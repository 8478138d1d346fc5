"""IR-SIM: the move-to-point law on a differential robot, headless; prints one JSON line.

Runs in the peers' virtual environment (see bench_peers.py), never in hybridnav's.
"""

from __future__ import annotations

import json
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).parent))
from law import DT, OMEGA_MAX, START, STEPS, V_MAX, clip, law  # noqa: E402

WORLD = f"""
world:
  height: 12
  width: 12
  step_time: {DT}
  sample_time: {DT}
  offset: [0, 0]
  collision_mode: unobstructed
robot:
  - kinematics: {{name: diff}}
    shape: {{name: circle, radius: 0.2}}
    state: [{START[0]}, {START[1]}, {START[2]}]
    vel_min: [-{V_MAX}, -{OMEGA_MAX}]
    vel_max: [{V_MAX}, {OMEGA_MAX}]
"""


def main() -> None:
    steps = int(sys.argv[1]) if len(sys.argv) > 1 else STEPS  # optional: the number of steps
    t = time.perf_counter()
    import irsim
    import numpy as np
    import_s = time.perf_counter() - t
    with tempfile.TemporaryDirectory() as tmp:
        world = Path(tmp) / "world.yaml"
        world.write_text(WORLD)
        env = irsim.make(str(world), headless=True, log_level="ERROR")
        t = time.perf_counter()
        for _ in range(steps):
            x, y, theta = (float(v) for v in env.robot.state[:3, 0])
            v, w = clip(*law(x, y, theta))
            env.step(np.array([[v], [w]]))
        seconds = time.perf_counter() - t
        final = [float(v) for v in env.robot.state[:3, 0]]
        env.end(0) if hasattr(env, "end") else None
    print(json.dumps({"name": f"ir-sim {getattr(irsim, '__version__', '?')}", "import_s": import_s,
                      "results": [{"how": "env.step(action)", "steps_per_s": steps / seconds, "final": final,
                                   "steps": steps}]}))


if __name__ == "__main__":
    main()
