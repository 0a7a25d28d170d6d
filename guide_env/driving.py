"""The robot's body when it drives (``robot_motion="drive"``, docs/MODEL.md section 3.3): shortest
paths in the walkable space, and the pursuit of a walking visitor.

The robot drives in the visitors' walkable space (the free space eroded by their body margin):
straight where its goal is in sight, else to the first corner of the shortest path through the
corners of that space. An approach is a pure function of the target's future track, because the
target's walk and the tracker's noise are functions of their own random keys: the whole approach
is computed when the switch starts, and the crowd kernels only need the step at which the target
is reached (its stand begins), exactly as under the lump sum.
"""

from __future__ import annotations

import heapq
from functools import lru_cache
from typing import NamedTuple

import numba as nb
import numpy as np
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import dijkstra

from guide_env.config import Config
from guide_env.crowd.kernels import KernelParams, PedState, walk
from guide_env.geometry import Geometry
from guide_env.geometry.raycast import line_of_sight, segment_hits_walls
from guide_env.geometry.tables import KernelGeometry, row_at
from guide_env.perception.belief import cell_row
from guide_env.perception.sight import in_sight, sensor_params
from guide_env.perception.state import PerceptionState
from guide_env.perception.tracking import tracked_position

_AT = 1e-9  # [m] a corner this close is reached


class Routes(NamedTuple):
    """The robot's shortest-path tables of one map."""

    corners: np.ndarray  # (V, 2) float64 reflex corners of the walkable space, nudged inside
    corner_dist: np.ndarray  # (V, V) float64 [m] shortest path between corners (inf: none)
    corner_next: np.ndarray  # (V, V) int32 the corner after u on the way from u to v (-1: none)
    walls: np.ndarray  # (S, 4) float64 the walkable space's boundary: the robot stays inside
    sight_walls: np.ndarray  # (S', 4) float64 the free space's walls: what blocks a line of sight


@lru_cache(maxsize=16)
def drive_routes(geometry: Geometry) -> Routes:
    """The robot's tables of ``geometry``'s map (kept for the maps used last)."""
    corners = np.ascontiguousarray(geometry.verts[: len(geometry.verts) - geometry.n_destinations])
    walls = geometry.walkable_walls
    n = len(corners)
    visible = line_of_sight(corners, corners, walls, np.inf)
    np.fill_diagonal(visible, False)
    ii, jj = np.nonzero(visible)
    lengths = np.hypot(*(corners[ii] - corners[jj]).T)
    graph = csr_matrix((lengths, (ii, jj)), shape=(n, n))
    dist, pred = dijkstra(graph, directed=False, return_predecessors=True)
    # the path from v to u ends ... -> pred[v, u] -> u: so pred[v, u] is u's next corner to v
    corner_next = np.where(pred.T >= 0, pred.T, -1).astype(np.int32)
    return Routes(corners, dist, corner_next, walls, geometry.walls)


@nb.njit(cache=True)
def next_waypoint(R: Routes, px: float, py: float, qx: float, qy: float) -> int:
    """Where the shortest path from p to q turns first: -1 if q is in sight (straight there),
    else the corner to drive to, -2 if no path is known."""
    if not segment_hits_walls(px, py, qx, qy, R.walls):
        return -1
    n = R.corners.shape[0]
    to_q = np.full(n, np.inf)
    for v in range(n):
        if not segment_hits_walls(R.corners[v, 0], R.corners[v, 1], qx, qy, R.walls):
            to_q[v] = np.hypot(R.corners[v, 0] - qx, R.corners[v, 1] - qy)
    best, first, last = np.inf, -2, -2
    for u in range(n):
        if segment_hits_walls(px, py, R.corners[u, 0], R.corners[u, 1], R.walls):
            continue
        a = np.hypot(R.corners[u, 0] - px, R.corners[u, 1] - py)
        for v in range(n):
            d = a + R.corner_dist[u, v] + to_q[v] if u != v else a + to_q[v]
            if d < best:
                best, first, last = d, u, v
    if first >= 0 and first != last:
        at = np.hypot(R.corners[first, 0] - px, R.corners[first, 1] - py) < _AT
        if at:  # standing on the path's first corner: its next one
            return R.corner_next[first, last]
    return first


