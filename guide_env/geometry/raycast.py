"""Exact 2-D ray and segment queries against wall segments, compiled; used to build the tables.

Walls are an ``(n, 4)`` float64 array of segments ``x0, y0, x1, y1``.
"""

from __future__ import annotations

import numba as nb
import numpy as np

from guide_env.jit import hot

_EPS = 1e-12


@hot
def ray_distance(
    ox: float, oy: float, dx: float, dy: float, walls: np.ndarray, rmax: float
) -> float:
    """Distance along the unit ray (o, d) to the first wall, or ``rmax`` if none is nearer."""
    best = rmax
    for s in range(walls.shape[0]):
        ax = walls[s, 0]
        ay = walls[s, 1]
        ex = walls[s, 2] - ax
        ey = walls[s, 3] - ay
        denom = dx * ey - dy * ex
        if abs(denom) < _EPS:
            continue  # parallel: a grazing wall does not stop the ray
        wx = ax - ox
        wy = ay - oy
        t = (wx * ey - wy * ex) / denom
        u = (wx * dy - wy * dx) / denom
        if t >= 0.0 and 0.0 <= u <= 1.0 and t < best:
            best = t
    return best


@nb.njit(cache=True)
def segment_hits_walls(ax: float, ay: float, bx: float, by: float, walls: np.ndarray) -> bool:
    """Whether the closed segment a-b touches or crosses any wall (collinear overlap included)."""
    dx = bx - ax
    dy = by - ay
    for s in range(walls.shape[0]):
        cx = walls[s, 0]
        cy = walls[s, 1]
        ex = walls[s, 2] - cx
        ey = walls[s, 3] - cy
        denom = dx * ey - dy * ex
        wx = cx - ax
        wy = cy - ay
        if abs(denom) < _EPS:
            if abs(wx * dy - wy * dx) > _EPS * (abs(dx) + abs(dy) + 1.0):
                continue  # parallel, apart
            # collinear: overlap of the projections onto a-b
            ll = dx * dx + dy * dy
            if ll < _EPS:
                continue
            t0 = (wx * dx + wy * dy) / ll
            t1 = ((walls[s, 2] - ax) * dx + (walls[s, 3] - ay) * dy) / ll
            if max(t0, t1) >= 0.0 and min(t0, t1) <= 1.0:
                return True
            continue
        t = (wx * ey - wy * ex) / denom
        u = (wx * dy - wy * dx) / denom
        if -1e-12 <= t <= 1.0 + 1e-12 and -1e-12 <= u <= 1.0 + 1e-12:
            return True
    return False


@nb.njit(cache=True)
def point_clearance(px: float, py: float, walls: np.ndarray) -> float:
    """Distance from a point to the nearest wall."""
    best = np.inf
    for s in range(walls.shape[0]):
        ax = walls[s, 0]
        ay = walls[s, 1]
        ex = walls[s, 2] - ax
        ey = walls[s, 3] - ay
        ll = ex * ex + ey * ey
        t = 0.0 if ll < _EPS else ((px - ax) * ex + (py - ay) * ey) / ll
        t = min(1.0, max(0.0, t))
        qx = ax + t * ex - px
        qy = ay + t * ey - py
        d = qx * qx + qy * qy
        if d < best:
            best = d
    return np.sqrt(best)


@nb.njit(cache=True, parallel=True)
def clearance_many(points: np.ndarray, walls: np.ndarray) -> np.ndarray:
    out = np.empty(points.shape[0])
    for i in nb.prange(points.shape[0]):
        out[i] = point_clearance(points[i, 0], points[i, 1], walls)
    return out


@nb.njit(cache=True, parallel=True)
def visibility_table(
    points: np.ndarray, dir_cos: np.ndarray, dir_sin: np.ndarray, walls: np.ndarray, rmax: float
) -> np.ndarray:
    """Free distance from each point along each direction: the isovist radii."""
    n = points.shape[0]
    m = dir_cos.shape[0]
    out = np.empty((n, m))
    for i in nb.prange(n):
        for k in range(m):
            out[i, k] = ray_distance(
                points[i, 0], points[i, 1], dir_cos[k], dir_sin[k], walls, rmax
            )
    return out


@nb.njit(cache=True, parallel=True)
def line_of_sight(
    points: np.ndarray, targets: np.ndarray, walls: np.ndarray, max_range: float
) -> np.ndarray:
    """``out[i, j]``: target j is within ``max_range`` of point i with a clear segment between."""
    n = points.shape[0]
    m = targets.shape[0]
    out = np.zeros((n, m), dtype=np.bool_)
    for i in nb.prange(n):
        px = points[i, 0]
        py = points[i, 1]
        for j in range(m):
            dx = targets[j, 0] - px
            dy = targets[j, 1] - py
            if dx * dx + dy * dy > max_range * max_range:
                continue
            out[i, j] = not segment_hits_walls(px, py, targets[j, 0], targets[j, 1], walls)
    return out
