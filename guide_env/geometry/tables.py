"""Per-map precomputed perception and route tables on a fine grid.

The pedestrian model perceives from its grid cell's centre: the isovist radii per heading sector,
whether each destination is labellable, and the first corner of the shortest path to it. Pedestrians
only stand in *walkable* cells (centre at least ``body_margin`` from every wall, in the part of the
map reachable from the entrances), so a cell centre is always on the pedestrian's side of a wall.
"""

from __future__ import annotations

import hashlib
import json
import math
from dataclasses import dataclass, fields
from typing import NamedTuple, get_type_hints

import numpy as np
import shapely

from guide_env.config import Config
from guide_env.geometry.raycast import clearance_many, line_of_sight, visibility_table
from guide_env.geometry.visgraph import (
    reflex_vertices,
    route_table,
    shortest_path_graph,
    walkable_polygon,
    walls_of,
)
from guide_env.jit import hot
from guide_env.maps.model import MapSpec, entry_point

GEOMETRY_VERSION = 3  # bump when the tables' meaning changes: stale caches are then rebuilt


@dataclass(frozen=True, eq=False)
class Geometry:
    """Flat arrays the compiled kernels read. Rows index walkable cells; ``row_of_cell`` maps the
    full ``ny * nx`` grid (row-major, y then x) to rows, ``-1`` where a cell is not walkable."""

    origin: np.ndarray  # (2,) [m] lower-left corner of the grid
    cell_size: float  # [m]
    rmax: float  # [m] longer than any line of sight in the map
    nx: int
    ny: int
    row_of_cell: np.ndarray  # (ny*nx,) int32
    centres: np.ndarray  # (n, 2) float64 [m]
    vis: np.ndarray  # (n, D) float64 [m] free distance from the centre along each direction
    vis_exact: np.ndarray  # (n, D) bool: the distance varies across the cell; cast it exactly
    clearance: np.ndarray  # (n,) float32 [m] distance from the centre to the nearest wall
    dir_cos: np.ndarray  # (D,) float64
    dir_sin: np.ndarray  # (D,) float64
    label: np.ndarray  # (G, n) bool: destination within label radius and in line of sight
    verts: np.ndarray  # (V, 2) float64 route graph: corner nodes, then the G destinations
    vert_dist: np.ndarray  # (G, V) float64 [m] geodesic distance from a vertex to destination g
    vert_next: np.ndarray  # (G, V) int32 next vertex towards g (-1 at g)
    cell_wp: np.ndarray  # (G, n) int32 first vertex of the shortest path from the cell centre
    cell_dist: np.ndarray  # (G, n) float32 [m] geodesic distance from the cell centre
    dest_xy: np.ndarray  # (G, 2) float64
    dest_weight: np.ndarray  # (G,) float64, sums to 1
    entry_xy: np.ndarray  # (E, 2) float64 where entering pedestrians are placed
    entry_sector: np.ndarray  # (E,) int32 their initial heading sector
    walls: np.ndarray  # (S, 4) float64 wall segments of the free space
    walkable_walls: np.ndarray  # (S', 4) float64 boundary of the walkable polygon
    key: str = ""

    @property
    def origin_x(self) -> float:
        return float(self.origin[0])

    @property
    def origin_y(self) -> float:
        return float(self.origin[1])

    @property
    def n_destinations(self) -> int:
        return int(self.dest_xy.shape[0])

    def row_at(self, x: float, y: float) -> int:
        """Walkable row of the cell containing (x, y), or -1 (also for a position that is not
        finite)."""
        if not (math.isfinite(x) and math.isfinite(y)):
            return -1
        cell = grid_cell(x, y, self.origin_x, self.origin_y, self.cell_size, self.nx, self.ny)
        return -1 if cell < 0 else int(self.row_of_cell[cell])

    def geodesic(self, x: float, y: float, g: int) -> float:
        """[m] shortest walking distance from (x, y) in a walkable cell to destination g."""
        row = self.row_at(x, y)
        if row < 0:
            raise ValueError(f"({x:.3f}, {y:.3f}) is not in a walkable cell")
        return float(via_waypoint(self.cell_wp, self.verts, self.vert_dist, row, x, y, g))

    def arrays(self) -> dict[str, np.ndarray]:
        return {
            f.name: getattr(self, f.name)
            for f in fields(self)
            if isinstance(getattr(self, f.name), np.ndarray)
        }


