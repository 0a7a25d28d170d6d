"""Frames of the world as RGB arrays, drawn with numpy alone (fast enough to record every step).

Free space is light, walls dark; destinations are squares; each tracked pedestrian is a disc
coloured by the robot's belief that it is uncertain (blue: goal-directed, red: lost), green once
served; the robot's target gets a ring. :class:`Display` is what the environments' ``render()``
does with them: return them, or show them in a live window.
"""

from __future__ import annotations

import numpy as np
import shapely

from guide_env.view import RobotView
from guide_env.viz.window import Window
from guide_env.world import GuidanceWorld

FREE = np.array([245, 242, 234], dtype=np.uint8)
WALL = np.array([70, 70, 70], dtype=np.uint8)
DEST = np.array([200, 90, 40], dtype=np.uint8)
SERVED = np.array([40, 160, 70], dtype=np.uint8)
TARGET = np.array([20, 20, 20], dtype=np.uint8)


class Renderer:
    def __init__(self, world: GuidanceWorld, pixels_per_metre: float = 10.0) -> None:
        g = world.geometry
        self.scale = pixels_per_metre
        self.origin = np.asarray(g.origin, dtype=float)
        width = int(np.ceil(g.nx * g.cell_size * self.scale))
        height = int(np.ceil(g.ny * g.cell_size * self.scale))
        xs = self.origin[0] + (np.arange(width) + 0.5) / self.scale
        ys = self.origin[1] + (np.arange(height)[::-1] + 0.5) / self.scale  # row 0 at the top
        gx, gy = np.meshgrid(xs, ys)
        self.background = np.empty((height, width, 3), dtype=np.uint8)
        inside = shapely.contains_xy(world.spec.free_space, gx.ravel(), gy.ravel())
        inside = inside.reshape(gx.shape)
        self.background[:] = WALL
        self.background[inside] = FREE
        for d in g.dest_xy:
            self._stamp(self.background, d, 0.5, DEST, square=True)

    def _pixel(self, xy: np.ndarray) -> tuple[int, int]:
        col = int((xy[0] - self.origin[0]) * self.scale)
        row = self.background.shape[0] - 1 - int((xy[1] - self.origin[1]) * self.scale)
        return row, col

    def _stamp(self, img: np.ndarray, xy, radius: float, colour, square=False, ring=False):
        r = max(1, round(radius * self.scale))
        row, col = self._pixel(np.asarray(xy))
        dy, dx = np.mgrid[-r : r + 1, -r : r + 1]
        dist = np.hypot(dx, dy)
        if square:
            keep = np.ones_like(dist, dtype=bool)
        elif ring:
            keep = (dist <= r) & (dist >= r - 1.5)
        else:
            keep = dist <= r
        rr, cc = row + dy[keep], col + dx[keep]
        ok = (rr >= 0) & (rr < img.shape[0]) & (cc >= 0) & (cc < img.shape[1])
        img[rr[ok], cc[ok]] = colour

    def frame(self, view: RobotView, world: GuidanceWorld) -> np.ndarray:
        img = self.background.copy()
        peds = view.pedestrians
        for i in range(len(peds)):
            if peds.served[i]:
                colour = SERVED
            else:
                u = float(peds.p_uncertain[i])
                colour = np.array([int(40 + 200 * u), 60, int(40 + 200 * (1 - u))], dtype=np.uint8)
            self._stamp(img, peds.position[i], 0.35, colour)
            if peds.ids[i] == view.target:
                self._stamp(img, peds.position[i], 0.8, TARGET, ring=True)
        return img


class Display:
    """What an env's ``render()`` does in ``mode``: return a frame (``rgb_array``), or show it
    in a live window (``human``, :class:`~guide_env.viz.window.Window`) at ``fps`` frames per
    second. It follows the env to another world (a generated building's) by drawing that map."""

    def __init__(self, mode: str, fps: float) -> None:
        self.mode, self.fps = mode, fps
        self._renderer: Renderer | None = None
        self._world: GuidanceWorld | None = None
        self.window: Window | None = None

    def __call__(self, world: GuidanceWorld) -> np.ndarray | None:
        if self._world is not world:
            self._renderer, self._world = Renderer(world), world
        view = world.view(0)
        frame = self._renderer.frame(view, world)
        if self.mode == "rgb_array":
            return frame
        if self.window is None:
            self.window = Window(self.fps)
        self.window.show(frame, view, float(world.saved.sum()))
        return None

    def close(self) -> None:
        if self.window is not None:
            self.window.close()
            self.window = None
