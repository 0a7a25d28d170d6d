"""Exact shortest paths in the walkable space: a visibility graph over its reflex vertices.

Pedestrians keep ``body_margin`` from walls, so paths are planned in the free space eroded by a
little less than that margin (the slack keeps every walkable cell centre strictly inside).
"""

from __future__ import annotations

import numba as nb
import numpy as np
import shapely
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import dijkstra
from shapely.geometry import Point, Polygon
from shapely.geometry.polygon import orient

from guide_env.geometry.raycast import line_of_sight

_ERODE_SLACK = 0.02  # [m] walkable polygon is eroded this much less than the body margin
_NODE_INSET = 1e-4  # [m] graph nodes sit this far inside their corner, off the walls


def walls_of(polygon: Polygon) -> np.ndarray:
    """Boundary edges of a polygon (exterior and holes) as an ``(n, 4)`` segment array."""
    segments = []
    for ring in [polygon.exterior, *polygon.interiors]:
        c = np.asarray(ring.coords, dtype=np.float64)
        segments.append(np.hstack([c[:-1], c[1:]]))
    return np.vstack(segments)


def walkable_polygon(free_space: Polygon, margin: float, anchor: tuple[float, float]) -> Polygon:
    """The connected part, containing ``anchor``, of the free space eroded by the body margin.

    Round joins approximated by chords make the result slightly larger than the exact erosion,
    so it contains every point with clearance >= ``margin - slack``.
    """
    eroded = free_space.buffer(-(margin - _ERODE_SLACK), quad_segs=2)
    parts = list(getattr(eroded, "geoms", [eroded]))
    point = Point(anchor)
    best = min(parts, key=lambda p: p.distance(point))
    return orient(shapely.normalize(best), 1.0)


def reflex_vertices(polygon: Polygon) -> np.ndarray:
    """Vertices where the walkable space is concave, nudged inward: where shortest paths bend."""
    nodes = []
    for ring in [polygon.exterior, *polygon.interiors]:
        c = np.asarray(ring.coords, dtype=np.float64)[:-1]
        prev = np.roll(c, 1, axis=0)
        nxt = np.roll(c, -1, axis=0)
        e_in = c - prev
        e_out = nxt - c
        cross = e_in[:, 0] * e_out[:, 1] - e_in[:, 1] * e_out[:, 0]
        # The free side is on the left of every ring after orient(); a right turn is reflex.
        n_in = np.stack([-e_in[:, 1], e_in[:, 0]], axis=1)
        n_out = np.stack([-e_out[:, 1], e_out[:, 0]], axis=1)
        n_in /= np.linalg.norm(n_in, axis=1, keepdims=True)
        n_out /= np.linalg.norm(n_out, axis=1, keepdims=True)
        bis = n_in + n_out
        bis /= np.linalg.norm(bis, axis=1, keepdims=True)
        reflex = cross < -1e-12
        nodes.append(c[reflex] + _NODE_INSET * bis[reflex])
    return np.vstack(nodes) if nodes else np.zeros((0, 2))


def shortest_path_graph(
    verts: np.ndarray, walls: np.ndarray, targets: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Geodesic distance from every vertex to each target vertex, and the next vertex on the way.

    Paths towards one target never pass through another target. Returns ``dist[g, v]`` (inf where
    unreachable) and ``succ[g, v]`` (``-1`` at the target itself or where unreachable).
    """
    n = verts.shape[0]
    visible = line_of_sight(verts, verts, walls, np.inf)
    np.fill_diagonal(visible, False)
    dist = np.full((len(targets), n), np.inf)
    succ = np.full((len(targets), n), -1, dtype=np.int32)
    for g, target in enumerate(targets):
        allowed = np.ones(n, dtype=bool)
        allowed[targets] = False
        allowed[target] = True
        ii, jj = np.nonzero(visible & allowed[:, None] & allowed[None, :])
        lengths = np.hypot(*(verts[ii] - verts[jj]).T)
        graph = csr_matrix((lengths, (ii, jj)), shape=(n, n))
        d, pred = dijkstra(graph, directed=False, indices=target, return_predecessors=True)
        dist[g] = np.where(allowed, d, np.inf)
        succ[g] = np.where(allowed & (pred >= 0), pred, -1)
    return dist, succ


@nb.njit(cache=True, parallel=True)
def route_table(
    points: np.ndarray, verts: np.ndarray, visible: np.ndarray, vert_dist: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """For each point and target: the first vertex of its shortest path and the path length."""
    n_targets = vert_dist.shape[0]
    n = points.shape[0]
    wp = np.full((n_targets, n), -1, dtype=np.int32)
    dist = np.full((n_targets, n), np.inf, dtype=np.float32)
    for i in nb.prange(n):
        for g in range(n_targets):
            best = np.inf
            arg = -1
            for v in range(verts.shape[0]):
                if visible[i, v]:
                    d = np.hypot(points[i, 0] - verts[v, 0], points[i, 1] - verts[v, 1])
                    d += vert_dist[g, v]
                    if d < best:
                        best = d
                        arg = v
            wp[g, i] = arg
            dist[g, i] = best
    return wp, dist
