"""Range rings: sets of range rays fixed on a robot body (IR rings, sonar arcs, lidars)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from hybridnav.errors import ScenarioError
from hybridnav import geometry

if TYPE_CHECKING:
    from hybridnav.geometry import World

__all__ = ["RangeRing"]


def _frozen_array(values: Any, what: str) -> np.ndarray:
    try:
        array = np.array(values, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise ScenarioError(f"{what} must be numbers, got {values!r}") from exc
    array.flags.writeable = False
    return array


def _as_poses(poses: Any) -> np.ndarray:
    array = np.asarray(poses, dtype=np.float64)
    if array.ndim != 2 or array.shape[1] != 3:
        raise ValueError(f"poses must have shape (N, 3) [x, y, theta], got shape {array.shape}")
    return array


@dataclass(frozen=True, slots=True, eq=False)
class RangeRing:
    """Range rays fixed on a robot body, each measured from its own origin.

    Parameters
    ----------
    rays : array_like of shape (K, 3)
        [x, y, angle] of each ray in the body frame (x forward, y left; angle in radians,
        counter-clockwise from forward).
    max_range : float or array_like of shape (K,)
        Reading when nothing is hit within it (metres, > 0).
    min_range : float, optional
        Readings below it read ``min_range`` (the sensor's blind zone), >= 0.
    noise_std : float, optional
        Standard deviation (metres) of the additive Gaussian noise applied by :meth:`measure`.
    name : str, optional
        Label of the ring (a preset's name).

    Attributes
    ----------
    rays : ndarray of shape (K, 3), read-only
    max_range : ndarray of shape (K,), read-only
        Always stored per ray.
    """

    rays: np.ndarray
    max_range: np.ndarray
    min_range: float = 0.0
    noise_std: float = 0.0
    name: str = "range_ring"

    def __post_init__(self) -> None:
        rays = _frozen_array(self.rays, "range ring rays")
        if rays.ndim != 2 or rays.shape[1] != 3 or rays.shape[0] == 0:
            raise ScenarioError(
                f"range ring rays must have shape (K, 3) [x, y, angle] with K >= 1, "
                f"got shape {rays.shape}"
            )
        if not np.all(np.isfinite(rays)):
            raise ScenarioError("range ring rays must be finite")
        k = rays.shape[0]
        max_range = np.asarray(self.max_range, dtype=np.float64)
        if max_range.ndim == 0:
            max_range = np.full(k, float(max_range))
        if max_range.shape != (k,):
            raise ScenarioError(
                f"range ring max_range must be a number or have shape ({k},), "
                f"got shape {max_range.shape}"
            )
        if not np.all(np.isfinite(max_range) & (max_range > 0)):
            raise ScenarioError(
                f"range ring max_range must be finite and > 0, got {max_range.tolist()}"
            )
        min_range = float(self.min_range)
        if not (np.isfinite(min_range) and 0.0 <= min_range < float(max_range.min())):
            raise ScenarioError(
                f"range ring min_range must be >= 0 and below every max_range "
                f"({float(max_range.min())}), got {min_range}"
            )
        noise_std = float(self.noise_std)
        if not (np.isfinite(noise_std) and noise_std >= 0.0):
            raise ScenarioError(f"range ring noise_std must be >= 0, got {noise_std}")
        if not isinstance(self.name, str):
            raise ScenarioError(f"range ring name must be a string, got {self.name!r}")
        max_range = max_range.copy()
        max_range.flags.writeable = False
        object.__setattr__(self, "rays", rays)
        object.__setattr__(self, "max_range", max_range)
        object.__setattr__(self, "min_range", min_range)
        object.__setattr__(self, "noise_std", noise_std)

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, RangeRing):
            return NotImplemented
        return (
            self.name == other.name
            and self.min_range == other.min_range
            and self.noise_std == other.noise_std
            and np.array_equal(self.rays, other.rays)
            and np.array_equal(self.max_range, other.max_range)
        )

    def __hash__(self) -> int:
        return hash(
            (self.name, self.min_range, self.noise_std, self.rays.tobytes(), self.max_range.tobytes())
        )

    @classmethod
    def preset(cls, name: str) -> RangeRing:
        """The named preset ring (see :func:`hybridnav.sensors.range_ring_preset`)."""
        from hybridnav.sensors._presets import range_ring_preset

        return range_ring_preset(name)

    @property
    def n_rays(self) -> int:
        """Number of rays K."""
        return int(self.rays.shape[0])

    def _world_rays(self, poses: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """World-frame origins (N, K, 2) and unit directions (N, K, 2)."""
        cos_theta = np.cos(poses[:, 2])[:, None]
        sin_theta = np.sin(poses[:, 2])[:, None]
        x, y, angle = self.rays.T
        origins = np.empty((poses.shape[0], self.n_rays, 2))
        origins[..., 0] = poses[:, 0:1] + cos_theta * x - sin_theta * y
        origins[..., 1] = poses[:, 1:2] + sin_theta * x + cos_theta * y
        cos_angle = np.cos(angle)
        sin_angle = np.sin(angle)
        directions = np.empty_like(origins)
        directions[..., 0] = cos_theta * cos_angle - sin_theta * sin_angle
        directions[..., 1] = sin_theta * cos_angle + cos_theta * sin_angle
        return origins, directions

    def ray_poses(self, poses: Any) -> np.ndarray:
        """World-frame origin and direction of every ray.

        Parameters
        ----------
        poses : array_like of shape (N, 3)
            Robot poses [x, y, theta].

        Returns
        -------
        ndarray of shape (N, K, 3)
            [x, y, angle] of each ray in the world frame (angle = theta + body angle, not
            wrapped).
        """
        return geometry.body_ray_poses_kernel(np.ascontiguousarray(_as_poses(poses)), np.ascontiguousarray(self.rays))

    def ray_poses_reference(self, poses: Any) -> np.ndarray:
        """:meth:`ray_poses` in NumPy (the reference of its compiled kernel)."""
        pose = _as_poses(poses)
        origins, _ = self._world_rays(pose)
        return np.concatenate([origins, (pose[:, 2:3] + self.rays[:, 2])[..., None]], axis=-1)

    def measure(
        self, poses: Any, world: World, discs: Any = None, noise: Any = None
    ) -> np.ndarray:
        """Readings of the ring for a batch of robot poses.

        Parameters
        ----------
        poses : array_like of shape (N, 3)
            Robot poses [x, y, theta].
        world : World
            The obstacles.
        discs : array_like of shape (N, M, 3) or RobotDiscs, optional
            Other bodies [cx, cy, r] seen by each robot; r <= 0 entries are ignored (leave the
            robot's own body out that way). Or, for many robots, the other robots' bodies
            through a neighbour grid (``DiscGrid(...).seen_by(run, member)``): the same
            readings, with memory and time linear in the robots.
        noise : array_like of shape (N, K), optional
            Standard-normal draws from the caller's random stream; the reading becomes
            ``range + noise_std * noise``. Readings at ``max_range`` (no hit) are not noised.
            Without it the readings are noiseless, whatever ``noise_std``.

        Returns
        -------
        ndarray of shape (N, K)
            Ranges from each ray's own origin, clipped to [min_range, max_range].
        """
        ranges = world.cast_body_rays(_as_poses(poses), self.rays, self.max_range, discs)
        if noise is not None:
            draws = np.asarray(noise, dtype=np.float64)
            if draws.shape != ranges.shape:
                raise ValueError(
                    f"noise must have shape {ranges.shape} (N, K), got shape {draws.shape}"
                )
            if self.noise_std > 0.0:
                hit = ranges < self.max_range
                ranges = np.where(hit, ranges + self.noise_std * draws, ranges)
        return np.clip(ranges, self.min_range, self.max_range)

    def hit_points(self, poses: Any, ranges: Any) -> np.ndarray:
        """World points at the given readings along each ray.

        Parameters
        ----------
        poses : array_like of shape (N, 3)
        ranges : array_like of shape (N, K)

        Returns
        -------
        ndarray of shape (N, K, 2)
            ``origin + range * direction`` of each ray.
        """
        pose = _as_poses(poses)
        distance = np.asarray(ranges, dtype=np.float64)
        if distance.shape != (pose.shape[0], self.n_rays):
            raise ValueError(
                f"ranges must have shape ({pose.shape[0]}, {self.n_rays}), got shape {distance.shape}"
            )
        origins, directions = self._world_rays(pose)
        return origins + distance[..., None] * directions
