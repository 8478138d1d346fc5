"""world.map: ROS map_server maps become polygon obstacles that rays see as the raw grid does."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
import yaml
from click.testing import CliRunner

import hybridnav
from hybridnav.cli import cli
from hybridnav.scenario import build_world
from hybridnav.worlds_map import grid_polygons, load_map_obstacles, read_occupancy_grid

pytest.importorskip("shapely")
pytest.importorskip("PIL")

MAPS = Path(__file__).resolve().parents[2] / "scenarios" / "maps"
SCENARIOS = MAPS.parent


def _grid_ranges(grid, origins, angles, max_range, step):
    """First occupied cell along each ray, marching in steps of ``step`` on the raw grid."""
    s = np.arange(0.0, max_range + step, step)
    points = origins[:, None, :] + s[None, :, None] * np.stack([np.cos(angles), np.sin(angles)], -1)[:, None, :]
    rows, cols = grid.cell_of(points.reshape(-1, 2))
    h, w = grid.occupied.shape
    inside = (rows >= 0) & (rows < h) & (cols >= 0) & (cols < w)
    hit = np.zeros(rows.shape, bool)
    hit[inside] = grid.occupied[rows[inside], cols[inside]]
    hit = hit.reshape(points.shape[:2])
    first = np.where(hit.any(axis=1), hit.argmax(axis=1), len(s) - 1)
    return np.minimum(s[first], max_range)


def _free_points(grid, n, rng):
    """Centres of random free cells inside the walls (not unknown)."""
    rows, cols = np.nonzero(~grid.occupied & ~grid.unknown)
    pick = rng.choice(len(rows), n, replace=False)
    ox, oy, _ = grid.origin
    return np.column_stack([ox + (cols[pick] + 0.5) * grid.resolution, oy + (rows[pick] + 0.5) * grid.resolution])


@pytest.mark.parametrize("name", ["office", "maze"])
@pytest.mark.parametrize("tolerance", [0.0, None])
def test_ray_ranges_match_the_raw_grid(name, tolerance):
    obstacles = load_map_obstacles(MAPS / f"{name}.yaml", tolerance=tolerance)
    grid = obstacles.grid
    world = build_world(hybridnav.scenario._schema.WorldSpec.model_validate(
        {"map": {"file": str(MAPS / f"{name}.yaml"), "tolerance": tolerance}}))
    rng = np.random.default_rng(7)
    origins = _free_points(grid, 300, rng)
    angles = rng.uniform(-math.pi, math.pi, (300, 1))
    step = grid.resolution / 20
    expected = _grid_ranges(grid, origins, angles[:, 0], 2.5, step)
    got = world.cast_rays(origins, angles, 2.5)[:, 0]
    error = np.abs(got - expected)
    if tolerance == 0.0:  # the exact cell boundary: only the marching step separates them
        assert error.max() <= step + 1e-9
    else:  # simplified within half a cell: within the resolution
        assert obstacles.error <= grid.resolution
        assert np.mean(error <= grid.resolution) >= 0.99 and np.median(error) <= step + 1e-9


def test_holes_are_kept_and_distances_are_those_of_the_walls():
    obstacles = load_map_obstacles(MAPS / "office.yaml")
    assert obstacles.holes == 1 and len(obstacles.polygons) > obstacles.regions
    world = build_world(hybridnav.scenario._schema.WorldSpec.model_validate({"map": str(MAPS / "office.yaml")}))
    d, _ = world.signed_distance(np.array([[0.3, 0.3], [-0.025, 1.0], [2.7, 0.2]]))
    # in the room: 0.3 m from the west and south walls; inside the west wall; 0.2 m above the south wall
    assert d[0] == pytest.approx(0.3, abs=1e-9) and d[1] < 0 and d[2] == pytest.approx(0.2, abs=1e-9)


def _write_map(tmp_path, pixels, **keys):
    """A map YAML and its image: grey levels as PGM, (H, W, 4) arrays as RGBA PNG."""
    from PIL import Image

    pixels = np.asarray(pixels, np.uint8)
    image = tmp_path / ("m.png" if pixels.ndim == 3 else "m.pgm")
    Image.fromarray(pixels).save(image)
    spec = {"image": image.name, "resolution": 0.5, "origin": [1.0, 2.0, 0.0], **keys}
    (tmp_path / "m.yaml").write_text(yaml.safe_dump(spec))
    return tmp_path / "m.yaml"


def test_thresholds_negate_alpha_and_raw_mode(tmp_path):
    pixels = np.full((4, 6), 254)
    pixels[0, 0] = 0      # top-left cell: occupied
    pixels[3, 5] = 120    # bottom-right: p = 0.53, unknown in trinary mode
    grid = read_occupancy_grid(_write_map(tmp_path, pixels))
    assert grid.occupied.sum() == 1 and grid.occupied[3, 0] and grid.unknown[0, 5]
    (square,) = grid_polygons(grid).polygons
    assert sorted(map(tuple, square)) == [(1.0, 3.5), (1.0, 4.0), (1.5, 3.5), (1.5, 4.0)]
    assert read_occupancy_grid(_write_map(tmp_path, pixels), unknown_occupied=True).occupied.sum() == 2
    negated = read_occupancy_grid(_write_map(tmp_path, pixels, negate=1))
    assert negated.occupied.sum() == 4 * 6 - 2
    raw = np.zeros((4, 6))
    raw[1, 1], raw[2, 2] = 100, 255
    grid = read_occupancy_grid(_write_map(tmp_path, raw, mode="raw"))
    assert grid.occupied.sum() == 1 and grid.unknown.sum() == 1
    rgba = np.zeros((4, 6, 4))
    rgba[..., :3] = 254
    rgba[..., 3] = 255
    rgba[0, 0, :3] = 0
    rgba[1, 1, 3] = 0  # transparent: unknown
    png = tmp_path / "rgba"
    png.mkdir()
    grid = read_occupancy_grid(_write_map(png, rgba))
    assert grid.occupied.sum() == 1 and grid.unknown[2, 1]


def test_corner_contacts_give_simple_polygons(tmp_path):
    rng = np.random.default_rng(3)
    pixels = np.where(rng.uniform(size=(30, 30)) < 0.35, 0, 254)
    obstacles = grid_polygons(read_occupancy_grid(_write_map(tmp_path, pixels)))
    assert obstacles.filled_corners > 0
    world = build_world(hybridnav.scenario._schema.WorldSpec.model_validate({"map": str(tmp_path / "m.yaml")}))
    assert world.n_obstacles == len(obstacles.polygons)


def test_map_errors_name_the_field(tmp_path, base_scenario, write_scenario):
    base_scenario["world"] = {"map": "missing.yaml"}
    result = CliRunner().invoke(cli, ["validate", str(write_scenario(base_scenario))])
    assert result.exit_code == 2 and "world.map: " in result.output and "missing.yaml: no such map file" in result.output
    (tmp_path / "bad.yaml").write_text("image: none.pgm\nresolution: 0.1\norigin: [0, 0, 0]\ncolour: 1\n")
    base_scenario["world"] = {"map": "bad.yaml"}
    result = CliRunner().invoke(cli, ["validate", str(write_scenario(base_scenario))])
    assert result.exit_code == 2 and "world.map" in result.output and "unknown map keys ['colour']" in result.output
    (tmp_path / "bad.yaml").write_text("image: none.pgm\nresolution: 0.1\norigin: [0, 0, 0]\n")
    result = CliRunner().invoke(cli, ["validate", str(write_scenario(base_scenario))])
    assert result.exit_code == 2 and "image 'none.pgm' not found" in result.output


def test_validate_reports_polygons_and_error():
    result = CliRunner().invoke(cli, ["validate", str(SCENARIOS / "002-office-map.yaml")])
    assert result.exit_code == 0, result.output
    assert "map maps/office.yaml: 7 polygons from 6 occupied regions (1 holes kept), simplification error" in result.output
    assert "ok:" in result.output and "7 obstacles" in result.output


def test_map_beside_obstacles_with_sensors_and_the_verifier(tmp_path):
    import shutil

    for f in ("maze.yaml", "maze.pgm"):
        shutil.copy(MAPS / f, tmp_path / f)
    data = {
        "version": 1, "name": "map-verify",
        "world": {"map": {"file": "maze.yaml", "tolerance": 0.01},
                  "obstacles": [{"circle": {"center": [0.6, 0.3], "radius": 0.05}, "id": "can"}]},
        "robots": [{"name": "r", "radius": 0.05, "start": [0.2, 0.3, 0.0], "limits": {"v_max": 0.6},
                    "sensors": [{"range_ring": {"preset": "lidar", "max_range": 1.0}}],
                    "controller": {"type": "reactive_limit_cycle", "goal": [1.7, 0.3], "target_radius": 0.05,
                                   "gains": {"margin": 0.05}}}],
        "sim": {"dt": 0.02, "duration": 1.0},
        "verify": {"horizon": 0.1, "max_splits": 1},
    }
    (tmp_path / "s.yaml").write_text(yaml.safe_dump(data))
    scenario = hybridnav.load_scenario(tmp_path / "s.yaml")
    world = build_world(scenario.spec.world)
    assert world.obstacle_ids[0] == "can" and world.obstacle_ids[1] == "map:0"
    ring = hybridnav.scenario.build_groups(scenario, world)[0].sensors["lidar"]
    forward = ring.measure(np.array([[0.2, 0.3, 0.0]]), world)[0, 0]
    assert forward == pytest.approx(0.6 - 0.05 - 0.2, abs=1e-9)  # the can, before the map's stub wall
    behind = ring.measure(np.array([[0.2, 0.3, math.pi]]), world)[0, 0]
    assert behind == pytest.approx(0.2, abs=0.011)  # the west wall face at x = 0
    # the verifier measures clearance to the map's true polygons: a proof, with a bound below the
    # start's true clearance (0.2 m to the west wall face)
    verdict = hybridnav.verify(scenario)["r"]
    assert verdict.safe is True and 0.0 < verdict.min_clearance_lower_bound <= 0.2 + 1e-9


@pytest.mark.slow
def test_gtg_ao_fw_robot_crosses_the_maze():
    trace = hybridnav.simulate(hybridnav.load_scenario(SCENARIOS / "002-maze-map.yaml"))
    metrics = trace.metrics[0]["robot"]
    assert metrics["reached_goal"] is True and metrics["collided"] is False
