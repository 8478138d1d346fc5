"""Start-up: ``hybridnav run`` of a 60 s one-robot scenario (target < 0.5 s wall, warm cache),
side by side with the least such a run can cost in Python and with IR-SIM.

The scenario is ``scenarios/002-move-to-point.yaml`` with ``duration: 60`` and ``stop: duration``
(6 000 steps at dt = 0.01, RK4, an empty world). Each repetition runs, one after the other (so
that they see the same machine load):

- ``python -m hybridnav.cli run FILE --out DIR`` of this checkout (after one untimed run that
  fills the kernel cache) and, with ``--baseline SRC``, of another checkout's ``src`` directory;
- ``hybridnav sweep run --engine serial`` of a one-run sweep of the same scenario (1 s, with an
  obstacle out of the way), a fresh store each time: the sweep command's start-up (also of the
  ``--baseline`` checkout);
- a baseline process (``benchmarks/peers/baseline_run.py``): Python, NumPy and PyYAML, the file
  read, the same law as a scalar RK4 loop, the trace written as CSV by NumPy;
- IR-SIM's ``env.step`` loop of the same law for as many steps (``benchmarks/peers/peer_irsim.py``
  in the peers' virtual environment of ``benchmarks/peers/bench_peers.py``, when it exists).

Printed: wall and CPU (user + system) seconds of each, best, median and quartiles, their ratios to this
checkout's run, the load average; then, in one process of this checkout, the seconds to import
the CLI, load the scenario, simulate and write the outputs, and the ``-X importtime`` entries with
the largest cumulative import times. On a loaded machine wall times stretch with the load; the
CPU seconds and the ratios measured side by side are what to compare.

    .venv/bin/python benchmarks/bench_startup.py [--repeat 15] [--baseline path/to/other/src]
        [--peers-venv DIR]
"""

from __future__ import annotations

import argparse
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import yaml

ROOT = Path(__file__).resolve().parents[1]
PEERS = ROOT / "benchmarks" / "peers"
STEPS = 6000


def scenario_file(directory: Path) -> Path:
    """002-move-to-point with a 60 s fixed duration."""
    text = (ROOT / "scenarios" / "002-move-to-point.yaml").read_text()
    text = text.replace("duration: 10.0", "duration: 60.0")
    assert "duration: 60.0" in text and "stop: duration" in text
    path = directory / "move-to-point-60s.yaml"
    path.write_text(text)
    return path


def sweep_file(directory: Path) -> Path:
    """A one-run sweep of 002-move-to-point (1 s, its start drawn from a box) in a world with one
    obstacle out of the way: what ``hybridnav sweep run`` costs before any real work (imports,
    reading and checking the file with its start poses against the obstacle, the store)."""
    data = yaml.safe_load((ROOT / "scenarios" / "002-move-to-point.yaml").read_text())
    data["world"] = {"obstacles": [{"circle": {"center": [20.0, 20.0], "radius": 1.0}, "id": "far"}]}
    data["sim"]["duration"] = 1.0
    data["sweep"] = {"seed": 0, "samples": 1, "vary": [{"path": "robots[0].start",
                                                          "box": {"half_widths": [0.1, 0.1, 0.1]}}]}
    path = directory / "sweep-one-run.yaml"
    path.write_text(yaml.safe_dump(data))
    return path


#: A fresh store for each ``hybridnav sweep run`` (argv: store, then the CLI's arguments), the
#: command then run as the console script runs it (``main()`` reading ``sys.argv``)
_SWEEP_CLI = "import os, sys; os.path.exists(sys.argv[1]) and os.remove(sys.argv[1]); " \
             "sys.argv[1:] = sys.argv[2:]; from hybridnav.cli import main; main()"


def timed_run(argv: list[str], env: dict[str, str]) -> tuple[float, float]:
    """Wall and CPU (user + system of the child) seconds of one process."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    start = time.perf_counter()
    subprocess.run(argv, env=env, check=True, capture_output=True)
    wall = time.perf_counter() - start
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    return wall, after.ru_utime - before.ru_utime + after.ru_stime - before.ru_stime


def commands(file: Path, sweep: Path, out: Path, baseline: Path | None,
             peers_python: Path | None) -> dict[str, tuple[list[str], dict[str, str]]]:
    """The processes to time, by label: argv and environment."""
    # bytecode caches on (without them every start recompiles), this checkout's own install
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "PYTHONDONTWRITEBYTECODE")}
    run = ["-m", "hybridnav.cli", "run", str(file), "--out"]
    processes = {}
    processes["hybridnav run"] = ([sys.executable, *run, str(out / "this")], env)
    if baseline is not None:
        processes["hybridnav run, --baseline"] = ([sys.executable, *run, str(out / "other")], {**env, "PYTHONPATH": str(baseline)})
    processes["baseline process"] = ([sys.executable, str(PEERS / "baseline_run.py"), str(file), str(out / "baseline.csv")], env)
    for label, path in (("sweep run, one run", None), ("sweep run, one run, --baseline", baseline)):
        if label.endswith("--baseline") and path is None:
            continue
        store = out / f"{label.replace(' ', '').replace(',', '-')}.sqlite"
        argv = [sys.executable, "-c", _SWEEP_CLI, str(store), "sweep", "run", str(sweep), "--engine", "serial",
                "--quiet", "--out", str(store)]
        processes[label] = (argv, {**env, "PYTHONPATH": str(path)} if path is not None else env)
    if peers_python is not None:
        processes["IR-SIM, same steps"] = ([str(peers_python), str(PEERS / "peer_irsim.py"), str(STEPS)], {**env, "MPLBACKEND": "Agg"})
    return processes


def phases(file: Path, out: Path) -> None:
    """Seconds of each phase in a fresh process of this checkout."""
    code = f"""
