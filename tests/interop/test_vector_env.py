"""hybridnav.envs.NavigationVectorEnv: gymnasium.make_vec's vector entry point, one batched simulation.

Environment i must equal, step by step and exactly, environment i of Gymnasium's own
SyncVectorEnv over single NavigationEnv's (same seeds, same actions), in every autoreset mode:
that covers per-environment seeding, autoreset semantics and the vector form of the infos.
"""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest
import yaml

gymnasium = pytest.importorskip("gymnasium")

from gymnasium.utils.env_checker import data_equivalence  # noqa: E402
from gymnasium.vector import AutoresetMode, SyncVectorEnv  # noqa: E402

import hybridnav  # noqa: E402

RAYS = [[0.0, 0.0, round(k * math.pi / 4, 6)] for k in range(8)]
# short episodes (1.2 s = 4 environment steps), a goal reachable within them, a post to hit, noisy
# ranges that change the modes and paths (so each environment's seed matters) and a sampled
# controller (period): every source of per-run state
SCENARIO = {
    "version": 1,
    "name": "vector-env-test",
    "world": {"obstacles": [{"polygon": {"points": [[0.9, -1.0], [1.1, -1.0], [1.1, 1.0], [0.9, 1.0]]}, "id": "wall"},
                            {"circle": {"center": [0.45, 0.05], "radius": 0.2}, "id": "post"}]},
    "robots": [{"name": "r", "radius": 0.15, "limits": {"v_max": 0.5, "omega_max": 2.0}, "start": [0.0, 0.0, 0.0],
                "sensors": [{"range_ring": {"rays": RAYS, "max_range": 1.5, "noise_std": 0.02, "name": "ring"}}],
                "controller": {"type": "gtg_ao_fw", "goal": [0.2, 0.3], "goal_radius": 0.1, "sensor": "ring",
                               "period": 0.1}}],
    "sim": {"dt": 0.05, "duration": 1.2},
}
STEPS_PER_ACTION = 6


@pytest.fixture(scope="module")
def scenario_file(tmp_path_factory):
    path = tmp_path_factory.mktemp("vector-env") / "env.yaml"
    path.write_text(yaml.safe_dump(SCENARIO, sort_keys=False))
    return str(path)


def _vector(scenario_file, num_envs, **kwargs):
    import hybridnav.envs  # noqa: F401  (registers hybridnav/Navigation-v0)

    return gymnasium.make_vec("hybridnav/Navigation-v0", num_envs=num_envs, scenario=scenario_file,
                              steps_per_action=STEPS_PER_ACTION, **kwargs)


def _sync(scenario_file, num_envs, control, autoreset_mode):
    from hybridnav.envs import NavigationEnv

    return SyncVectorEnv([lambda: NavigationEnv(scenario_file, control=control, steps_per_action=STEPS_PER_ACTION)
                          for _ in range(num_envs)], autoreset_mode=autoreset_mode)


def _actions(env, rng, control):
    if control == "velocity":  # forward mostly, so that goals and the wall are reached
        n = env.num_envs
        return np.column_stack([rng.uniform(0.1, 0.5, n), rng.uniform(-2, 2, n)]).astype(np.float32)
    return rng.integers(0, env.single_action_space.n, env.num_envs)


@pytest.mark.parametrize(("control", "mode"), [("velocity", AutoresetMode.NEXT_STEP), ("mode", AutoresetMode.NEXT_STEP),
                                               ("velocity", AutoresetMode.SAME_STEP)])
def test_equals_gymnasiums_sync_vector_env_step_by_step(scenario_file, control, mode):
    vec = _vector(scenario_file, 3, control=control, autoreset_mode=mode)
    ref = _sync(scenario_file, 3, control, mode)
    assert vec.metadata["autoreset_mode"] == mode
    assert vec.single_observation_space == ref.single_observation_space
    assert vec.observation_space == ref.observation_space and vec.action_space == ref.action_space
    assert data_equivalence(vec.reset(seed=[4, 9, 1]), ref.reset(seed=[4, 9, 1]), exact=True)
    assert data_equivalence(vec.reset(seed=7), ref.reset(seed=7), exact=True)
    rng = np.random.default_rng(0)
    ends = restarts = 0
    ended = np.zeros(3, bool)
    for _ in range(10):
        actions = _actions(vec, rng, control)
        got, want = vec.step(actions), ref.step(actions)
        assert data_equivalence(got, want, exact=True)
        obs, reward, terminated, truncated, info = got
        if mode == AutoresetMode.NEXT_STEP:  # the step after an ending starts the new episode
            assert (info["t"][ended] == 0).all() and (reward[ended] == 0).all()
            assert not (terminated | truncated)[ended].any()
            restarts += ended.sum()
        else:
            assert (info["t"][terminated | truncated] == 0).all()
            if (terminated | truncated).any():
                assert info["_final_obs"].tolist() == (terminated | truncated).tolist()
        ended = terminated | truncated
        ends += ended.sum()
    assert ends >= 4 and (mode != AutoresetMode.NEXT_STEP or restarts >= 3)


