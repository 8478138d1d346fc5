"""VMAS (the batched PyTorch multi-robot simulator): the move-to-point law on its DiffDrive
unicycle, like-for-like with hybridnav's batched runs.

One agent per environment, ``num_envs = N`` environments stepped together on the CPU; DiffDrive
dynamics with Euler integration, ``dt`` as given, one substep, no drag, no collisions; the action
``(v, omega)`` is the law computed in PyTorch from the agents' poses and clamped by the agent's
``u_range`` (the limits). VMAS works in float32.

VMAS is not a dependency of hybridnav: :func:`available` says whether it can be imported here
(``pip install torch vmas``), and benchmarks skip it cleanly when it cannot.
"""

from __future__ import annotations

import importlib.util
import time
from typing import Any

import numpy as np

__all__ = ["available", "run_vmas"]


def available() -> bool:
    """Whether VMAS and PyTorch can be imported."""
    return importlib.util.find_spec("vmas") is not None and importlib.util.find_spec("torch") is not None


def _scenario(starts: np.ndarray, v_max: float, omega_max: float) -> Any:
    import torch
    from vmas.simulator.core import Agent, World
    from vmas.simulator.dynamics.diff_drive import DiffDrive
    from vmas.simulator.scenario import BaseScenario

    class MoveToPoint(BaseScenario):
        """One DiffDrive agent per environment, started at ``starts[env]`` (x, y, theta)."""

        def make_world(self, batch_dim: int, device: Any, **kwargs: Any) -> World:
            world = World(batch_dim, device, dt=kwargs.pop("dt"), substeps=1, drag=0.0)
            world.add_agent(Agent(name="robot", collide=False, u_range=[v_max, omega_max], u_multiplier=[1.0, 1.0],
                                  dynamics=DiffDrive(world, integration="euler")))
            self.starts = torch.as_tensor(starts, dtype=torch.float32, device=device)
            return world

        def reset_world_at(self, env_index: int | None = None) -> None:
            agent = self.world.agents[0]
            if env_index is None:
                agent.set_pos(self.starts[:, :2], batch_index=None)
                agent.set_rot(self.starts[:, 2:3], batch_index=None)
            else:
                agent.set_pos(self.starts[env_index, :2], batch_index=env_index)
                agent.set_rot(self.starts[env_index, 2:3], batch_index=env_index)

        def observation(self, agent: Agent) -> Any:
            return torch.cat([agent.state.pos, agent.state.rot], dim=-1)

        def reward(self, agent: Agent) -> Any:
            return torch.zeros(self.world.batch_dim, device=self.world.device)

    return MoveToPoint()


def run_vmas(starts: np.ndarray, steps: int, *, goal: tuple[float, float], k_v: float, k_h: float, v_max: float,
             omega_max: float, dt: float) -> tuple[float, np.ndarray]:
    """Step ``len(starts)`` environments ``steps`` times under the move-to-point law.

    Parameters
    ----------
    starts : ndarray of shape (N, 3)
        Start poses ``(x, y, theta)``.
    steps : int
    goal, k_v, k_h, v_max, omega_max, dt
        The law ``v = k_v d``, ``omega = k_h wrap(atan2(dy, dx) - theta)``, its limits and the step.

    Returns
    -------
    seconds : float
        Wall time of the ``steps`` calls of ``env.step`` (with the law), after one warm-up step.
    final : ndarray of shape (N, 3)
        Final poses.
    """
    import torch
    import vmas

    env = vmas.make_env(scenario=_scenario(starts, v_max, omega_max), num_envs=len(starts), device="cpu",
                        continuous_actions=True, clamp_actions=True, max_steps=None, seed=0, dt=dt)

    def action(obs: Any) -> Any:
        dx, dy = goal[0] - obs[:, 0], goal[1] - obs[:, 1]
        v = k_v * torch.sqrt(dx * dx + dy * dy)
        e = torch.atan2(dy, dx) - obs[:, 2]
        omega = k_h * -(torch.remainder(-e + torch.pi, 2 * torch.pi) - torch.pi)
        return torch.stack([v, omega], dim=-1)

    with torch.no_grad():
        obs = env.reset()[0]
        obs = env.step([action(obs)])[0][0]  # warm-up
        env.reset()
        obs = env.reset()[0]
        start = time.perf_counter()
        for _ in range(steps):
            obs = env.step([action(obs)])[0][0]
        seconds = time.perf_counter() - start
    return seconds, obs.double().numpy().copy()