import sys, time
t0 = time.perf_counter()
import hybridnav.cli
from hybridnav.io import write_run_outputs
from hybridnav.scenario import load_scenario
from hybridnav.sim import simulate
t1 = time.perf_counter()
scenario = load_scenario({str(file)!r})
t2 = time.perf_counter()
trace = simulate(scenario)
t3 = time.perf_counter()
write_run_outputs(trace, {str(out)!r})
t4 = time.perf_counter()
print(f"  import {{t1 - t0:.3f}} s, load {{t2 - t1:.3f}} s, simulate {{t3 - t2:.3f}} s, write {{t4 - t3:.3f}} s; "
      f"numba imported: {{'numba' in sys.modules}}")
"""
    print(subprocess.run([sys.executable, "-c", code], check=True, capture_output=True, text=True).stdout, end="")


def import_times(top: int) -> None:
    """The largest cumulative import times (``-X importtime``) of what ``hybridnav run`` imports."""
    done = subprocess.run([sys.executable, "-X", "importtime", "-c", "import hybridnav.cli, hybridnav.sim, hybridnav.io"],
                          capture_output=True, text=True, check=True)
    rows = []
    for line in done.stderr.splitlines():
        own, cumulative, name = line.removeprefix("import time:").split("|")
        if own.strip().isdigit():
            rows.append((int(cumulative), int(own), name.strip()))
    rows.sort(reverse=True)
    print(f"  top {top} cumulative imports (-X importtime; cumulative and own microseconds):")
    for cumulative, own, name in rows[:top]:
        print(f"    {cumulative:9d} {own:9d}  {name}")


def _quartiles(values: list[float]) -> str:
    """The first and third quartiles of ``values`` as ``"q1-q3"`` (seconds)."""
    if len(values) < 2:
        return "-"
    q1, _, q3 = statistics.quantiles(values, n=4)
    return f"{q1:.3f}-{q3:.3f}"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=15)
    parser.add_argument("--baseline", type=Path, default=None, help="another checkout's src directory")
    parser.add_argument("--peers-venv", type=Path, default=Path.home() / ".cache" / "hybridnav" / "peers-venv")
    parser.add_argument("--top", type=int, default=12)
    args = parser.parse_args()
    peers_python = args.peers_venv / "bin" / "python"
    with tempfile.TemporaryDirectory() as tmp:
        directory = Path(tmp)
        file = scenario_file(directory)
        todo = commands(file, sweep_file(directory), directory, args.baseline and args.baseline.resolve(),
                        peers_python if peers_python.exists() else None)
        for argv, env in todo.values():  # warm: kernel caches, file caches
            subprocess.run(argv, env=env, check=True, capture_output=True)
        load = os.getloadavg()[0]
        times: dict[str, list[tuple[float, float]]] = {label: [] for label in todo}
        for _ in range(args.repeat):
            for label, (argv, env) in todo.items():
                times[label].append(timed_run(argv, env))
        print(f"{os.cpu_count()} cores, load average {load:.1f} before and {os.getloadavg()[0]:.1f} after; "
              f"{args.repeat} runs each, interleaved; 60 s at dt = 0.01 ({STEPS} steps)")
        ours = statistics.median(w for w, _ in times["hybridnav run"]), statistics.median(c for _, c in times["hybridnav run"])
        print(f"{'process':<31} {'wall best':>9} {'median':>8} {'quartiles':>13} {'CPU best':>9} {'median':>8} "
              f"{'quartiles':>13}   ratio to hybridnav run (medians: wall, CPU)")
        for label, rows in times.items():
            wall, cpu = [w for w, _ in rows], [c for _, c in rows]
            print(f"{label:<31} {min(wall):9.3f} {statistics.median(wall):8.3f} {_quartiles(wall):>13} {min(cpu):9.3f} "
                  f"{statistics.median(cpu):8.3f} {_quartiles(cpu):>13}   "
                  f"{statistics.median(wall) / ours[0]:5.2f}x {statistics.median(cpu) / ours[1]:5.2f}x")
        if not peers_python.exists():
            print(f"IR-SIM not measured: no peers' virtual environment at {args.peers_venv} "
                  "(benchmarks/peers/bench_peers.py installs it)")
        print("target: hybridnav run < 0.5 s wall on an idle machine, at most half of IR-SIM's")
        phases(file, directory / "phases")
        import_times(args.top)


if __name__ == "__main__":
    main()