def test_disabled_autoreset_and_reset_mask(scenario_file):
    vec = _vector(scenario_file, 3, control="velocity", autoreset_mode="Disabled")
    ref = _sync(scenario_file, 3, "velocity", AutoresetMode.DISABLED)
    assert data_equivalence(vec.reset(seed=2), ref.reset(seed=2), exact=True)
    rng = np.random.default_rng(1)
    resets = 0
    for _ in range(10):
        actions = _actions(vec, rng, "velocity")
        got = vec.step(actions)
        assert data_equivalence(got, ref.step(actions), exact=True)
        ended = got[2] | got[3]
        if ended.any():
            with pytest.raises(RuntimeError, match="reset_mask"):
                vec.step(actions)
            mask = ended.copy()
            assert data_equivalence(vec.reset(options={"reset_mask": mask}), ref.reset(options={"reset_mask": mask}),
                                    exact=True)
            resets += 1
    assert resets >= 2


def test_deterministic_for_a_seed_and_seeds_differ(scenario_file):
    def rollout(seed):
        vec = _vector(scenario_file, 2, control="mode")
        out = [vec.reset(seed=seed)[0]]
        vec.action_space.seed(seed)
        for _ in range(6):
            obs, reward, *_ = vec.step(vec.action_space.sample())
            out += [obs, reward]
        return out

    a, b, c = rollout(3), rollout(3), rollout(4)
    assert all(np.array_equal(x, y) for x, y in zip(a, b))
    assert not all(np.array_equal(x, y) for x, y in zip(a, c))  # noisy sensors: another seed, another episode


def test_one_batched_simulation_render_and_bad_arguments(scenario_file):
    from hybridnav.envs import NavigationVectorEnv

    vec = _vector(scenario_file, 2, control="velocity", render_mode="rgb_array")
    env = vec.unwrapped
    assert isinstance(env, NavigationVectorEnv) and env.simulation.runs == 2
    obs, info = vec.reset(seed=0)
    assert obs.shape == (2, 5 + 8 + 6) and obs.dtype == np.float32 and info["_t"].all()
    assert list(info["mode"]) == ["go_to_goal"] * 2
    vec.step(np.tile(np.float32([0.3, 0.0]), (2, 1)))
    frames = vec.render()
    assert len(frames) == 2 and frames[0].shape[2] == 3
    with pytest.raises(ValueError, match="shape"):
        vec.step(np.zeros((3, 2), np.float32))
    with pytest.raises(ValueError, match="reset_mask"):
        vec.reset(options={"reset_mask": np.zeros(2, bool)})
    with pytest.raises(hybridnav.ScenarioError, match="num_envs"):
        NavigationVectorEnv(0, scenario_file)
    with pytest.raises(hybridnav.ScenarioError, match="autoreset_mode"):
        NavigationVectorEnv(2, scenario_file, autoreset_mode="sometimes")


def test_make_vec_takes_the_vector_entry_point_without_warnings(scenario_file):
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        vec = gymnasium.make_vec("hybridnav.envs:hybridnav/Navigation-v0", num_envs=2, scenario=scenario_file)
    assert type(vec.unwrapped).__name__ == "NavigationVectorEnv"


def test_gymnasiums_vector_wrappers_see_the_episodes(scenario_file):
    from gymnasium.wrappers.vector import RecordEpisodeStatistics

    vec = RecordEpisodeStatistics(_vector(scenario_file, 2, control="velocity"))
    vec.reset(seed=0)
    lengths = []
    for _ in range(5):  # episodes last at most 4 steps
        *_, info = vec.step(np.tile(np.float32([0.2, 0.5]), (2, 1)))
        if "episode" in info:
            lengths += info["episode"]["l"][info["_episode"]].tolist()
    assert lengths and all(1 <= n <= 4 for n in lengths)
