"""The robots' bodies in one world (docs/MODEL.md sections 3.3 and 3.4): where they start, the
ways they drive, the waiting points they may be sent to and the poses their sensor looks from."""

from __future__ import annotations

import numpy as np

from guide_env.config import Config
from guide_env.crowd.kernels import KernelParams, PedState
from guide_env.driving import drive_routes, home_pose, plan_approach
from guide_env.geometry import Geometry
from guide_env.geometry.tables import KernelGeometry
from guide_env.maps.model import MapSpec
from guide_env.perception.sight import sensor_params
from guide_env.perception.state import PerceptionState
from guide_env.robot import Robot
from guide_env.waiting import route_poses, waiting_poses


class Bodies:
    """The robots' bodies in one world: where they start, their shortest paths, their waiting
    points and the poses their sensor looks from (``poses[r, step]``, filled for each run before
    it runs)."""

    def __init__(
        self, spec: MapSpec, geometry: Geometry, config: Config, n_robots: int, last_step: int
    ) -> None:
        self.config = config
        self.sensor = sensor_params(config)
        self.poses = np.zeros((n_robots, last_step + 2, 3))  # (x, y, heading)
        # (W, 3) where a robot may be sent to wait, the home first (none: it waits in place)
        self.waiting = np.zeros((0, 3))
        if config.drives:
            self.routes = drive_routes(geometry)
            self.home = home_pose(geometry, spec.robot_home)
        if config.waiting == "points":
            self.waiting = waiting_poses(spec, geometry, config)

    @property
    def n_waits(self) -> int:
        """The waiting points a robot may be sent to (0: waiting is in place)."""
        return len(self.waiting)

    def robots(self) -> list[Robot]:
        """The world's robots at the start of an episode: at home if they drive."""
        cfg = self.config
        n = self.poses.shape[0]
        if not cfg.drives:
            return [Robot(cfg) for _ in range(n)]
        goal = 0 if self.n_waits else -1  # at home: waiting point 0
        pose = {"position": self.home[:2], "heading": float(self.home[2]), "goal": goal}
        return [Robot(cfg, **pose) for _ in range(n)]

    def approach(
        self,
        G: KernelGeometry,
        P: KernelParams,
        crowd: PedState,
        tracks: PerceptionState,
        robot: Robot,
        target: int,
        step: int,
        walker: PedState,
    ) -> tuple[np.ndarray | None, bool]:
        """``robot``'s approach to ``target`` from model step ``step`` (:func:`plan_approach`;
        None under the lump sum)."""
        if robot.position is None:
            return None, True
        pose = robot.poses(step, step + 1)[0]
        args = (G, P, self.routes, self.config, crowd, tracks, target, step, pose, walker)
        return plan_approach(*args)

    def send(self, robot: Robot, point: int, step: int) -> None:
        """Send the available ``robot`` to waiting point ``point`` from model step ``step``: its
        poses on the way, to the episode's last step at most."""
        pose = robot.poses(step, step + 1)[0]
        left = max(self.poses.shape[1] - 1 - step, 0)
        way = route_poses(self.routes, pose, self.waiting[point], self.config.drive_step, left)
        robot.move(step, way, point)

    def look(self, robots: list[Robot], t0: int, n_steps: int) -> None:
        """Every robot's pose after each of model steps ``t0 .. t0 + n_steps - 1``, where the
        sensor looks from (only a limited sensor needs them)."""
        if self.sensor[0]:
            for k, robot in enumerate(robots):
                self.poses[k, t0 + 1 : t0 + n_steps + 1] = robot.poses(t0 + 1, t0 + n_steps + 1)
