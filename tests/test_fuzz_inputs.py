"""A small fuzzing budget in the default suite (the slow suite runs thousands of cases):
mutated bundled scenarios and a sweep file give exit 0 or 2 (3 for a run), never a traceback."""

from __future__ import annotations

import subprocess
import sys

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from fuzz_inputs import fuzz_scenario, fuzz_sweep

FAST = settings(max_examples=12, deadline=None, database=None, derandomize=True,
                suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow,
                                       HealthCheck.data_too_large])


@FAST
@given(data=st.data())
def test_mutated_scenarios_validate_and_run_without_tracebacks(tmp_path, data):
    fuzz_scenario(tmp_path, data, max_rounds=3)


@settings(FAST, max_examples=8)
@given(data=st.data())
def test_mutated_sweeps_validate_without_tracebacks(tmp_path, data):
    fuzz_sweep(tmp_path, data, max_rounds=3)


HOSTILE = {
    "alias bomb": 'a: &a ["x", "x", "x", "x", "x", "x", "x", "x", "x", "x"]\n'
                  + "".join(f"b{i}: &b{i} [{', '.join(['*b' + str(i - 1) if i else '*a'] * 10)}]\n" for i in range(9)),
    "deep nesting": "x: " + "[" * 100_000 + "]" * 100_000 + "\n",
    "sequence key": "? [1, 2]\n: 3\n",
}


@pytest.mark.parametrize("name", sorted(HOSTILE))
def test_hostile_files_exit_2_in_a_real_process(tmp_path, name):
    path = tmp_path / "hostile.yaml"
    path.write_text(HOSTILE[name])
    for command in ("validate", "run") if name == "alias bomb" else ("validate",):
        args = [command, str(path)] + (["--out", str(tmp_path / "out")] if command == "run" else [])
        proc = subprocess.run([sys.executable, "-c", "from hybridnav.cli import main; main()", *args],
                              capture_output=True, text=True, timeout=120)
        assert proc.returncode == 2, proc.stderr
        assert "Traceback" not in proc.stderr and len(proc.stderr) < 2000
