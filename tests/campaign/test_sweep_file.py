"""Sweep files: layout of runs, validation errors that name the field, the CLI's exit code 2."""

from __future__ import annotations

import copy
import math
import re

import pytest
import yaml
from click.testing import CliRunner

from hybridnav.campaign import load_sweep, plan_batches, sweep_from_dict
from hybridnav.campaign._spec import parse_path
from hybridnav.errors import ScenarioError


def test_layout_counts_grid_points_variants_and_samples(sweep_dict):
    sweep_dict["sweep"]["vary"].append({"path": "robots[0].controller.gains.K_h", "grid": {"start": 2, "stop": 8,
                                                                                          "num": 3, "scale": "log"}})
    sweep_dict["sweep"]["vary"][1] = {"path": "robots[0].start[1]", "box": {"half_widths": 0.5}}
    sweep_dict["sweep"]["vary"].append({"path": "robots[0].start[2]", "values": [0.0, "90 deg"]})
    sweep_dict["sweep"]["variants"] = 2
    c = sweep_from_dict(sweep_dict)
    assert c.world_grid == (0, 2)
    assert c.start_grid == (3,)
    assert c.n_world_points == 6
    assert c.n_variants == 12
    assert c.runs_per_variant == 2 * 6
    assert c.total_runs == 144
    assert c.sweep.vary[2].grid_points() == pytest.approx([2.0, 4.0, 8.0])
    # batches never mix variants, cover every run once, and respect the size
    tasks = plan_batches(c, 5)
    ids = [r for t in tasks for r in t.run_ids]
    assert ids == list(range(144))
    assert all(len(t.run_ids) <= 5 for t in tasks)
    assert all({r // c.runs_per_variant for r in t.run_ids} == {t.variant} for t in tasks)
    resumed = plan_batches(c, 5, skip={0, 1, 2, 50})
    assert sorted(r for t in resumed for r in t.run_ids) == sorted(set(range(144)) - {0, 1, 2, 50})


def test_sweep_file_can_name_a_scenario_file(tmp_path, sweep_dict):
    scenario = {k: v for k, v in sweep_dict.items() if k != "sweep"}
    (tmp_path / "scenario.yaml").write_text(yaml.safe_dump(scenario))
    (tmp_path / "sweep.yaml").write_text(yaml.safe_dump({"scenario": "scenario.yaml", "sweep": sweep_dict["sweep"]}))
    assert load_sweep(tmp_path / "sweep.yaml").sha256 == sweep_from_dict(sweep_dict).sha256


def test_identity_ignores_batch_size_but_not_seed(sweep_dict):
    a = sweep_from_dict(sweep_dict)
    sweep_dict["sweep"]["batch_size"] = 3
    assert sweep_from_dict(sweep_dict).sha256 == a.sha256
    sweep_dict["sweep"]["seed"] = 8
    assert sweep_from_dict(sweep_dict).sha256 != a.sha256


@pytest.mark.parametrize("path, parts", [
    ("robots[0].controller.gains.K", ("robots", 0, "controller", "gains", "K")),
    ("world.obstacles[12].circle.center", ("world", "obstacles", 12, "circle", "center")),
    ("robots[1].start[2]", ("robots", 1, "start", 2)),
])
def test_parse_path(path, parts):
    assert parse_path(path) == parts


@pytest.mark.parametrize("path", ["", "[0].x", "robots[x]", "robots..start", "robots[0]start"])
def test_parse_path_rejects_malformed(path):
    with pytest.raises(ValueError):
        parse_path(path)


def _error(data) -> ScenarioError:
    with pytest.raises(ScenarioError) as info:
        sweep_from_dict(data, source="s.yaml")
    return info.value


def test_unknown_key_suggests_the_close_one(sweep_dict):
    sweep_dict["sweep"]["vary"][0] = {"pth": "robots[0].controller.gains.K_v", "values": [1.0]}
    err = _error(sweep_dict)
    assert "sweep.vary[0].pth" in str(err)
    assert "did you mean 'path'" in str(err)
    assert str(err).startswith("s.yaml: ")


def test_unknown_sweep_key(sweep_dict):
    sweep_dict["sweep"]["sample"] = 3
    err = _error(sweep_dict)
    assert err.path == "sweep.sample" and "did you mean 'samples'" in err.message


def test_path_that_does_not_exist_names_the_entry_and_suggests(sweep_dict):
    sweep_dict["sweep"]["vary"][0]["path"] = "robots[0].controller.gains.K_vv"
    err = _error(sweep_dict)
    assert err.path == "sweep.vary[0].path"
    assert "robots[0].controller.gains.K_v" in err.message  # the suggestion


def test_robot_index_out_of_range(sweep_dict):
    sweep_dict["sweep"]["vary"][0]["path"] = "robots[3].controller.gains.K_v"
    err = _error(sweep_dict)
    assert err.path == "sweep.vary[0].path" and "robots[3]" in err.message and "1 entries" in err.message


def test_bad_grid_value_names_the_value_and_the_scenario_rule(sweep_dict):
    sweep_dict["sweep"]["vary"][0]["values"] = [1.0, -2.0]
    err = _error(sweep_dict)
    assert err.path == "sweep.vary[0].values[1]"
    assert "robots[0].controller.gains.K_v" in err.message and "greater than 0" in err.message


def test_distribution_of_wrong_length(sweep_dict):
    sweep_dict["sweep"]["vary"][1] = {"path": "robots[0].start", "uniform": {"low": [0, 0], "high": [1, 1]}}
    err = _error(sweep_dict)
    assert err.path == "sweep.vary[1].uniform" and "shape [3]" in err.message


def test_exactly_one_way_to_vary(sweep_dict):
    sweep_dict["sweep"]["vary"][0]["grid"] = {"start": 1, "stop": 2, "num": 2}
    err = _error(sweep_dict)
    assert err.path == "sweep.vary[0]" and "exactly one of" in err.message


def test_the_same_value_varied_twice(sweep_dict):
    sweep_dict["sweep"]["vary"].append({"path": "robots[0].start[1]", "values": [0.0, 0.1]})
    err = _error(sweep_dict)
    assert err.path == "sweep.vary[2].path" and "overlaps sweep.vary[1].path" in err.message


def test_missing_sweep_block_and_bad_scenario(sweep_dict):
    data = copy.deepcopy(sweep_dict)
    del data["sweep"]
    assert _error(data).path == "sweep"
    sweep_dict["robots"][0]["radius"] = -1
    assert _error(sweep_dict).path == "robots[0].radius"


def test_random_values_of_a_non_number(sweep_dict):
    sweep_dict["sweep"]["vary"][0] = {"path": "robots[0].controller.type", "normal": {"std": 1.0}}
    err = _error(sweep_dict)
    assert err.path == "sweep.vary[0].path" and "not a number" in err.message


def test_crowded_random_obstacle_field_is_an_error(sweep_dict):
    sweep_dict["sweep"]["vary"].append({"random_obstacles": {"count": 50, "region": [[-0.3, -0.3], [0.3, 0.3]],
                                                             "size": 0.2, "min_gap": 0.0}})
    err = _error(sweep_dict)
    assert err.path == "sweep.vary[2]" and "no free place" in err.message


def test_cli_exits_2_with_the_field_path_and_no_traceback(write_sweep, sweep_dict, tmp_path):
    from hybridnav.cli import cli

    sweep_dict["sweep"]["vary"][0]["path"] = "robots[0].controller.gains.K_vv"
    file = write_sweep(sweep_dict)
    result = CliRunner().invoke(cli, ["sweep", "run", str(file), "--out", str(tmp_path / "s.sqlite")])
    assert result.exit_code == 2
    assert re.search(r"sweep\.yaml: sweep\.vary\[0\]\.path: robots\[0\]\.controller\.gains\.K_vv", result.output)
    assert "Traceback" not in result.output
    assert not (tmp_path / "s.sqlite").exists()


def test_grid_log_scale_needs_positive_ends(sweep_dict):
    sweep_dict["sweep"]["vary"][0] = {"path": "robots[0].controller.gains.K_v",
                                      "grid": {"start": 0, "stop": 1, "num": 3, "scale": "log"}}
    err = _error(sweep_dict)
    assert err.path == "sweep.vary[0].grid" and "start and stop > 0" in err.message


def test_angle_strings_in_start_values(sweep_dict):
    sweep_dict["sweep"]["vary"][1] = {"path": "robots[0].start[2]", "values": ["90 deg", -1.0]}
    c = sweep_from_dict(sweep_dict)
    from hybridnav.campaign import build_variant, sample_starts

    poses, params = sample_starts(c, build_variant(c, 0), list(range(c.runs_per_variant)))
    assert poses[:, 0, 2].tolist() == pytest.approx([math.pi / 2] * 6 + [-1.0] * 6)
    assert params[0]["robots[0].start[2]"] == pytest.approx(math.pi / 2)