def direction_table(n_directions: int) -> tuple[np.ndarray, np.ndarray]:
    """Unit vectors of the heading sectors' centre lines, half a sector off the axes: rays then
    never run exactly along a wall or through a corner laid out on a round-number grid, where
    a touch would be decided by rounding."""
    theta = 2.0 * np.pi * (np.arange(n_directions) + 0.5) / n_directions
    return np.cos(theta), np.sin(theta)


def heading_sector(heading: float, n_directions: int) -> int:
    """The heading sector containing an angle in radians."""
    return math.floor(heading / (2 * math.pi) * n_directions) % n_directions


def _varies_across_cell(
    cells: np.ndarray,
    nx: int,
    x0: float,
    y0: float,
    h: float,
    vis: np.ndarray,
    dir_cos: np.ndarray,
    dir_sin: np.ndarray,
    walls: np.ndarray,
    rmax: float,
    tol: float,
) -> np.ndarray:
    """Where the free distance from the cell's corners and centre spans more than ``tol``.

    Free distance is linear across a cell unless a wall corner lies in the band of rays the cell
    casts, and then the corners' rays fall on both sides of it; so spanning the corners and the
    centre bounds the table's error everywhere else.
    """
    ci = cells % nx
    cj = cells // nx
    corners = np.stack([np.stack([ci + di, cj + dj], axis=1) for di in (0, 1) for dj in (0, 1)])
    flat = corners[..., 1] * (nx + 1) + corners[..., 0]  # (4, n) node ids on the corner grid
    nodes, inverse = np.unique(flat, return_inverse=True)
    pts = np.stack([x0 + (nodes % (nx + 1)) * h, y0 + (nodes // (nx + 1)) * h], axis=1)
    node_vis = visibility_table(pts, dir_cos, dir_sin, walls, rmax)
    at_corners = node_vis[inverse.reshape(flat.shape)]  # (4, n, D)
    hi = np.maximum(at_corners.max(axis=0), vis)
    lo = np.minimum(at_corners.min(axis=0), vis)
    return hi - lo > tol


def geometry_key(spec: MapSpec, config: Config) -> str:
    """Identifies the tables: the map's content, the discretisation and the tables' version."""
    blob = json.dumps(
        {"map": spec.content_hash(), "config": config.geometry_key(), "version": GEOMETRY_VERSION},
        sort_keys=True,
    ).encode()
    return hashlib.sha256(blob).hexdigest()[:24]


def build_geometry(spec: MapSpec, config: Config) -> Geometry:
    """Compute every table for a map (seconds for a building floor; see geometry.cache)."""
    h = config.cell_size
    x0, y0, x1, y1 = spec.free_space.bounds
    nx = math.ceil((x1 - x0) / h)
    ny = math.ceil((y1 - y0) / h)
    walls = walls_of(spec.free_space)
    entries = np.array([entry_point(e, config.entry_inset) for e in spec.entrances])
    walkable = walkable_polygon(spec.free_space, config.body_margin, tuple(entries[0]))

    # Walkable cells: centre clear of walls by the margin and inside the reachable walkable part.
    ii, jj = np.meshgrid(np.arange(nx), np.arange(ny))
    cx = x0 + (ii.ravel() + 0.5) * h
    cy = y0 + (jj.ravel() + 0.5) * h
    inside = shapely.contains_xy(walkable, cx, cy)
    cand = np.flatnonzero(inside)
    pts = np.stack([cx[cand], cy[cand]], axis=1)
    clear = clearance_many(pts, walls)
    keep = clear >= config.body_margin
    cells = cand[keep]
    centres = np.ascontiguousarray(pts[keep])
    row_of_cell = np.full(nx * ny, -1, dtype=np.int32)
    row_of_cell[cells] = np.arange(cells.size, dtype=np.int32)

    dir_cos, dir_sin = direction_table(config.n_directions)
    rmax = float(math.hypot(x1 - x0, y1 - y0) + 1.0)
    vis = visibility_table(centres, dir_cos, dir_sin, walls, rmax)
    vis_exact = _varies_across_cell(
        cells, nx, x0, y0, h, vis, dir_cos, dir_sin, walls, rmax, config.isovist_tolerance
    )

    dest_xy = np.array([d.position for d in spec.destinations], dtype=np.float64)
    weights = np.array([d.weight for d in spec.destinations], dtype=np.float64)
    label = line_of_sight(centres, dest_xy, walls, config.label_radius).T.copy()

    walk_walls = walls_of(walkable)
    verts = np.vstack([reflex_vertices(walkable), dest_xy])
    targets = np.arange(verts.shape[0] - dest_xy.shape[0], verts.shape[0])
    vert_dist, vert_next = shortest_path_graph(verts, walk_walls, targets)
    visible = line_of_sight(centres, verts, walk_walls, np.inf)
    cell_wp, cell_dist = route_table(centres, verts, visible, vert_dist)

    return Geometry(
        origin=np.array([x0, y0]),
        cell_size=h,
        rmax=rmax,
        nx=nx,
        ny=ny,
        row_of_cell=row_of_cell,
        centres=centres,
        vis=vis,
        vis_exact=vis_exact,
        clearance=clear[keep].astype(np.float32),
        dir_cos=dir_cos,
        dir_sin=dir_sin,
        label=label,
        verts=verts,
        vert_dist=vert_dist,
        vert_next=vert_next,
        cell_wp=cell_wp,
        cell_dist=cell_dist,
        dest_xy=dest_xy,
        dest_weight=weights / weights.sum(),
        entry_xy=entries,
        entry_sector=np.array(
            [heading_sector(e.heading, config.n_directions) for e in spec.entrances], dtype=np.int32
        ),
        walls=walls,
        walkable_walls=walk_walls,
        key=geometry_key(spec, config),
    )


class KernelGeometry(NamedTuple):
    """The tables as the compiled kernels read them (crowd steps and belief updates): each field
    is the :class:`Geometry` attribute of the same name (see :func:`kernel_geometry`)."""

    origin_x: float
    origin_y: float
    cell_size: float
    nx: int
    ny: int
    row_of_cell: np.ndarray
    centres: np.ndarray
    vis: np.ndarray
    vis_exact: np.ndarray
    walls: np.ndarray
    rmax: float
    dir_cos: np.ndarray
    dir_sin: np.ndarray
    label: np.ndarray
    verts: np.ndarray
    vert_next: np.ndarray
    cell_wp: np.ndarray
    dest_xy: np.ndarray
    vert_dist: np.ndarray
    entry_xy: np.ndarray
    entry_sector: np.ndarray


_KERNEL_FIELDS = tuple(get_type_hints(KernelGeometry).items())


def kernel_geometry(g: Geometry) -> KernelGeometry:
    """The one conversion of a :class:`Geometry` for the kernels: every field of
    :class:`KernelGeometry` read off ``g`` by name, scalars as Python floats and ints so numba
    types them alike however they were stored."""
    return KernelGeometry(
        *(
            kind(getattr(g, name)) if kind in (float, int) else getattr(g, name)
            for name, kind in _KERNEL_FIELDS
        )
    )


@hot
def grid_cell(
    x: float, y: float, origin_x: float, origin_y: float, cell_size: float, nx: int, ny: int
) -> int:
    """Index in the row-major ``ny * nx`` grid of the cell containing (x, y), or -1 outside it:
    the one cell lookup, for the kernels (:func:`row_at`) and :meth:`Geometry.row_at` alike."""
    i = int(np.floor((x - origin_x) / cell_size))
    j = int(np.floor((y - origin_y) / cell_size))
    if i < 0 or j < 0 or i >= nx or j >= ny:
        return -1
    return j * nx + i


@hot
def row_at(G: KernelGeometry, x: float, y: float) -> int:
    """Walkable row of the cell containing (x, y), or -1."""
    cell = grid_cell(x, y, G.origin_x, G.origin_y, G.cell_size, G.nx, G.ny)
    return -1 if cell < 0 else G.row_of_cell[cell]


@hot
def via_waypoint(
    cell_wp: np.ndarray,
    verts: np.ndarray,
    vert_dist: np.ndarray,
    row: int,
    x: float,
    y: float,
    g: int,
) -> float:
    """[m] the geodesic from (x, y) in cell ``row`` to destination g: straight to the cell's
    first waypoint on the shortest path, then along the route graph. The one formula, for the
    kernels and :meth:`Geometry.geodesic` alike."""
    w = cell_wp[g, row]
    return np.hypot(x - verts[w, 0], y - verts[w, 1]) + vert_dist[g, w]


@hot
def labels(G: KernelGeometry, row: int, hx: float, hy: float, g: int, cos_half_fov: float) -> bool:
    """The labelling rule (docs/MODEL.md section 2.3, step 1): destination g is within the label
    radius and in sight of cell ``row``, and within the field of view around the unit heading
    (hx, hy)."""
    if not G.label[g, row]:
        return False
    dx = G.dest_xy[g, 0] - G.centres[row, 0]
    dy = G.dest_xy[g, 1] - G.centres[row, 1]
    d = np.hypot(dx, dy)
    if d < 1e-9:
        return True
    return dx * hx + dy * hy >= cos_half_fov * d
