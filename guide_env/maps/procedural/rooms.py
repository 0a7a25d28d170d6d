"""Rooms: a ring of rooms around a solid core (stairs, shafts), each with a door to the next.

The floor is a grid of ``columns`` x ``rows`` cells a wall apart; the cells on its edge are
rooms, those inside are the core. Every room has a door to each of its two neighbours round the
ring (with ``chain_chance`` one door is left out, so the rooms form a chain). Entrances are on
outer walls of distinct rooms; destinations are in other rooms.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from guide_env.maps.procedural.plan import (
    Plan,
    Range,
    Rect,
    check_range,
    door,
    draw,
    draw_int,
    inside,
    on_wall,
)


@dataclass(frozen=True)
class RoomsParams:
    """Ranges a rooms plan is drawn from (each ``(lo, hi)``, uniform)."""

    columns: tuple[int, int] = (3, 3)  # [-] cells west to east (a ring needs 3 or more)
    rows: tuple[int, int] = (3, 3)  # [-] cells south to north
    room_width: Range = (4.9, 5.5)  # [m] each column's
    room_depth: Range = (4.4, 4.8)  # [m] each row's
    door_width: Range = (1.6, 1.6)  # [m] (varied doors spread the travel times beyond the
    # paper's row for rooms)
    wall: float = 0.2  # [m] wall thickness
    chain_chance: float = 0.0  # [-] chance that one door of the ring is missing
    entrances: tuple[int, int] = (2, 3)  # [-]
    destinations: tuple[int, int] = (4, 8)  # [-] at most one per room without an entrance

    def check(self) -> None:
        for name in ("columns", "rows"):
            check_range("rooms", name, getattr(self, name), 3, integer=True)
        check_range("rooms", "room_width", self.room_width, 3.0)
        check_range("rooms", "room_depth", self.room_depth, 3.0)
        check_range("rooms", "door_width", self.door_width, 1.0)
        check_range("rooms", "entrances", self.entrances, 1, integer=True)
        check_range("rooms", "destinations", self.destinations, 1, integer=True)
        if not 0.0 <= self.chain_chance <= 1.0:
            raise ValueError(
                f"rooms parameter 'chain_chance' must be in [0, 1], got {self.chain_chance!r}"
            )
        if not 0.05 <= self.wall <= 1.0:
            raise ValueError(f"rooms parameter 'wall' must be in [0.05, 1] m, got {self.wall!r}")
        if self.door_width[1] > self.room_depth[0] - 1.0 or self.door_width[1] > (
            self.room_width[0] - 1.0
        ):
            raise ValueError(
                "rooms parameter 'door_width' must leave 0.5 m of wall each side "
                f"in the smallest room, got {self.door_width!r}"
            )


def ring_cells(columns: int, rows: int) -> list[tuple[int, int]]:
    """The edge cells of the grid in order round the ring (counter-clockwise from south-west)."""
    south = [(c, 0) for c in range(columns)]
    east = [(columns - 1, r) for r in range(1, rows)]
    north = [(c, rows - 1) for c in range(columns - 2, -1, -1)]
    west = [(0, r) for r in range(rows - 2, 0, -1)]
    return south + east + north + west


def outer_sides(cell: tuple[int, int], columns: int, rows: int) -> list[str]:
    c, r = cell
    sides = [
        s
        for s, edge in (
            ("south", r == 0),
            ("north", r == rows - 1),
            ("west", c == 0),
            ("east", c == columns - 1),
        )
        if edge
    ]
    return sides


def generate_rooms(p: RoomsParams, rng: np.random.Generator, name: str) -> Plan:
    cols, rows = draw_int(rng, p.columns), draw_int(rng, p.rows)
    widths = [draw(rng, p.room_width) for _ in range(cols)]
    depths = [draw(rng, p.room_depth) for _ in range(rows)]
    xs = np.concatenate([[0.0], np.cumsum(np.add(widths, p.wall))])
    ys = np.concatenate([[0.0], np.cumsum(np.add(depths, p.wall))])

    def rect(cell: tuple[int, int]) -> Rect:
        c, r = cell
        return (xs[c], ys[r], xs[c] + widths[c], ys[r] + depths[r])

    cells = ring_cells(cols, rows)
    rooms = [rect(cell) for cell in cells]
    plan = Plan(name, f"Rooms: {len(rooms)} rooms in a ring round a core ({cols} x {rows} grid)")
    plan.free = list(rooms)
    missing = int(rng.integers(len(cells))) if rng.random() < p.chain_chance else -1
    for k in range(len(cells)):
        if k != missing:
            nxt = (k + 1) % len(cells)
            plan.free.append(door(rooms[k], rooms[nxt], draw(rng, p.door_width), rng, 0.5))
    order = [int(k) for k in rng.permutation(len(cells))]
    n_entrances = min(draw_int(rng, p.entrances), len(cells) - 1)
    for j, k in enumerate(order[:n_entrances]):
        sides = outer_sides(cells[k], cols, rows)
        side = sides[int(rng.integers(len(sides)))]
        position, heading = on_wall(rooms[k], side, rng, 1.0)
        plan.entrances.append((f"entrance {chr(ord('A') + j)}", position, heading))
    free_rooms = order[n_entrances:]
    n_dest = min(draw_int(rng, p.destinations), len(free_rooms))
    for k in sorted(free_rooms[:n_dest]):
        plan.destinations.append((f"room {k + 1}", inside(rooms[k], rng, 1.2)))
    plan.robot_home = inside(rooms[order[0]], rng, 1.2)
    return plan
