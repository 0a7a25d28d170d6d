"""What the robot's sensor sees (``sensing="line_of_sight"``, docs/MODEL.md section 4.7): a range,
a field of view about the robot's heading, and walls that occlude.

A sensor is three numbers (:func:`sensor_params`): whether it is limited at all (0: the paper's
tracker sees everyone in the building), its range and the cosine of half its field of view. The
robots' poses per model step, ``(n_robots, n_steps, 3)`` (x, y, heading), say where it looks from;
a pedestrian is seen when some robot sees it.
"""

from __future__ import annotations

import numba as nb
import numpy as np

from guide_env.config import Config
from guide_env.geometry.raycast import segment_hits_walls


def sensor_params(config: Config) -> np.ndarray:
    """The sensor of ``config``: (limited, range [m], cos(half field of view))."""
    limited = config.sensing == "line_of_sight"
    return np.array([float(limited), config.sensor_range, np.cos(config.sensor_fov / 2.0)])


@nb.njit(cache=True)
def in_sight(
    walls: np.ndarray, sensor: np.ndarray, rx: float, ry: float, rh: float, x: float, y: float
) -> bool:
    """Whether a sensor at (rx, ry) facing ``rh`` [rad] sees the point (x, y)."""
    if sensor[0] == 0.0:
        return True
    dx, dy = x - rx, y - ry
    d2 = dx * dx + dy * dy
    if d2 > sensor[1] * sensor[1]:
        return False
    if d2 > 1e-18 and dx * np.cos(rh) + dy * np.sin(rh) < sensor[2] * np.sqrt(d2):
        return False
    return not segment_hits_walls(rx, ry, x, y, walls)


@nb.njit(cache=True)
def seen(
    walls: np.ndarray, sensor: np.ndarray, poses: np.ndarray, step: int, x: float, y: float
) -> bool:
    """Whether some robot, posed at ``poses[r, step]``, sees the point (x, y)."""
    if sensor[0] == 0.0:
        return True
    for r in range(poses.shape[0]):
        if in_sight(walls, sensor, poses[r, step, 0], poses[r, step, 1], poses[r, step, 2], x, y):
            return True
    return False
