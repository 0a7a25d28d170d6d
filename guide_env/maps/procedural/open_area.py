"""Open areas: a hall divided by free-standing partitions, a wide hallway leaving it east and a
narrow corridor continuing the hallway.

Entrances are drawn from the hall's south door, a side door of the hallway and the corridor's
far end; destinations are spread over the hall (between the partitions), the hallway and the
corridor.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import shapely
from shapely.geometry import box

from guide_env.maps.procedural.plan import Plan, Range, Rect, check_range, draw, draw_int, inside

PARTITION = 0.2  # [m] thickness
PARTITION_GAP = 1.6  # [m] a partition keeps this from walls and other partitions
POINT_KEEP = 1.0  # [m] a destination keeps this from walls and partitions
POINT_SPACING = 2.5  # [m] between two destinations


@dataclass(frozen=True)
class OpenParams:
    """Ranges an open-area plan is drawn from (each ``(lo, hi)``, uniform)."""

    hall_width: Range = (17.0, 21.0)  # [m] west to east
    hall_depth: Range = (15.0, 18.0)  # [m] south to north
    partitions: tuple[int, int] = (2, 4)  # [-]
    partition_length: Range = (3.0, 5.0)  # [m]
    hallway_width: Range = (3.5, 4.5)  # [m]
    hallway_length: Range = (15.0, 19.0)  # [m]
    corridor_width: Range = (1.8, 2.2)  # [m]
    corridor_length: Range = (12.0, 16.0)  # [m]
    entrances: tuple[int, int] = (2, 3)  # [-] of the three doors
    destinations: tuple[int, int] = (4, 8)  # [-]

    def check(self) -> None:
        check_range("open", "hall_width", self.hall_width, 8.0)
        check_range("open", "hall_depth", self.hall_depth, 8.0)
        check_range("open", "partitions", self.partitions, 0, integer=True)
        check_range("open", "partition_length", self.partition_length, 0.5)
        check_range("open", "hallway_width", self.hallway_width, 2.0)
        check_range("open", "hallway_length", self.hallway_length, 6.0)
        check_range("open", "corridor_width", self.corridor_width, 1.4)
        check_range("open", "corridor_length", self.corridor_length, 4.0)
        check_range("open", "entrances", self.entrances, 1, integer=True)
        check_range("open", "destinations", self.destinations, 1, integer=True)
        if self.entrances[1] > 3:
            raise ValueError(
                f"open parameter 'entrances' allows at most 3 (the plan's doors), "
                f"got {self.entrances!r}"
            )
        if self.hallway_width[1] > self.hall_depth[0] - 2.0:
            raise ValueError(
                "open parameter 'hallway_width' must leave 1 m of the hall's east "
                f"wall each side, got {self.hallway_width!r}"
            )
        if self.partition_length[1] > min(self.hall_width[0], self.hall_depth[0]) - 2 * (
            PARTITION_GAP + 1.0
        ):
            raise ValueError(
                "open parameter 'partition_length' leaves no room round a partition in the "
                f"smallest hall, got {self.partition_length!r}"
            )


def generate_open(p: OpenParams, rng: np.random.Generator, name: str) -> Plan:
    hw, hd = draw(rng, p.hall_width), draw(rng, p.hall_depth)
    ww, wl = draw(rng, p.hallway_width), draw(rng, p.hallway_length)
    cw, cl = draw(rng, p.corridor_width), draw(rng, p.corridor_length)
    hy = draw(rng, (1.0, hd - ww - 1.0))
    cy = draw(rng, (hy, hy + ww - cw))
    hall: Rect = (0.0, 0.0, hw, hd)
    hallway: Rect = (hw, hy, hw + wl, hy + ww)
    corridor: Rect = (hw + wl, cy, hw + wl + cl, cy + cw)
    plan = Plan(
        name,
        f"Open area: a {hw:g} x {hd:g} m hall with partitions, a {ww:g} m "
        f"hallway and a {cw:g} m corridor",
    )
    plan.free = [hall, hallway, corridor]
    plan.obstacles = _partitions(hall, draw_int(rng, p.partitions), p.partition_length, rng)
    doors = [
        ("south door", (draw(rng, (2.0, hw - 2.0)), 0.0), 90.0),
        ("side door", (draw(rng, (hw + 2.0, hw + wl - 2.0)), hy + ww), 270.0),
        ("far end", (hw + wl + cl, cy + cw / 2), 180.0),
    ]
    order = [int(k) for k in rng.permutation(3)]
    plan.entrances = [doors[k] for k in sorted(order[: draw_int(rng, p.entrances)])]
    blocked = shapely.union_all([box(*r) for r in plan.obstacles]) if plan.obstacles else None
    n = draw_int(rng, p.destinations)
    # about half in the hall, the rest shared by the hallway and the corridor
    areas = [hall] * ((n + 1) // 2) + [hallway, corridor] * n
    labels = {id(hall): "hall", id(hallway): "hallway", id(corridor): "corridor"}
    for area in areas[:n]:
        point = _free_point(area, blocked, [xy for _, xy in plan.destinations], rng)
        if point is not None:
            plan.destinations.append((f"{labels[id(area)]} {len(plan.destinations) + 1}", point))
    plan.robot_home = _free_point(hall, blocked, [], rng) or (hw / 2, 0.5)
    return plan


def _partitions(hall: Rect, n: int, length: Range, rng: np.random.Generator) -> list[Rect]:
    """Up to ``n`` free-standing partitions, each ``PARTITION_GAP`` from the walls and the
    others (a bounded number of tries each)."""
    x0, y0, x1, y1 = hall
    placed: list[Rect] = []
    for _ in range(n):
        for _attempt in range(40):
            size = draw(rng, length)
            across = rng.random() < 0.5
            w, h = (size, PARTITION) if across else (PARTITION, size)
            lo_x, hi_x = x0 + PARTITION_GAP, x1 - PARTITION_GAP - w
            lo_y, hi_y = y0 + PARTITION_GAP, y1 - PARTITION_GAP - h
            if hi_x < lo_x or hi_y < lo_y:
                continue
            px, py = draw(rng, (lo_x, hi_x)), draw(rng, (lo_y, hi_y))
            r = (px, py, px + w, py + h)
            if all(box(*r).distance(box(*q)) >= PARTITION_GAP for q in placed):
                placed.append(r)
                break
    return placed


def _free_point(
    area: Rect, blocked: object, taken: list[tuple[float, float]], rng: np.random.Generator
) -> tuple[float, float] | None:
    """A point of ``area`` ``POINT_KEEP`` from its walls and the partitions, ``POINT_SPACING``
    from the ``taken`` ones (None if 40 tries find none)."""
    narrow = area[3] - area[1] <= 2 * POINT_KEEP  # a corridor: on its centre line
    for _attempt in range(40):
        x, y = inside(area, rng, POINT_KEEP)
        if narrow:
            y = (area[1] + area[3]) / 2
        if blocked is not None and shapely.distance(blocked, shapely.Point(x, y)) < POINT_KEEP:
            continue
        if all(np.hypot(x - tx, y - ty) >= POINT_SPACING for tx, ty in taken):
            return (x, y)
    return None