@nb.njit(cache=True)
def drive(
    R: Routes, x: float, y: float, qx: float, qy: float, budget: float
) -> tuple[float, float, float]:
    """Drive at most ``budget`` metres from (x, y) along the shortest path towards (qx, qy):
    the position reached and the distance driven."""
    driven = 0.0
    for _ in range(R.corners.shape[0] + 2):  # a path visits each corner once at most
        left = budget - driven
        if left <= 0.0:
            break
        w = next_waypoint(R, x, y, qx, qy)
        if w == -2:
            break
        tx, ty = (qx, qy) if w == -1 else (R.corners[w, 0], R.corners[w, 1])
        d = np.hypot(tx - x, ty - y)
        if d <= left:
            x, y = tx, ty
            driven += d
            if w == -1:
                break
        else:
            x += (tx - x) / d * left
            y += (ty - y) / d * left
            driven = budget
    return x, y, driven


@nb.njit(cache=True)
def pursue(
    G: KernelGeometry,
    R: Routes,
    start: np.ndarray,
    walked: np.ndarray,
    track: np.ndarray,
    sensor: np.ndarray,
    prep: int,
    step: float,
    reach: float,
    out: np.ndarray,
) -> tuple[int, int]:
    """Drive from the pose ``start`` (x, y, heading) after ``prep`` steps of preparation
    towards a target at ``walked[s]`` after s steps, tracked at ``track[s]`` (NaN once it is
    gone; s = 0: now), ``step`` metres a step. Each step aims at the target's latest track seen
    (its cell centre: a walkable point; the last one seen while the ``sensor`` does not see it),
    until the robot sees it within ``reach`` and in sight. ``out[s]`` receives the robot's pose
    after s steps (its heading: the direction of its last move). Returns the contact step (-1:
    none) and the step the approach ended."""
    x, y, h = start[0], start[1], start[2]
    out[0, 0], out[0, 1], out[0, 2] = x, y, h
    gx, gy = x, y
    for s in range(1, track.shape[0]):
        if in_sight(R.sight_walls, sensor, x, y, h, walked[s - 1, 0], walked[s - 1, 1]):
            row = row_at(G, track[s - 1, 0], track[s - 1, 1])
            if row >= 0:  # a track just off the walkable cells keeps the last goal
                gx, gy = G.centres[row, 0], G.centres[row, 1]
        if s > prep:
            nx, ny, driven = drive(R, x, y, gx, gy, step)
            if driven > 1e-9 and (nx != x or ny != y):
                h = np.arctan2(ny - y, nx - x)
            x, y = nx, ny
        out[s, 0], out[s, 1], out[s, 2] = x, y, h
        qx, qy = track[s, 0], track[s, 1]
        if np.isnan(qx):
            return -1, s
        near = np.hypot(qx - x, qy - y) <= reach
        sighted = in_sight(R.sight_walls, sensor, x, y, h, walked[s, 0], walked[s, 1])
        if s >= max(prep, 1) and near and sighted:
            if not segment_hits_walls(x, y, qx, qy, R.sight_walls):
                return s, s
    return -1, track.shape[0] - 1


@nb.njit(cache=True)
def future_track(
    G: KernelGeometry,
    P: KernelParams,
    walker: PedState,
    t0: int,
    key: np.uint64,
    sigma: float,
    n_scans: int,
    now: np.ndarray,
    walked: np.ndarray,
    out: np.ndarray,
) -> None:
    """The walk of ``walker``'s one pedestrian from model step ``t0`` on if nobody stops it,
    into ``walked[s]`` (its position after s steps; NaN once gone), and its track as the
    robot's tracker would report it (its tracker ``key``) into ``out``: ``out[0]`` is the track
    ``now``. The walk is run on ``walker``, which it advances."""
    n = out.shape[0] - 1
    ahead = np.empty((1, n, 2))
    walked[0, 0], walked[0, 1] = walker.x[0], walker.y[0]
    walk(G, P, walker, np.int64(0), t0, np.int64(n), ahead)
    out[0, 0], out[0, 1] = now[0], now[1]
    for s in range(1, n + 1):
        x, y = ahead[0, s - 1, 0], ahead[0, s - 1, 1]
        walked[s, 0], walked[s, 1] = x, y
        if np.isnan(x):
            out[s, 0] = out[s, 1] = np.nan
        else:
            out[s, 0], out[s, 1] = tracked_position(key, t0 + s, x, y, sigma, n_scans)


