"""Checking a sweep file without running it: validate, sweep run --dry-run, and the size limits."""

from __future__ import annotations


import pytest
from click.testing import CliRunner

from hybridnav.cli import cli
from hybridnav.limits import LIMITS

MAX_MESSAGE_CHARS = 2000


def _invoke(*args: str):
    return CliRunner().invoke(cli, list(args))


def _assert_bad_input(result, *fragments: str) -> None:
    assert result.exit_code == 2, result.output
    assert "Traceback" not in result.output and "internal error" not in result.output
    assert len(result.output) < MAX_MESSAGE_CHARS, len(result.output)
    for fragment in fragments:
        assert fragment in result.output, result.output


def test_validate_checks_a_sweep_file_and_counts_its_runs(sweep_dict, write_sweep):
    result = _invoke("validate", str(write_sweep(sweep_dict)))
    assert result.exit_code == 0, result.output
    assert "sweep 'campaign-test', 2 factors, 12 runs (2 grid points, 6 runs per variant)" in result.output


def test_validate_names_a_bad_factor(sweep_dict, write_sweep):
    sweep_dict["sweep"]["vary"][0]["values"] = [0.6, -1.0]
    _assert_bad_input(_invoke("validate", str(write_sweep(sweep_dict))), "sweep.vary[0].values[1]")


def test_validate_checks_the_base_scenario_of_a_sweep(sweep_dict, write_sweep):
    sweep_dict["robots"][0]["raduis"] = 0.2
    _assert_bad_input(_invoke("validate", str(write_sweep(sweep_dict))), "robots[0].raduis")


def test_run_of_a_sweep_file_says_to_use_sweep_run(sweep_dict, write_sweep, tmp_path):
    result = _invoke("run", str(write_sweep(sweep_dict)), "--out", str(tmp_path / "out"))
    _assert_bad_input(result, "sweep file", "hybridnav sweep run")
    assert not (tmp_path / "out").exists()


def test_dry_run_lists_the_variants_without_running(sweep_dict, write_sweep, tmp_path):
    result = _invoke("sweep", "run", str(write_sweep(sweep_dict)), "--dry-run")
    assert result.exit_code == 0, result.output
    lines = result.output.splitlines()
    assert "variant 0: robots[0].controller.gains.K_v=0.6; runs 0-5" in lines
    assert "variant 1: robots[0].controller.gains.K_v=1.2; runs 6-11" in lines
    assert "nothing was simulated" in result.output
    assert list(tmp_path.iterdir()) == [tmp_path / "sweep.yaml"]


def test_dry_run_shows_random_draws(sweep_dict, write_sweep):
    sweep_dict["sweep"]["vary"][0] = {"path": "robots[0].controller.gains.K_v", "uniform": {"low": 0.5, "high": 1.5}}
    sweep_dict["sweep"]["variants"] = 3
    result = _invoke("sweep", "run", str(write_sweep(sweep_dict)), "--dry-run")
    assert result.exit_code == 0, result.output
    assert sum(line.startswith("variant ") for line in result.output.splitlines()) == 3


def test_sweep_run_needs_out_unless_dry_run(sweep_dict, write_sweep):
    _assert_bad_input(_invoke("sweep", "run", str(write_sweep(sweep_dict))), "--out")


@pytest.mark.parametrize("change,fragment", [
    (lambda s: s.update(samples=100_000_000), "sweep.samples: the number of runs"),
    (lambda s: s.update(variants=10_000_000), "sweep.variants: the number of variants"),
    (lambda s: s["vary"][0].update(values=[0.5 + i / 1000 for i in range(200)]),
     "sweep.vary[0].values: the number of values is 200, above the limit sweep_values = 100"),
], ids=["samples", "variants", "values"])
@pytest.mark.timeout(120)  # a hang guard: bounds are checked before anything is built
def test_sweep_sizes_are_bounded(sweep_dict, write_sweep, monkeypatch, change, fragment):
    monkeypatch.setenv(LIMITS["sweep_values"].env, "100")
    change(sweep_dict["sweep"])
    _assert_bad_input(_invoke("validate", str(write_sweep(sweep_dict))), fragment, "HYBRIDNAV_LIMIT_")


@pytest.mark.timeout(120)  # a hang guard
def test_an_alias_bomb_in_values_is_refused_quickly_and_briefly(sweep_dict, write_sweep):
    import yaml

    text = yaml.safe_dump(sweep_dict, sort_keys=False).replace("- 0.6\n", "- *l7\n", 1)
    bomb = ["x-bomb:", '  l0: &l0 ["lol", "lol", "lol", "lol", "lol", "lol", "lol", "lol", "lol", "lol"]']
    bomb += [f"  l{i}: &l{i} [{', '.join([f'*l{i - 1}'] * 10)}]" for i in range(1, 8)]
    _assert_bad_input(_invoke("validate", str(write_sweep("\n".join(bomb) + "\n" + text))), LIMITS["yaml_nodes"].env)


def test_a_long_invalid_value_gives_a_short_message(sweep_dict, write_sweep):
    sweep_dict["sweep"]["vary"][0]["values"] = [0.6, list(range(50_000))]
    _assert_bad_input(_invoke("validate", str(write_sweep(sweep_dict))), "sweep.vary[0].values[1]")


def test_a_control_character_in_a_varied_name_is_bad_input(sweep_dict, write_sweep):
    sweep_dict["sweep"]["vary"][0] = {"path": "robots[0].name", "values": ["a", "b\x00c"]}
    _assert_bad_input(_invoke("validate", str(write_sweep(sweep_dict))), "sweep.vary[0].values[1]", "control")
