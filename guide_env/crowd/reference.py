"""The pedestrian model stated plainly: one pedestrian at a time, exact shapely geometry, no tables.

This is the readable definition of docs/MODEL.md section 2 and the test oracle of the compiled
kernels (``guide_env.crowd.kernels``): fed the same random draws, both produce the same
trajectories. It is also the naive baseline of the speed benchmark. Perception happens from the
centre of the pedestrian's grid cell (``cell_size``); pedestrians stand only in walkable cells
(centre at least ``body_margin`` from every wall, in the part of the map reachable from the
entrances).
"""

from __future__ import annotations

import heapq
import math
from dataclasses import dataclass

import numpy as np
from shapely.geometry import LineString, Point

from guide_env.config import Config
from guide_env.crowd.kernels import (
    ARRIVED,
    EXPLORE,
    GAVE_UP,
    PAUSE,
    ROUTE,
    SLOT_HEADING,
    SLOT_LOOK,
    STAND,
)
from guide_env.crowd.rng import uniform
from guide_env.geometry.tables import direction_table, heading_sector
from guide_env.geometry.visgraph import reflex_vertices, walkable_polygon
from guide_env.maps.model import MapSpec, entry_point


@dataclass
class Pedestrian:
    x: float
    y: float
    sector: int
    dest: int
    key: np.uint64
    mode: int = EXPLORE
    route: list[tuple[float, float]] | None = None  # corners still to pass, ending at the goal
    age: int = 0
    stand: int = 0
    exit_age: int = -1
    paused: int = 0  # steps stood after declining offers: the search's draws skip them


