"""The local engine's forkserver loads numba once for its workers: no thread started there, and a
2-worker sweep of compiled kernels gives the serial engine's store."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap

from hybridnav.campaign import run_campaign, sweep_from_dict

from campaign_helpers import store_rows

#: gtg_ao_fw among squares: batches of 1 000 runs x 150 steps take the compiled closed loop
GTG_SWEEP = {
    "version": 1, "name": "gtg-workers",
    "world": {"obstacles": [{"polygon": {"points": [[x, y], [x + 0.1, y], [x + 0.1, y + 0.1], [x, y + 0.1]]}}
                            for x, y in ((0.3, 0.3), (0.6, 0.2), (0.2, 0.65), (0.55, 0.6))]},
    "robots": [{"name": "k3", "preset": "khepera3", "start": [0.0, 0.0, 0.0],
                "controller": {"type": "gtg_ao_fw", "goal": [1.0, 1.0]}}],
    "sim": {"dt": 0.01, "duration": 1.5, "integrator": "euler", "stop": "duration"},
    "sweep": {"seed": 3, "samples": 2000, "batch_size": 1000, "vary": [
        {"path": "robots[0].start", "box": {"center": [0.45, 0.45, 0.0], "half_widths": [0.55, 0.55, 3.14]}}]},
}


def test_the_forkserver_preload_loads_numba_and_starts_no_thread():
    code = textwrap.dedent("""
        import sys, threading
        import hybridnav.campaign._worker_start
        import numba.np.ufunc.parallel
        print("numba.np.arraymath" in sys.modules, "scipy.linalg" in sys.modules,
              numba.np.ufunc.parallel._is_initialized, threading.active_count())
    """)
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=dict(os.environ),
                          timeout=120)
    assert done.returncode == 0, done.stderr
    assert done.stdout.split() == ["True", "False", "False", "1"]


def test_two_workers_of_compiled_batches_equal_the_serial_engine(tmp_path):
    serial, local = tmp_path / "serial.sqlite", tmp_path / "local.sqlite"
    file = tmp_path / "gtg.json"
    file.write_text(json.dumps(GTG_SWEEP))
    # the serial engine in another process too: this one keeps no compiled closed loop of its own
    done = subprocess.run([sys.executable, "-m", "hybridnav.cli", "sweep", "run", str(file), "--out", str(serial),
                           "--engine", "serial", "--quiet"], capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    result = run_campaign(sweep_from_dict(GTG_SWEEP), local, engine="local", workers=2, progress=False)
    assert result.complete and result.batches == 2 and result.workers == 2
    rows = store_rows(serial)
    assert len(rows) == 2000 and len({r[12] for r in rows}) > 1  # distinct switch counts: real runs
    assert store_rows(local) == rows
