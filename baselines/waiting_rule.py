"""The scripted agents' waiting rule (docs/MODEL.md section 5.2): where a robot that may be sent
to wait goes while it offers no guidance.

It goes to the waiting point whose sensor would see most of the visitors it may offer guidance
to now (their tracked positions; the sensor's range, field of view and walls, even where the
tracker sees the whole building: being near the crowd shortens the drives), the home (point 0)
where no point sees more than another. It stays at the point it was sent to while none sees more.
"""

from __future__ import annotations

import numba as nb
import numpy as np

from guide_env.config import Config
from guide_env.geometry import Geometry
from guide_env.perception.sight import in_sight
from guide_env.view import RobotView
from guide_env.world import Action


class WaitingRule:
    """The waiting rule for the robot of one map and config."""

    def __init__(self, geometry: Geometry, config: Config) -> None:
        self.walls = geometry.walls
        # a limited sensor as the config has it, also where the tracker is not limited
        self.sensor = np.array([1.0, config.sensor_range, np.cos(config.sensor_fov / 2.0)])

    def __call__(self, view: RobotView) -> Action:
        """The action of an available robot that offers no guidance now: keep course, or move
        to the point that sees most of the visitors it may offer guidance to."""
        if not view.can_initiate or not len(view.waiting_points):
            return Action.keep()
        peds = view.pedestrians
        xy = np.ascontiguousarray(peds.position[peds.offerable])
        counts = crowd_in_sight(self.walls, self.sensor, view.waiting_points, xy)
        best = int(np.argmax(counts))
        if view.goal >= 0 and counts[view.goal] >= counts[best]:
            return Action.keep()
        return Action.move(best)


@nb.njit(cache=True)
def crowd_in_sight(
    walls: np.ndarray, sensor: np.ndarray, poses: np.ndarray, xy: np.ndarray
) -> np.ndarray:
    """(W,) how many of the points ``xy`` a sensor at each of ``poses`` (x, y, heading) sees."""
    counts = np.zeros(poses.shape[0], np.int64)
    for w in range(poses.shape[0]):
        for i in range(xy.shape[0]):
            if in_sight(walls, sensor, poses[w, 0], poses[w, 1], poses[w, 2], xy[i, 0], xy[i, 1]):
                counts[w] += 1
    return counts
