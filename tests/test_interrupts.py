"""SIGINT and SIGTERM: exit 130, one line on stderr, no traceback from any process, nothing
half-landed in --out, and a sweep store that resumes (real processes, real signals)."""

from __future__ import annotations

import os
import signal
import sqlite3
import subprocess
import sys
import time
from pathlib import Path

import pytest
import yaml

REPO = Path(__file__).resolve().parents[1]


def _start(args: list[object], cwd: Path) -> subprocess.Popen[str]:
    """``hybridnav ARGS`` in its own session (so a signal can go to its whole process group,
    as Ctrl-C on a terminal does)."""
    return subprocess.Popen([sys.executable, "-m", "hybridnav.cli", *map(str, args)], cwd=cwd,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True)


def _wait_for(condition, proc: subprocess.Popen[str], timeout: float = 120.0) -> None:
    deadline = time.monotonic() + timeout
    while not condition():
        if proc.poll() is not None:
            out, err = proc.communicate()
            pytest.fail(f"ended before it could be interrupted (exit {proc.returncode}):\n{out}\n{err}")
        if time.monotonic() > deadline:
            os.killpg(proc.pid, signal.SIGKILL)
            pytest.fail("timed out waiting for the command to start working")
        time.sleep(0.05)


def _handles_signals(proc: subprocess.Popen[str]) -> bool:
    """Whether the process has installed its SIGINT and SIGTERM handlers (Linux ``/proc``)."""
    try:
        with open(f"/proc/{proc.pid}/status") as fh:
            caught = next(int(line.split()[1], 16) for line in fh if line.startswith("SigCgt:"))
    except (OSError, StopIteration):
        return False
    return all(caught >> (s - 1) & 1 for s in (signal.SIGINT, signal.SIGTERM))


def _signal(proc: subprocess.Popen[str], signum: int, *, group: bool) -> tuple[str, str]:
    if group:
        os.killpg(proc.pid, signum)
    else:
        proc.send_signal(signum)
    try:
        out, err = proc.communicate(timeout=60)
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)
        pytest.fail("did not stop within 60 s of the signal")
    return out, err


def _assert_clean_interruption(proc: subprocess.Popen[str], err: str, signum: int, *, lines: int = 1) -> None:
    assert proc.returncode == 130, err
    assert "Traceback" not in err and "KeyboardInterrupt" not in err and "Error" not in err, err
    interrupted = [line for line in err.splitlines() if line.startswith("interrupted")]
    assert len(interrupted) == 1 and signal.Signals(signum).name in interrupted[0], err
    assert len(err.strip().splitlines()) <= lines, err


def _long_navigation(tmp_path: Path) -> Path:
    """The bundled GTG/AO/FW navigation (compiled range-ring kernels) made long (20 000 s: about
    6 s of simulation once compiled; 5 000 s had ended within the test's wait on a quiet machine)."""
    data = yaml.safe_load((REPO / "scenarios" / "002-navigation.yaml").read_text())
    data["sim"].update(duration=20000.0, stop="duration")
    path = tmp_path / "long.yaml"
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    return path


@pytest.mark.parametrize("signum,group", [(signal.SIGINT, True), (signal.SIGTERM, False)],
                         ids=["SIGINT-to-group", "SIGTERM"])