@nb.njit(cache=True)
def distance_field(G: KernelGeometry, x: float, y: float) -> np.ndarray:
    """[m] the driving distance from (x, y) to every walkable cell centre: straight to those in
    sight, then over the grid's 8 neighbours (corners are not cut) from those; a planner's
    estimate, exact in sight and a few percent long beyond. Unreachable cells are inf."""
    n = G.centres.shape[0]
    dist = np.full(n, np.inf)
    heap = [(0.0, np.int64(0))]
    heap.pop()
    for r in range(n):
        cx, cy = G.centres[r, 0], G.centres[r, 1]
        if not segment_hits_walls(x, y, cx, cy, G.walls):
            dist[r] = np.hypot(cx - x, cy - y)
            heap.append((dist[r], np.int64(r)))
    heapq.heapify(heap)
    h = G.cell_size
    while heap:
        d, r = heapq.heappop(heap)
        if d > dist[r]:
            continue
        i = int(np.floor((G.centres[r, 0] - G.origin_x) / h))
        j = int(np.floor((G.centres[r, 1] - G.origin_y) / h))
        for di in range(-1, 2):
            for dj in range(-1, 2):
                if di == 0 and dj == 0:
                    continue
                nb_row = cell_row(G, i + di, j + dj)
                cut = di and dj and (cell_row(G, i + di, j) < 0 or cell_row(G, i, j + dj) < 0)
                if nb_row < 0 or cut:  # a diagonal may not cut a corner
                    continue
                nd = d + (h * 1.4142135623730951 if di and dj else h)
                if nd < dist[nb_row]:
                    dist[nb_row] = nd
                    heapq.heappush(heap, (nd, np.int64(nb_row)))
    return dist


def walkable_point(geometry: Geometry, point: tuple[float, float]) -> np.ndarray:
    """[m] the walkable cell centre nearest ``point``: where the robot stands for it (its space
    is the walkable one)."""
    x, y = point
    row = int(np.argmin(np.hypot(geometry.centres[:, 0] - x, geometry.centres[:, 1] - y)))
    return geometry.centres[row].copy()


def home_position(geometry: Geometry, home: tuple[float, float] | None) -> np.ndarray:
    """[m] where a driving robot starts: the map's robot home (else its first entrance's entry
    point), at its :func:`walkable_point`."""
    return walkable_point(geometry, geometry.entry_xy[0] if home is None else home)


def home_pose(geometry: Geometry, home: tuple[float, float] | None) -> np.ndarray:
    """A driving robot's pose at the start: at :func:`home_position`, facing the middle of the
    walkable space (the mean of its cell centres) so that its sensor looks into the building."""
    x, y = home_position(geometry, home)
    cx, cy = geometry.centres.mean(axis=0)
    heading = np.arctan2(cy - y, cx - x) if np.hypot(cx - x, cy - y) > 1e-9 else 0.0
    return np.array([x, y, heading])


def plan_approach(
    G: KernelGeometry,
    P: KernelParams,
    R: Routes,
    config: Config,
    crowd: PedState,
    tracks: PerceptionState,
    target: int,
    t0: int,
    start: np.ndarray,
    walker: PedState,
) -> tuple[np.ndarray, bool]:
    """A driving switch to ``target`` begun at model step ``t0`` from the pose ``start``: the
    robot's pose (x, y, heading) at each of its steps, and whether it reaches the target at the
    last one. The target's walk is run on ``walker`` (a one-row state, overwritten)."""
    for src, dst in zip(crowd, walker, strict=True):
        dst[0] = src[target]
    n = config.approach_steps
    walked, track = np.empty((n + 1, 2)), np.empty((n + 1, 2))
    now = tracks.window[target, -1]
    key, sigma, scans = tracks.keys[target], tracks.sigma, tracks.n_scans
    future_track(G, P, walker, t0, key, sigma, scans, now, walked, track)
    path = np.empty((n + 1, 3))
    sensor = sensor_params(config)
    args = (config.prep_steps, config.drive_step, config.reach, path)
    contact, end = pursue(G, R, np.asarray(start, dtype=np.float64), walked, track, sensor, *args)
    return path[: end + 1], contact >= 0
