"""Sonar cases 1–7 of Cernega & Solea (docs/seed004.md §4.2) from the six front sonars, for a batch."""

from __future__ import annotations

import numpy as np

from typing import Any

from hybridnav.des.formation._reconstruction import CASE_SEARCH, CASE_STOP, PAIRS
from hybridnav.errors import ScenarioError
from hybridnav.laws import law, xp

__all__ = ["pair_case", "sonar_case"]

_PAIR_INDEX = np.array(PAIRS, dtype=np.intp) - 1  # (5, 2) zero-based sonar indices
_PAIR_INDEX.flags.writeable = False


@law
def pair_case(seen: Any, pairs: Any, detect_range: float, min_distance: float, visible: Any,
              require_both: float) -> Any:
    """The case rule of :func:`sonar_case` as a law (see :mod:`hybridnav.laws`): the case 1..7 (a
    float) from the readings ``seen[k]`` of the six sonars (a list of columns).

    Parameters
    ----------
    seen : list of six floats or arrays of shape (N,)
        Readings (m), not NaN.
    pairs : ndarray of shape (5, 2), int
        Zero-based sonars of the pairs of cases 1..5.
    detect_range, min_distance : float
    visible : bool or array of shape (N,) of bool
        Whether the leader is visible (case 7 where not).
    require_both : float
        1.0: a pair needs both its sonars.
    """
    none = seen[0] != seen[0]  # False, shaped as a column (readings are never NaN)
    best_near = xp.where(none, xp.inf, xp.inf)
    best_far = best_near
    best = xp.where(none, 0.0, 0.0)
    detects = none
    inside = none
    for j in range(pairs.shape[0]):
        ra = seen[pairs[j, 0]]
        rb = seen[pairs[j, 1]]
        da = ra < detect_range
        db = rb < detect_range
        hit = xp.where(require_both > 0.5, da & db, da | db)
        ma = xp.where(da, ra, xp.inf)
        mb = xp.where(db, rb, xp.inf)
        near = xp.where(hit, xp.minimum(ma, mb), xp.inf)
        far = xp.where(hit, xp.maximum(ma, mb), xp.inf)
        # ranked by the nearer reading, then the farther one, then the case number
        better = (near < best_near) | ((near == best_near) & (far < best_far))
        best_near = xp.where(better, near, best_near)
        best_far = xp.where(better, far, best_far)
        best = xp.where(better, 1.0 * j, best)
        detects = detects | hit
    for k in range(len(seen)):
        inside = inside | (seen[k] < min_distance)
    case = xp.where(detects & visible, best + 1.0, 1.0 * CASE_SEARCH)
    return xp.where(inside, 1.0 * CASE_STOP, case)


def sonar_case(
    ranges: np.ndarray,
    *,
    detect_range: float,
    min_distance: float,
    leader_visible: np.ndarray | None = None,
    require_both: bool = False,
) -> np.ndarray:
    """Map ``pioneer_sonar6`` readings to the cases 1–7 of docs/seed004.md §4.2.

    Sonars are numbered 1..6 from +50° to −50°. In order of priority:

    * case 6 (stop): any reading below ``min_distance`` (the sensitivity sphere);
    * case 7 (search): nothing detected, or ``leader_visible`` is False;
    * cases 1–5: the adjacent pair (3&4, 2&3, 4&5, 1&2, 5&6) with the nearest reading. A pair
      detects when one of its sonars reads below ``detect_range`` (both, with
      ``require_both=True``). Pairs are ranked by their nearer reading, then their farther one,
      then the case number, so a lone detection on sonar 3 or 4 gives case 1, on 2 case 2, on 5
      case 3, on 1 case 4 and on 6 case 5.

    Parameters
    ----------
    ranges : array_like of shape (N, 6)
        Readings in metres; no echo reads the sensor's max range (or ``inf``). NaN is refused.
    detect_range : float
        Readings below it are detections (> ``min_distance``).
    min_distance : float
        Radius of the sensitivity sphere (> 0; the paper: the follower's length).
    leader_visible : array_like of bool, shape (N,), optional
        When given, robots whose leader is not visible get case 7 (unless case 6): the sonar
        cannot tell the leader from an obstacle.
    require_both : bool, default False
        Literal reading of the paper ("sonar 3 and 4 detect"): a pair needs both sonars.

    Returns
    -------
    ndarray of shape (N,), int8
        Case 1..7 per robot.

    Raises
    ------
    ScenarioError
        Wrong shape, NaN readings, or distances out of order.

    Examples
    --------
    >>> import numpy as np
    >>> far = np.full(6, 5.0)
    >>> r = np.stack([far, far, far, far])
    >>> r[0, [2, 3]] = 1.0          # sonars 3 and 4: straight ahead
    >>> r[1, [0, 1]] = [1.2, 1.0]   # sonars 1 and 2: far left
    >>> r[2, 4] = 0.3               # sonar 5 inside the sphere
    >>> sonar_case(r, detect_range=2.0, min_distance=0.5).tolist()
    [1, 4, 6, 7]
    """
    r = np.asarray(ranges, dtype=float)
    if r.ndim != 2 or r.shape[1] != 6:
        raise ScenarioError(f"ranges must have shape (N, 6); got {r.shape}", path="ranges")
    if np.isnan(r).any():
        raise ScenarioError("ranges contain NaN", path="ranges")
    if not (0.0 < min_distance < detect_range):
        raise ScenarioError(
            f"need 0 < min_distance < detect_range; got min_distance={min_distance!r}, "
            f"detect_range={detect_range!r}",
            path="min_distance",
        )
    visible = np.ones(r.shape[0], dtype=bool)
    if leader_visible is not None:
        visible = np.asarray(leader_visible, dtype=bool)
        if visible.shape != (r.shape[0],):
            raise ScenarioError(
                f"leader_visible must have shape ({r.shape[0]},); got {visible.shape}",
                path="leader_visible",
            )
    case = pair_case(list(r.T), _PAIR_INDEX, float(detect_range), float(min_distance), visible, 1.0 if require_both else 0.0)
    return np.broadcast_to(case, (r.shape[0],)).astype(np.int8)
