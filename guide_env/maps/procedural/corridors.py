"""Corridors: a main corridor crossed by side corridors, with doors along them and dead ends.

A main corridor runs west to east; ``crossings`` side corridors cross it (or join it as a T),
sharing what the network's length leaves; each arm ends blind unless an entrance is put there.
Entrances are at corridor ends; destinations are doors along the corridors, off the centre line.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass

import numpy as np

from guide_env.maps.procedural.plan import Plan, Range, check_range, draw, draw_int

END_KEEP = 1.5  # [m] a door keeps this far from a corridor's end and from a crossing
DOOR_SPACING = 2.0  # [m] between two destinations' doors


@dataclass(frozen=True)
class CorridorsParams:
    """Ranges a corridors plan is drawn from (each ``(lo, hi)``, uniform)."""

    length: Range = (30.0, 40.0)  # [m] of the main corridor
    network: Range = (70.0, 80.0)  # [m] of all corridors: the side ones share the rest
    width: Range = (1.8, 2.2)  # [m] of every corridor
    crossings: tuple[int, int] = (1, 2)  # [-] side corridors
    t_chance: float = 0.25  # [-] chance that a side corridor has one arm only
    entrances: tuple[int, int] = (2, 3)  # [-] at corridor ends
    destinations: tuple[int, int] = (4, 8)  # [-]

    def check(self) -> None:
        check_range("corridors", "length", self.length, 10.0)
        check_range("corridors", "width", self.width, 1.4)
        check_range("corridors", "crossings", self.crossings, 1, integer=True)
        check_range(
            "corridors",
            "network",
            self.network,
            self.length[1] + self.crossings[1] * 2 * (2 * END_KEEP + 1.0),
        )
        check_range("corridors", "entrances", self.entrances, 1, integer=True)
        check_range("corridors", "destinations", self.destinations, 1, integer=True)
        if not 0.0 <= self.t_chance <= 1.0:
            raise ValueError(
                f"corridors parameter 't_chance' must be in [0, 1], got {self.t_chance!r}"
            )
        room = self.length[0] / (self.crossings[1] + 1)
        if room < 2 * END_KEEP + self.width[1] + 1.0:
            raise ValueError(
                f"corridors parameters: a {self.length[0]:g} m main corridor has no "
                f"room for {self.crossings[1]} crossings"
            )


def generate_corridors(p: CorridorsParams, rng: np.random.Generator, name: str) -> Plan:
    length, w = draw(rng, p.length), draw(rng, p.width)
    n_cross = draw_int(rng, p.crossings)
    # crossings spread along the corridor: one per equal stretch, jittered inside it
    stretch = length / (n_cross + 1)
    jitter = max(0.0, stretch / 2 - END_KEEP - w)
    xs = [
        draw(rng, (stretch * (k + 1) - jitter, stretch * (k + 1) + jitter)) for k in range(n_cross)
    ]
    plan = Plan(name, f"Corridors: a {length:g} m corridor with {n_cross} side corridor(s)")
    plan.free.append((0.0, -w / 2, length, w / 2))
    # (start, end) of each stretch of corridor along which doors can be, and its end points
    ends = [((0.0, 0.0), 0.0), ((length, 0.0), 180.0)]
    segments: list[tuple[tuple[float, float], tuple[float, float]]] = []
    cuts = [0.0, *xs, length]
    for a, b in itertools.pairwise(cuts):
        segments.append(((a, 0.0), (b, 0.0)))
    share = (draw(rng, p.network) - length) / n_cross  # of side corridor per crossing
    for x in xs:
        north = draw(rng, (0.35 * share, 0.65 * share))
        if rng.random() < p.t_chance:
            north = share if rng.random() < 0.5 else 0.0
        south = share - north
        if north > 0:
            plan.free.append((x - w / 2, w / 2, x + w / 2, w / 2 + north))
            ends.append(((x, w / 2 + north), 270.0))
            segments.append(((x, 0.0), (x, w / 2 + north)))
        if south > 0:
            plan.free.append((x - w / 2, -w / 2 - south, x + w / 2, -w / 2))
            ends.append(((x, -w / 2 - south), 90.0))
            segments.append(((x, 0.0), (x, -w / 2 - south)))
    order = [int(k) for k in rng.permutation(len(ends))]
    for j, k in enumerate(order[: min(draw_int(rng, p.entrances), len(ends))]):
        plan.entrances.append((f"entrance {chr(ord('A') + j)}", *ends[k]))
    doors = _doors(segments, draw_int(rng, p.destinations), w, rng)
    plan.destinations = [(f"door {k + 1}", xy) for k, xy in enumerate(doors)]
    plan.robot_home = (xs[0] + w / 4, w / 4)
    return plan


def _doors(
    segments: list[tuple[tuple[float, float], tuple[float, float]]],
    n: int,
    width: float,
    rng: np.random.Generator,
) -> list[tuple[float, float]]:
    """``n`` door positions along the segments (by length), each just off the centre line
    towards one wall, ``END_KEEP`` from segment ends and ``DOOR_SPACING`` from each other
    where the corridors leave room (a bounded number of tries each)."""
    lengths = np.array([np.hypot(b[0] - a[0], b[1] - a[1]) for a, b in segments])
    usable = np.maximum(lengths - 2 * END_KEEP, 0.0)
    chance = usable / usable.sum()
    off = 0.15 * width  # towards a wall, as a door in it would draw a walker
    doors: list[tuple[float, float]] = []
    for _ in range(n):
        for _attempt in range(50):
            k = int(rng.choice(len(segments), p=chance))
            (ax, ay), (bx, by) = segments[k]
            t = (END_KEEP + rng.uniform(0.0, usable[k])) / lengths[k]
            x, y = ax + t * (bx - ax), ay + t * (by - ay)
            side = 1.0 if rng.random() < 0.5 else -1.0
            if ay == by:
                y += side * off
            else:
                x += side * off
            if all(np.hypot(x - dx, y - dy) >= DOOR_SPACING for dx, dy in doors):
                doors.append((x, y))
                break
    return doors
