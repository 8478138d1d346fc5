"""Gymnasium environments over :class:`hybridnav.Simulation`: drive a scenario's robot, or choose
its next mode; one at a time, or many as the runs of one batched simulation.

``import hybridnav.envs`` registers ``hybridnav/Navigation-v0``; ``gymnasium.make`` can also import
it itself with the module prefix::

    import gymnasium
    env = gymnasium.make("hybridnav.envs:hybridnav/Navigation-v0",
                         scenario="scenarios/002-office-map.yaml", control="velocity")
    envs = gymnasium.make_vec("hybridnav.envs:hybridnav/Navigation-v0", num_envs=1000,
                              scenario="scenarios/002-office-map.yaml", control="velocity")

``make_vec`` takes the registration's vector entry point, :class:`NavigationVectorEnv`: its
environments are the runs of one :class:`hybridnav.Simulation`, stepped together in one batched
call, each equal step by step to a :class:`NavigationEnv` with the same seed.

The scenario must have one robot (``count: 1``) whose controller has a goal. Each environment
step holds the action over ``steps_per_action`` simulator steps.

Observation (float32): the goal in the robot's frame ``(x, y)``, its distance, the applied
``(v, omega)``, every range reading of the robot's sensors (metres, noise-free, cast on the
world with the simulator's ray caster), and a one-hot of the current mode.

Actions: ``control="velocity"``: ``(v, omega)`` within the robot's limits (``v_max``,
``omega_max``; 1 m/s and pi rad/s where the scenario sets none), applied through the robot's model
and limits; ``control="mode"``: the index of the architecture's mode to switch to (the
architecture's own guards still act after each step, as in the simulator).

Reward per step: ``progress * (distance before - distance after) + time + goal (once, on
arrival) + collision (once, on contact)``, weights from ``reward`` (defaults in
:data:`DEFAULT_REWARD`). Termination: the goal reached (within the controller's ``goal_radius``)
or a contact (the body's clearance below 0). Truncation: the scenario's ``sim.duration``.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from hybridnav.errors import DependencyNotInstalled, ScenarioError

try:
    import gymnasium
    from gymnasium import spaces
    from gymnasium.utils import seeding
    from gymnasium.vector import AutoresetMode, VectorEnv
    from gymnasium.vector.utils import batch_space
except ImportError:  # pragma: no cover - depends on the environment
    raise DependencyNotInstalled("gymnasium", "gym", "hybridnav.envs") from None

__all__ = ["DEFAULT_REWARD", "ENV_ID", "NavigationEnv", "NavigationVectorEnv"]

ENV_ID = "hybridnav/Navigation-v0"
DEFAULT_REWARD = {"progress": 1.0, "time": -0.01, "goal": 10.0, "collision": -10.0}
_INFO_KEYS = ("t", "mode", "clearance", "pose")


class _Navigation:
    """The navigation task over the runs of one :class:`hybridnav.Simulation` (shared by
    :class:`NavigationEnv`, one run, and :class:`NavigationVectorEnv`, many): spaces of one
    environment, batched actions, observations, rewards and ends.

    Parameters
    ----------
    scenario, control, reward, steps_per_action
        As for :class:`NavigationEnv`.
    runs : int
        Environments, one run of the simulation each.
    """

    def __init__(self, scenario: Any, control: str, reward: dict[str, float] | None, steps_per_action: int,
                 runs: int):
        from hybridnav.scenario import Scenario, build_groups, build_world, load_scenario
        from hybridnav.sim import Simulation

        if not isinstance(scenario, Scenario):
            scenario = load_scenario(scenario)
        if control not in ("velocity", "mode"):
            raise ScenarioError(f"control must be 'velocity' or 'mode', got {control!r}")
        if len(scenario.robot_names) != 1:
            raise ScenarioError(f"the environment drives one robot; the scenario has {len(scenario.robot_names)}",
                                path="robots", file=scenario.source)
        config = scenario.controllers[0]
        if config.goal_point() is None:
            raise ScenarioError(f"controller {config.type!r} has no goal", path="robots[0].controller",
                                file=scenario.source)
        unknown = sorted(set(reward or {}) - set(DEFAULT_REWARD))
        if unknown:
            raise ScenarioError(f"unknown reward terms {unknown}; known: {sorted(DEFAULT_REWARD)}")
        if isinstance(steps_per_action, bool) or not isinstance(steps_per_action, int) or steps_per_action < 1:
            raise ScenarioError(f"steps_per_action must be an integer >= 1, got {steps_per_action!r}")
        self.scenario = scenario
        self.control = control
        self.runs = runs
        self.reward_weights = {**DEFAULT_REWARD, **(reward or {})}
        self.steps_per_action = steps_per_action
        self.goal = np.array(config.goal_point(), dtype=float)
        self.goal_radius = float(config.goal_radius)
        self.world = build_world(scenario.spec.world)
        group = build_groups(scenario, self.world)[0]
        self.model, self.sensors = group.model, list(group.sensors.values())
        self.simulation = Simulation(scenario, runs=runs, record=False)
        self.mode_names = self.simulation.reset().mode_names[0]
        self._mode_labels = np.array(self.mode_names, dtype=object)
        self.max_episode_seconds = float(scenario.spec.sim.duration)

        limits = self.model.limits
        v_max = limits.v_max if math.isfinite(limits.v_max) else 1.0
        omega_max = limits.omega_max if math.isfinite(limits.omega_max) else math.pi
        if control == "velocity":
            self.action_space: spaces.Space = spaces.Box(np.array([-v_max, -omega_max], np.float32),
                                                         np.array([v_max, omega_max], np.float32), dtype=np.float32)
        else:
            self.action_space = spaces.Discrete(len(self.mode_names))
        k = sum(s.n_rays for s in self.sensors)
        reach = np.concatenate([s.max_range for s in self.sensors]) if self.sensors else np.zeros(0)
        low = np.concatenate([[-np.inf, -np.inf, 0.0, -np.inf, -np.inf], np.zeros(k), np.zeros(len(self.mode_names))])
        high = np.concatenate([[np.inf] * 5, reach, np.ones(len(self.mode_names))])
        self.observation_space = spaces.Box(low.astype(np.float32), high.astype(np.float32), dtype=np.float32)

    def step(self, actions: Any) -> Any:
        """Hold ``actions`` (``(runs, 2)`` velocities or ``(runs,)`` mode indices) over
        ``steps_per_action`` simulator steps and return the simulation's state."""
        if self.control == "velocity":
            u = np.asarray(actions, dtype=float)
            if u.shape != (self.runs, 2):
                raise ValueError(f"actions must be (v, omega) of shape {(self.runs, 2)}, got shape {u.shape}")
            u = np.clip(u, self.action_space.low, self.action_space.high)
            return self.simulation.step(self.steps_per_action, inputs=u.reshape(self.runs, 1, 2))
        modes = np.asarray(actions)
        n = len(self.mode_names)
        valid = modes.shape == (self.runs,) and np.issubdtype(modes.dtype, np.integer)
        if not valid or ((modes < 0) | (modes >= n)).any():
            raise ValueError(f"actions must be mode indices in 0..{n - 1} of shape {(self.runs,)}, got {actions!r}")
        return self.simulation.step(self.steps_per_action, modes=modes.reshape(self.runs, 1))

    def observe(self, state: Any) -> np.ndarray:
        """Observations ``(runs, obs_dim)`` (float32) of every run."""
        pose = state.pose[:, 0]
        dx, dy = self.goal[0] - pose[:, 0], self.goal[1] - pose[:, 1]
        c, s = np.cos(pose[:, 2]), np.sin(pose[:, 2])
        head = np.column_stack([c * dx + s * dy, -s * dx + c * dy, np.hypot(dx, dy), state.speed[:, 0]])
        ranges = [ring.measure(pose, self.world) for ring in self.sensors]
        one_hot = np.eye(len(self.mode_names))[state.mode[:, 0]]
        return np.concatenate([head, *ranges, one_hot], axis=1).astype(np.float32)

    def distance(self, state: Any) -> np.ndarray:
        """Distance ``(runs,)`` of each robot to the goal."""
        pose = state.pose[:, 0]
        return np.hypot(self.goal[0] - pose[:, 0], self.goal[1] - pose[:, 1])

    def clearance(self, state: Any) -> np.ndarray:
        """Clearance ``(runs,)`` of each robot's body to the obstacles (< 0: contact)."""
        value, _ = self.world.disc_clearance(state.pose[:, 0, :2], np.full(self.runs, self.model.radius))
        return value

    def outcome(self, state: Any, distance_before: np.ndarray, distance: np.ndarray,
                clearance: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Rewards ``(runs,)``, terminated and truncated ``(runs,)`` of the step that led to ``state``."""
        arrived, contact = distance <= self.goal_radius, clearance < 0
        w = self.reward_weights
        reward = (w["progress"] * (distance_before - distance) + w["time"]
                  + np.where(arrived, w["goal"], 0.0) + np.where(contact, w["collision"], 0.0))
        terminated = arrived | contact
        truncated = ~terminated & (state.done | (state.elapsed >= self.max_episode_seconds - 1e-9))
        return reward, terminated, truncated

    def infos(self, state: Any, clearance: np.ndarray) -> dict[str, np.ndarray]:
        """The info of every run: ``t`` (its own time), ``mode`` (name), ``clearance``, ``pose``
        (arrays with the runs first)."""
        return {"t": state.elapsed.copy(), "mode": self._mode_labels[state.mode[:, 0]],
                "clearance": np.array(clearance, dtype=float),
                "pose": state.pose[:, 0].copy()}


def _draw(task: _Navigation, path: np.ndarray, pose: np.ndarray, t: float, mode: str) -> np.ndarray:
    """The world, a path ``(S, 2)``, the robot at ``pose (3,)`` and the goal as an RGB array."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure
    from matplotlib.patches import Circle

    from hybridnav.viz import draw_world

    fig = Figure(figsize=(4, 4), dpi=80)
    canvas = FigureCanvasAgg(fig)
    ax = fig.add_subplot()
    draw_world(ax, task.scenario.spec.world)
    radius = task.model.radius
    ax.plot(path[:, 0], path[:, 1], lw=1.2)
    ax.add_patch(Circle(pose[:2], radius, color="tab:blue"))
    ax.plot([pose[0], pose[0] + 2 * radius * math.cos(pose[2])],
            [pose[1], pose[1] + 2 * radius * math.sin(pose[2])], color="k", lw=1)
    ax.plot(*task.goal, "kx", ms=8, mew=2)
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_title(f"t = {t:.2f} s, {mode}", fontsize=9)
    canvas.draw()
    return np.asarray(canvas.buffer_rgba())[..., :3].copy()


def _check_render_mode(render_mode: str | None) -> None:
    if render_mode not in (None, "rgb_array"):
        raise ScenarioError(f"render_mode must be None or 'rgb_array', got {render_mode!r}")


class NavigationEnv(gymnasium.Env):
    """Navigate the single robot of a scenario to its controller's goal.

    Parameters
    ----------
    scenario : str, path or Scenario
    control : {"velocity", "mode"}
    reward : dict, optional
        Weights ``progress``, ``time``, ``goal``, ``collision`` (missing keys keep
        :data:`DEFAULT_REWARD`).
    steps_per_action : int
        Simulator steps per environment step.
    render_mode : {"rgb_array"} or None
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 10}

    def __init__(self, scenario: Any, control: str = "velocity", reward: dict[str, float] | None = None,
                 steps_per_action: int = 10, render_mode: str | None = None):
        _check_render_mode(render_mode)
        self._task = task = _Navigation(scenario, control, reward, steps_per_action, runs=1)
        self.render_mode = render_mode
        self.scenario, self.control, self.simulation = task.scenario, task.control, task.simulation
        self.mode_names, self.goal = task.mode_names, task.goal
        self.action_space, self.observation_space = task.action_space, task.observation_space
        self._state: Any = None
        self._distance = np.zeros(1)
        self._path: list[np.ndarray] = []  # positions after each step, for render()

    def _single(self, state: Any, clearance: np.ndarray) -> tuple[np.ndarray, dict[str, Any]]:
        info = self._task.infos(state, clearance)
        return self._task.observe(state)[0], {"t": float(info["t"][0]), "mode": info["mode"][0],
                                              "clearance": float(info["clearance"][0]), "pose": info["pose"][0]}

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> tuple[np.ndarray, dict]:
        super().reset(seed=seed)
        sim_seed = seed if seed is not None else int(self.np_random.integers(2**31))
        self._state = state = self.simulation.reset(seed=sim_seed)
        self._distance = self._task.distance(state)
        self._path = [state.pose[0, 0, :2].copy()]
        return self._single(state, self._task.clearance(state))

    def step(self, action: Any) -> tuple[np.ndarray, float, bool, bool, dict]:
        if self._state is None:
            raise RuntimeError("call reset() before step()")
        if self.control == "velocity":
            actions = np.asarray(action, dtype=float).reshape(1, 2)
        else:
            if not self.action_space.contains(int(action)):
                raise ValueError(f"action must be a mode index in 0..{len(self.mode_names) - 1}, got {action!r}")
            actions = np.array([int(action)])
        task = self._task
        self._state = state = task.step(actions)
        distance, clearance = task.distance(state), task.clearance(state)
        reward, terminated, truncated = task.outcome(state, self._distance, distance, clearance)
        self._distance = distance
        self._path.append(state.pose[0, 0, :2].copy())
        obs, info = self._single(state, clearance)
        return obs, float(reward[0]), bool(terminated[0]), bool(truncated[0]), info

    def render(self) -> np.ndarray | None:
        """The world, the path so far and the robot as an RGB array (``render_mode="rgb_array"``)."""
        if self.render_mode != "rgb_array" or self._state is None:
            return None
        return _draw(self._task, np.array(self._path), self._state.pose[0, 0], self._state.t,
                     self.mode_names[self._state.mode[0, 0]])


class NavigationVectorEnv(VectorEnv):
    """``num_envs`` navigation environments as the runs of one batched simulation.

    Environment ``i`` behaves step by step as a :class:`NavigationEnv` of the same arguments
    reset with the same seed (``reset(seed=s)`` seeds environment ``i`` with ``s + i``, as
    Gymnasium's vector environments do); all of them advance in one call of the batched engine.
    Ended environments restart alone (:meth:`hybridnav.Simulation.restart`), as
    ``autoreset_mode`` says (Gymnasium's :class:`~gymnasium.vector.AutoresetMode`):
    ``NEXT_STEP`` (default: the step after an ending returns the new episode's first
    observation, reward 0 and no ending, the action being ignored), ``SAME_STEP`` (the ending step
    returns the new first observation; the last one is in ``infos["final_obs"]``, its info in
    ``infos["final_info"]``), or ``DISABLED`` (reset them with
    ``reset(options={"reset_mask": mask})``).

    Parameters
    ----------
    num_envs : int
    scenario, control, reward, steps_per_action, render_mode
        As for :class:`NavigationEnv`.
    autoreset_mode : AutoresetMode or str
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 10, "autoreset_mode": AutoresetMode.NEXT_STEP}

    def __init__(self, num_envs: int, scenario: Any, control: str = "velocity",
                 reward: dict[str, float] | None = None, steps_per_action: int = 10,
                 render_mode: str | None = None, autoreset_mode: AutoresetMode | str = AutoresetMode.NEXT_STEP):
        if isinstance(num_envs, bool) or not isinstance(num_envs, int | np.integer) or num_envs < 1:
            raise ScenarioError(f"num_envs must be an integer >= 1, got {num_envs!r}")
        try:
            autoreset_mode = AutoresetMode(autoreset_mode)
        except ValueError:
            known = [m.value for m in AutoresetMode]
            raise ScenarioError(f"autoreset_mode must be one of {known}, got {autoreset_mode!r}") from None
        _check_render_mode(render_mode)
        self.num_envs = int(num_envs)
        self._task = task = _Navigation(scenario, control, reward, steps_per_action, runs=self.num_envs)
        self.render_mode = render_mode
        self.autoreset_mode = autoreset_mode
        self.metadata = {**type(self).metadata, "autoreset_mode": autoreset_mode}
        self.scenario, self.control, self.simulation = task.scenario, task.control, task.simulation
        self.mode_names, self.goal = task.mode_names, task.goal
        self.single_action_space, self.single_observation_space = task.action_space, task.observation_space
        self.action_space = batch_space(task.action_space, self.num_envs)
        self.observation_space = batch_space(task.observation_space, self.num_envs)
        self._env_random: list[np.random.Generator | None] = [None] * self.num_envs
        self._state: Any = None
        self._observations = np.zeros((self.num_envs, *task.observation_space.shape), np.float32)
        self._distance = np.zeros(self.num_envs)
        self._autoreset = np.zeros(self.num_envs, bool)
        self._history: list[np.ndarray] = []  # positions (num_envs, 2) after each step, for render()
        self._episode_start = np.zeros(self.num_envs, np.int64)  # where each episode begins in it

    # ------------------------------------------------------------------ helpers
    def _episode_seed(self, env: int, seed: int | None) -> int:
        """The simulation seed of environment ``env``'s next episode, as :meth:`NavigationEnv.reset`
        draws it (its own generator, seeded by ``seed`` when given)."""
        if seed is not None:
            self._env_random[env], _ = seeding.np_random(seed)
            return int(seed)
        if self._env_random[env] is None:
            self._env_random[env], _ = seeding.np_random()
        return int(self._env_random[env].integers(2**31))

    def _restart(self, envs: np.ndarray, seeds: list[int | None]) -> Any:
        """Start new episodes in the environments ``envs`` and return the simulation's state."""
        sim_seeds = [self._episode_seed(int(i), s) for i, s in zip(envs.tolist(), seeds)]
        state = self.simulation.restart(envs, seeds=sim_seeds)
        self._distance[envs] = self._task.distance(state)[envs]
        self._autoreset[envs] = False
        if self.render_mode is not None:
            self._episode_start[envs] = len(self._history)
            self._history.append(state.pose[:, 0, :2].copy())
        return state

    @staticmethod
    def _masked(infos: dict[str, np.ndarray], mask: np.ndarray) -> dict[str, np.ndarray]:
        """Gymnasium's vector form: each key with its mask ``_key (num_envs,)``, entries outside
        ``mask`` left empty."""
        out: dict[str, np.ndarray] = {}
        for key in _INFO_KEYS:
            value = infos[key].copy()
            value[~mask] = None if value.dtype == object else 0
            out[key], out[f"_{key}"] = value, mask.copy()
        return out

    # --------------------------------------------------------------------- API
    def reset(self, *, seed: int | list[int | None] | None = None,
              options: dict[str, Any] | None = None) -> tuple[np.ndarray, dict[str, Any]]:
        """Start new episodes in every environment (or those of ``options["reset_mask"]``).

        Parameters
        ----------
        seed : int, list of int or None, optional
            ``s``: environment ``i`` is seeded with ``s + i``; a list: one seed (or ``None``)
            per environment.
        options : dict, optional
            ``reset_mask``: boolean array ``(num_envs,)`` of the environments to reset.
        """
        if seed is None:
            seeds: list[int | None] = [None] * self.num_envs
        elif isinstance(seed, int | np.integer):
            super().reset(seed=int(seed))
            seeds = [int(seed) + i for i in range(self.num_envs)]
        else:
            seeds = list(seed)
            if len(seeds) != self.num_envs:
                raise ValueError(f"seed must be an int or a list of {self.num_envs} seeds, got {len(seeds)}")
        mask = np.ones(self.num_envs, bool)
        if options is not None and "reset_mask" in options:
            mask = options["reset_mask"]
            if not isinstance(mask, np.ndarray) or mask.dtype != np.bool_ or mask.shape != (self.num_envs,):
                raise ValueError(f"options['reset_mask'] must be a boolean array of shape ({self.num_envs},), "
                                 f"got {mask!r}")
            if not mask.any():
                raise ValueError("options['reset_mask'] must select at least one environment")
        if self._state is None and not mask.all():
            raise ValueError("the first reset() starts every environment: give no reset_mask")
        if mask.all():
            self.simulation.reset()
            self._history, self._episode_start[:] = [], 0
        envs = np.flatnonzero(mask)
        self._state = state = self._restart(envs, [seeds[i] for i in envs.tolist()])
        self._observations[envs] = self._task.observe(state)[envs]
        return self._observations.copy(), self._masked(self._task.infos(state, self._task.clearance(state)), mask)

    def step(self, actions: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, dict[str, Any]]:
        """Step every environment with its action ``actions[i]`` (all in one batched call).

        Returns
        -------
        observations : ndarray of shape (num_envs, obs_dim), float32
        rewards : ndarray of shape (num_envs,)
        terminations, truncations : ndarray of shape (num_envs,), bool
        infos : dict
            ``t``, ``mode``, ``clearance``, ``pose`` per environment, with their masks ``_t``, ...
        """
        if self._state is None:
            raise RuntimeError("call reset() before step()")
        if self.autoreset_mode == AutoresetMode.DISABLED and self._autoreset.any():
            raise RuntimeError(f"environments {np.flatnonzero(self._autoreset).tolist()} have ended; with "
                               "autoreset_mode DISABLED reset them with reset(options={'reset_mask': mask})")
        task = self._task
        state = task.step(actions)  # environments about to be reset step too, and are restarted below
        distance, clearance = task.distance(state), task.clearance(state)
        rewards, terminated, truncated = task.outcome(state, self._distance, distance, clearance)
        self._distance = distance
        if self.render_mode is not None:
            self._history.append(state.pose[:, 0, :2].copy())
        observations = task.observe(state)
        infos = self._masked(task.infos(state, clearance), np.ones(self.num_envs, bool))
        ended = terminated | truncated
        if self.autoreset_mode == AutoresetMode.NEXT_STEP:
            restart = self._autoreset.copy()
            rewards[restart], terminated[restart], truncated[restart] = 0.0, False, False
        elif self.autoreset_mode == AutoresetMode.SAME_STEP:
            restart = ended
            if ended.any():
                final_obs = np.full(self.num_envs, None, dtype=object)
                for i in np.flatnonzero(ended).tolist():
                    final_obs[i] = observations[i].copy()
                infos.update(final_obs=final_obs, _final_obs=ended.copy(),
                             final_info=self._masked(infos, ended), _final_info=ended.copy())
        else:
            restart = np.zeros(self.num_envs, bool)
        if restart.any():
            envs = np.flatnonzero(restart)
            state = self._restart(envs, [None] * envs.size)
            observations[envs] = task.observe(state)[envs]
            for key, value in task.infos(state, task.clearance(state)).items():
                infos[key][envs] = value[envs]
        self._state = state
        self._observations = observations
        # the environments to restart at the next step (NEXT_STEP), or to be reset (DISABLED)
        self._autoreset = (terminated | truncated) if self.autoreset_mode != AutoresetMode.SAME_STEP \
            else np.zeros(self.num_envs, bool)
        return observations.copy(), rewards, terminated, truncated, infos

    def render(self) -> tuple[np.ndarray, ...] | None:
        """One RGB frame per environment (world, its episode's path, robot, goal) with
        ``render_mode="rgb_array"``."""
        if self.render_mode != "rgb_array" or self._state is None:
            return None
        state, path = self._state, np.array(self._history)
        return tuple(_draw(self._task, path[self._episode_start[i]:, i], state.pose[i, 0], float(state.elapsed[i]),
                           self.mode_names[state.mode[i, 0]]) for i in range(self.num_envs))


def _register() -> None:
    if ENV_ID not in gymnasium.registry:
        gymnasium.register(id=ENV_ID, entry_point="hybridnav.envs:NavigationEnv",
                           vector_entry_point="hybridnav.envs:NavigationVectorEnv", disable_env_checker=False)


_register()