class ReferenceModel:
    """The pedestrian model on one map, evaluated with exact ray casts at every query."""

    def __init__(self, spec: MapSpec, config: Config) -> None:
        self.spec = spec
        self.config = config
        self.free = spec.free_space
        self.boundary = spec.free_space.boundary
        entries = [entry_point(e, config.entry_inset) for e in spec.entrances]
        self.entries = entries
        self.walkable = walkable_polygon(spec.free_space, config.body_margin, entries[0])
        self.walkable_boundary = self.walkable.boundary
        self.dir_cos, self.dir_sin = direction_table(config.n_directions)
        x0, y0, x1, y1 = spec.free_space.bounds
        self.origin = (x0, y0)
        self.nx = math.ceil((x1 - x0) / config.cell_size)
        self.ny = math.ceil((y1 - y0) / config.cell_size)
        self.rmax = math.hypot(x1 - x0, y1 - y0) + 1.0
        self.dests = [d.position for d in spec.destinations]
        self.corners = [tuple(v) for v in reflex_vertices(self.walkable)]
        self._to_goal = [self._distances_to(g) for g in range(len(self.dests))]

    # --- perception, all from the cell centre ---
    def cell_centre(self, x: float, y: float) -> tuple[float, float] | None:
        h = self.config.cell_size
        i = math.floor((x - self.origin[0]) / h)
        j = math.floor((y - self.origin[1]) / h)
        if not (0 <= i < self.nx and 0 <= j < self.ny):
            return None
        return (self.origin[0] + (i + 0.5) * h, self.origin[1] + (j + 0.5) * h)

    def walkable_cell(self, x: float, y: float) -> tuple[float, float] | None:
        """The centre of the cell at (x, y) if a pedestrian may stand there."""
        c = self.cell_centre(x, y)
        if c is None or not self.walkable.contains(Point(c)):
            return None
        if self.boundary.distance(Point(c)) < self.config.body_margin:
            return None
        return c

    def cast(self, o: tuple[float, float], k: int) -> float:
        """Exact free distance from o along sector k before a wall."""
        far = (o[0] + self.rmax * self.dir_cos[k], o[1] + self.rmax * self.dir_sin[k])
        hit = self.boundary.intersection(LineString([o, far]))
        if hit.is_empty:
            return self.rmax
        return min(self.rmax, Point(o).distance(hit))

    def free_distance(self, c: tuple[float, float], k: int, x: float, y: float) -> float:
        """The isovist radius along sector k of a pedestrian at (x, y) in the cell centred at c:
        the centre's, unless it varies across the cell by more than the tolerance (a ray grazing
        a corner), then the position's own."""
        h = self.config.cell_size / 2
        centre = self.cast(c, k)
        at = [centre] + [
            self.cast((c[0] + sx * h, c[1] + sy * h), k) for sx in (-1, 1) for sy in (-1, 1)
        ]
        if max(at) - min(at) > self.config.isovist_tolerance:
            return self.cast((x, y), k)
        return centre

    def step_is_free(self, c: tuple[float, float], k: int, x: float, y: float) -> bool:
        step = self.config.step_length
        if self.free_distance(c, k, x, y) < step + self.config.body_margin:
            return False
        return (
            self.walkable_cell(x + step * self.dir_cos[k], y + step * self.dir_sin[k]) is not None
        )

    def sees_destination(self, c: tuple[float, float], k: int, g: int) -> bool:
        d = self.dests[g]
        dx, dy = d[0] - c[0], d[1] - c[1]
        dist = math.hypot(dx, dy)
        if dist > self.config.label_radius or self.boundary.intersects(LineString([c, d])):
            return False
        if dist < 1e-9:
            return True
        return dx * self.dir_cos[k] + dy * self.dir_sin[k] >= math.cos(self.config.fov / 2) * dist

    # --- shortest paths in the walkable polygon ---
    def _clear(self, a: tuple[float, float], b: tuple[float, float]) -> bool:
        return not self.walkable_boundary.intersects(LineString([a, b]))

    def _distances_to(self, g: int) -> dict[tuple[float, float], tuple[float, tuple | None]]:
        """Dijkstra from destination g over the corners: distance and next corner for each."""
        goal = self.dests[g]
        nodes = [*self.corners, goal]
        best: dict = {goal: (0.0, None)}
        heap = [(0.0, len(nodes) - 1)]
        done = set()
        while heap:
            d, u = heapq.heappop(heap)
            if u in done:
                continue
            done.add(u)
            for v in range(len(nodes)):
                if v in done or v == u or not self._clear(nodes[u], nodes[v]):
                    continue
                nd = d + math.hypot(nodes[u][0] - nodes[v][0], nodes[u][1] - nodes[v][1])
                if nodes[v] not in best or nd < best[nodes[v]][0]:
                    best[nodes[v]] = (nd, nodes[u])
                    heapq.heappush(heap, (nd, v))
        return best

    def route_from(self, c: tuple[float, float], g: int) -> list[tuple[float, float]]:
        """The corners of the shortest path from c to destination g, ending with g itself."""
        table = self._to_goal[g]
        first = min(
            (v for v in table if self._clear(c, v)),
            key=lambda v: math.hypot(c[0] - v[0], c[1] - v[1]) + table[v][0],
        )
        path = [first]
        while table[path[-1]][1] is not None:
            path.append(table[path[-1]][1])
        return path

    def searcher_cell(self, p: Pedestrian) -> tuple[float, float]:
        """A searcher's cell centre; searchers never leave the walkable cells."""
        c = self.walkable_cell(p.x, p.y)
        assert c is not None, f"searching pedestrian off the walkable grid at {(p.x, p.y)}"
        return c

    # --- the step ---
    def enter(self, entrance: int, dest: int, key: np.uint64) -> Pedestrian:
        x, y = self.entries[entrance]
        sector = heading_sector(self.spec.entrances[entrance].heading, self.config.n_directions)
        return Pedestrian(x=x, y=y, sector=sector, dest=dest, key=np.uint64(key))

    def choose_heading(self, c: tuple[float, float], p: Pedestrian, u: float) -> int:
        """A look: feasible sectors in view weighted by visible area (r squared); the whole
        circle if none in view is feasible; -1 if no step is possible at all."""
        n = self.config.n_directions
        for half in (self.config.half_fov_sectors, n // 2):
            width = min(2 * half + 1, n)
            options = [(p.sector - half + m) % n for m in range(width)]
            weights = [
                self.free_distance(c, j, p.x, p.y) ** 2
                if self.step_is_free(c, j, p.x, p.y)
                else 0.0
                for j in options
            ]
            total = sum(weights)
            if total > 0:
                acc = 0.0
                for j, w in zip(options, weights, strict=True):
                    acc += w
                    if w > 0 and acc > u * total:
                        return j
                return [j for j, w in zip(options, weights, strict=True) if w > 0][-1]
        return -1

    def learn_route(self, p: Pedestrian, c: tuple[float, float]) -> None:
        p.route = self.route_from(c, p.dest)
        p.mode = ROUTE

    def walk_route(self, p: Pedestrian, dist: float) -> None:
        while dist > 0 and p.route:
            tx, ty = p.route[0]
            d = math.hypot(tx - p.x, ty - p.y)
            if d <= dist:
                p.x, p.y = tx, ty
                dist -= d
                if len(p.route) == 1:
                    return
                p.route.pop(0)
            else:
                p.x += (tx - p.x) / d * dist
                p.y += (ty - p.y) / d * dist
                return

    def step(self, p: Pedestrian) -> None:
        """One step in the order of docs/MODEL.md section 2.3: label, route or explore, move,
        arrive or give up."""
        if p.mode in (ARRIVED, GAVE_UP):
            return
        cfg = self.config
        if p.mode in (STAND, PAUSE):
            p.stand -= 1
            p.paused += p.mode == PAUSE
            if p.stand <= 0:
                if p.route:
                    p.mode = ROUTE
                elif p.mode == PAUSE:
                    p.mode = EXPLORE  # declined an offer: searches on
                else:
                    self.learn_route(p, self.searcher_cell(p))
        else:
            if p.mode == EXPLORE and self.sees_destination(self.searcher_cell(p), p.sector, p.dest):
                self.learn_route(p, self.searcher_cell(p))
            if p.mode == ROUTE:
                self.walk_route(p, cfg.step_length)
            else:
                c = self.searcher_cell(p)
                k = p.sector
                drawn = p.age - p.paused
                look = uniform(p.key, drawn, SLOT_LOOK) < cfg.look_probability
                if not look and not self.step_is_free(c, k, p.x, p.y):
                    look = True
                if look:
                    k = self.choose_heading(c, p, uniform(p.key, drawn, SLOT_HEADING))
                if k >= 0:
                    p.sector = k
                    p.x += cfg.step_length * self.dir_cos[k]
                    p.y += cfg.step_length * self.dir_sin[k]
        p.age += 1
        d = self.dests[p.dest]
        if math.hypot(p.x - d[0], p.y - d[1]) <= cfg.arrival_radius:
            p.mode = ARRIVED
            p.exit_age = p.age
        elif p.mode == EXPLORE and p.age >= cfg.max_steps:
            p.mode = GAVE_UP
            p.exit_age = p.age
