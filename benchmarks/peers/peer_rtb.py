"""Robotics Toolbox for Python: the move-to-point law on ``Unicycle``; prints one JSON line.

Runs in the peers' virtual environment (see bench_peers.py), never in hybridnav's.
"""

from __future__ import annotations

import json
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).parent))
from law import DT, OMEGA_MAX, START, STEPS, V_MAX, law  # noqa: E402


def main() -> None:
    t = time.perf_counter()
    from roboticstoolbox import Unicycle
    import_s = time.perf_counter() - t

    def control(vehicle, t, x):
        return law(float(x[0]), float(x[1]), float(x[2]))

    # .run(): the toolbox's own loop, the control a function of (vehicle, t, x); limits applied in deriv
    veh = Unicycle(speed_max=V_MAX, steer_max=OMEGA_MAX, dt=DT, x0=list(START), control=control)
    t = time.perf_counter()
    veh.run(T=STEPS * DT, animate=False)
    run_s = time.perf_counter() - t
    final_run = [float(v) for v in veh.x]
    # manual step loop: step(u) with the law evaluated by the caller
    veh = Unicycle(speed_max=V_MAX, steer_max=OMEGA_MAX, dt=DT, x0=list(START))
    t = time.perf_counter()
    for _ in range(STEPS):
        x = veh.x
        veh.step(law(float(x[0]), float(x[1]), float(x[2])), animate=False)
    step_s = time.perf_counter() - t
    import roboticstoolbox

    print(json.dumps({"name": f"roboticstoolbox-python {roboticstoolbox.__version__}", "import_s": import_s,
                      "results": [
                          {"how": "Unicycle.run()", "steps_per_s": STEPS / run_s, "final": final_run,
                           "steps": STEPS},
                          {"how": "Unicycle.step(u) loop", "steps_per_s": STEPS / step_s,
                           "final": [float(v) for v in veh.x], "steps": STEPS}]}))


if __name__ == "__main__":
    main()