def test_run_interrupted(signum, group, tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    (out / "notes.txt").write_text("mine")
    proc = _start(["run", _long_navigation(tmp_path), "--out", out], tmp_path)
    _wait_for(lambda: _handles_signals(proc), proc)
    time.sleep(1.0)  # importing, compiling or simulating: each must stop cleanly
    _, err = _signal(proc, signum, group=group)
    _assert_clean_interruption(proc, err, signum)
    assert sorted(p.name for p in out.iterdir()) == ["notes.txt"]  # nothing half-landed, no staging left


def test_signal_before_the_command_starts_working(tmp_path):
    """Even during start-up (imports, parsing), a signal gives 130 and one line."""
    proc = _start(["validate", REPO / "scenarios" / "002-navigation.yaml"], tmp_path)
    _wait_for(lambda: _handles_signals(proc), proc)
    _, err = _signal(proc, signal.SIGTERM, group=False)
    if proc.returncode == 0:
        pytest.skip("validate finished before the signal")
    _assert_clean_interruption(proc, err, signal.SIGTERM)


def _sweep_file(tmp_path: Path, samples: int) -> Path:
    data = yaml.safe_load((REPO / "scenarios" / "002-navigation.yaml").read_text())
    data["sim"]["duration"] = 20.0
    data["sweep"] = {"seed": 3, "samples": samples, "batch_size": 2,
                     "vary": [{"path": "robots[0].start", "box": {"half_widths": [0.2, 0.2, "10 deg"]}}]}
    path = tmp_path / "sweep.yaml"
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    return path


def _stored(store: Path) -> list[int]:
    try:
        conn = sqlite3.connect(f"file:{store}?mode=ro", uri=True, timeout=5)
        try:
            return [r for (r,) in conn.execute("SELECT run_id FROM runs ORDER BY run_id")]
        finally:
            conn.close()
    except sqlite3.Error:
        return []


@pytest.mark.slow
@pytest.mark.parametrize("signum,group", [(signal.SIGINT, True), (signal.SIGTERM, False)],
                         ids=["SIGINT-to-group", "SIGTERM"])
def test_sweep_interrupted_and_resumed(signum, group, tmp_path):
    """Worker processes included: no traceback from anyone; the store keeps the finished
    batches, and the same command completes it."""
    file, store = _sweep_file(tmp_path, 400), tmp_path / "sweep.sqlite"
    args = ["sweep", "run", file, "--out", store, "--workers", "2"]
    proc = _start(args, tmp_path)
    _wait_for(lambda: bool(_stored(store)), proc)
    _, err = _signal(proc, signum, group=group)
    _assert_clean_interruption(proc, err, signum, lines=2)  # the sweep's description, then "interrupted"
    assert "run the same command again to resume" in err
    kept = _stored(store)
    assert kept and len(kept) < 400 and len(set(kept)) == len(kept)
    again = _start(args, tmp_path)
    _wait_for(lambda: len(_stored(store)) > len(kept), again)
    _, err = _signal(again, signal.SIGINT, group=True)
    _assert_clean_interruption(again, err, signal.SIGINT, lines=2)
    resumed = _stored(store)
    assert set(kept) < set(resumed) and len(set(resumed)) == len(resumed)


@pytest.mark.slow
def test_sweep_on_a_loopback_dask_cluster_interrupted(tmp_path):
    pytest.importorskip("distributed")
    file, store = _sweep_file(tmp_path, 400), tmp_path / "sweep.sqlite"
    proc = _start(["sweep", "run", file, "--out", store, "--engine", "dask", "--workers", "2"], tmp_path)
    _wait_for(lambda: bool(_stored(store)), proc, timeout=180)
    _, err = _signal(proc, signal.SIGINT, group=True)
    _assert_clean_interruption(proc, err, signal.SIGINT, lines=2)
    assert _stored(store)


def test_an_interrupt_wrapped_by_compiled_code_still_exits_130():
    """numba turns a KeyboardInterrupt raised during a compiled call into ``SystemError: ...
    returned a result with an exception set``: still an interruption, not an internal error."""
    import click
    from click.testing import CliRunner

    from hybridnav.cli import handle_errors

    @click.command()
    @handle_errors
    def interrupted_in_a_kernel() -> None:
        try:
            raise KeyboardInterrupt
        except KeyboardInterrupt as exc:
            raise SystemError("CPUDispatcher(<function kernel>) returned a result with an exception set") from exc

    for _ in range(2):  # the same process, twice: each prints its line
        result = CliRunner().invoke(interrupted_in_a_kernel, [])
        assert result.exit_code == 130
        assert result.output.strip() == "interrupted (SIGINT)"
