"""The fuzzer at full budget (``-m slow``): 2 000 mutated scenario files (those valid and small
are run too) and 200 mutated sweep files; see tests/fuzz_inputs.py for the mutations."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from fuzz_inputs import fuzz_scenario, fuzz_sweep  # noqa: E402

pytestmark = pytest.mark.slow

FULL = settings(deadline=None, database=None, derandomize=True,
                suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow,
                                       HealthCheck.data_too_large])


@settings(FULL, max_examples=2000)
@given(data=st.data())
def test_fuzz_scenarios(tmp_path, data):
    fuzz_scenario(tmp_path, data, max_rounds=4)


@settings(FULL, max_examples=200)
@given(data=st.data())
def test_fuzz_sweeps(tmp_path, data):
    fuzz_sweep(tmp_path, data, max_rounds=4)
