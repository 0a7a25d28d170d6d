"""Where an available robot may wait (``waiting="points"``, docs/MODEL.md section 3.4): the
map's waiting points, and the way there.

Waiting point 0 is the robot's home; the others are the map's ``waiting_points``, or, where a
map gives none, :data:`DERIVED_POINTS` points chosen greedily so that, with the home, the sensor
sees as much of the walkable space as it can. Each point is moved to its nearest walkable cell
centre (the robot's space, as the home is) and faces what it sees.
"""

from __future__ import annotations

from functools import lru_cache

import numba as nb
import numpy as np

from guide_env.config import Config
from guide_env.driving import Routes, drive, home_pose, walkable_point
from guide_env.geometry import Geometry
from guide_env.geometry.raycast import line_of_sight
from guide_env.maps.model import MapSpec

DERIVED_POINTS = 4  # [-] waiting points besides the home where a map declares none
_CANDIDATES = 400  # [-] cell centres at most tried as a derived point
_TARGETS = 2000  # [-] cell centres at most whose sight the derivation counts


def waiting_poses(spec: MapSpec, geometry: Geometry, config: Config) -> np.ndarray:
    """(W, 3) the poses (x, y, heading) of ``spec``'s waiting points, the home first."""
    home = home_pose(geometry, spec.robot_home)
    key = (spec.waiting_points, config.sensor_range, config.sensor_fov)
    return _poses(geometry, tuple(home), *key).copy()


@lru_cache(maxsize=16)
def _poses(
    geometry: Geometry,
    home: tuple[float, float, float],
    declared: tuple[tuple[float, float], ...],
    sensor_range: float,
    sensor_fov: float,
) -> np.ndarray:
    cells = geometry.centres
    targets = cells[:: -(-len(cells) // _TARGETS)]
    cos_half = np.cos(sensor_fov / 2.0)
    sight = (targets, geometry.walls, sensor_range, cos_half)
    at_home = np.array(home)[None]
    if declared:
        points = np.array([walkable_point(geometry, p) for p in declared])
    else:
        candidates = cells[:: -(-len(cells) // _CANDIDATES)]
        sees, _ = _sight(candidates, *sight)
        home_sees = _sight(at_home[:, :2], *sight, at_home[:, 2])[0][0]
        points = candidates[_greedy_cover(sees, home_sees, DERIVED_POINTS)]
    _, headings = _sight(points, *sight)
    poses = np.column_stack([points, headings]) if len(points) else np.zeros((0, 3))
    out = np.vstack([at_home, poses])
    out.flags.writeable = False
    return out


def _sight(
    points: np.ndarray,
    targets: np.ndarray,
    walls: np.ndarray,
    sensor_range: float,
    cos_half: float,
    headings: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Which ``targets`` a sensor at each of ``points`` sees facing ``headings`` (by default:
    the mean direction to what is in its range and sight), and those headings."""
    if not len(points):
        return np.zeros((0, len(targets)), dtype=bool), np.zeros(0)
    visible = line_of_sight(points, targets, walls, sensor_range)
    d = targets[None, :, :] - points[:, None, :]
    if headings is None:
        mean = np.where(visible[..., None], d, 0.0).sum(axis=1)
        headings = np.arctan2(mean[:, 1], mean[:, 0])
    axis = np.column_stack([np.cos(headings), np.sin(headings)])
    norm = np.hypot(d[..., 0], d[..., 1])
    ahead = np.einsum("ptk,pk->pt", d, axis) >= cos_half * norm
    return visible & ahead, headings


def _greedy_cover(sees: np.ndarray, covered: np.ndarray, n: int) -> list[int]:
    """``n`` rows of ``sees`` (all if fewer), each the one that sees most of what is not yet
    ``covered``, then most in all (ties: the first): always as many, so that every map of a
    family has as many waiting points."""
    covered = covered.copy()
    chosen: list[int] = []
    total = sees.sum(axis=1)
    for _ in range(min(n, len(sees))):
        score = (sees & ~covered).sum(axis=1) * (len(covered) + 1) + total
        score[chosen] = -1
        best = int(np.argmax(score))
        chosen.append(best)
        covered |= sees[best]
    return chosen


@nb.njit(cache=True)
def route_poses(
    R: Routes, start: np.ndarray, goal: np.ndarray, step: float, max_steps: int
) -> np.ndarray:
    """The poses (x, y, heading) of a robot driving from ``start`` to the pose ``goal`` along
    the shortest path, ``step`` metres a step, for at most ``max_steps`` steps: its heading is
    the direction of its last move, and it turns to the goal's heading in one step on arrival.
    Row 0 is ``start``."""
    out = np.empty((max_steps + 1, 3))
    out[0] = start
    x, y, h = start[0], start[1], start[2]
    s = 0
    while s < max_steps:
        if np.hypot(goal[0] - x, goal[1] - y) <= 1e-9:
            if h != goal[2]:
                s += 1
                out[s, 0], out[s, 1], out[s, 2] = x, y, goal[2]
            break
        nx, ny, driven = drive(R, x, y, goal[0], goal[1], step)
        if driven <= 1e-12:  # no way there: it stays
            break
        h = np.arctan2(ny - y, nx - x)
        x, y = nx, ny
        s += 1
        out[s, 0], out[s, 1], out[s, 2] = x, y, h
    return out[: s + 1].copy()
