"""What a floor-plan generator lays out, in the map file's own terms, and the shared drawing
steps (rectangles, doors, points along walls)."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from guide_env.maps.parsing import FORMAT

Rect = tuple[float, float, float, float]  # [m] x0, y0, x1, y1
Range = tuple[float, float]  # [lo, hi], drawn uniformly
GRID = 0.01  # [m] every coordinate is rounded to this, so touching rectangles union cleanly


def snap(v: float) -> float:
    return round(round(v / GRID) * GRID, 2)


def draw(rng: np.random.Generator, span: Range) -> float:
    """A value uniform in ``span`` (a fixed value if ``lo == hi``), on the grid."""
    lo, hi = span
    return snap(lo if hi <= lo else rng.uniform(lo, hi))


def draw_int(rng: np.random.Generator, span: tuple[int, int]) -> int:
    lo, hi = span
    return int(rng.integers(lo, hi + 1))


def check_range(kind: str, name: str, span: tuple, lowest: float, integer: bool = False) -> None:
    """A parameter range must be ``(lo, hi)`` with ``lowest <= lo <= hi`` (and integers)."""
    ok = isinstance(span, tuple | list) and len(span) == 2
    if ok:
        numbers = (int,) if integer else (int, float)
        ok = all(isinstance(v, numbers) and not isinstance(v, bool) for v in span)
        ok = ok and lowest <= span[0] <= span[1]
    if not ok:
        what = "integers" if integer else "numbers"
        raise ValueError(
            f"{kind} parameter {name!r} must be a pair of {what} lowest <= lo <= hi "
            f"with lowest {lowest:g}, got {span!r}"
        )


def ring(r: Rect) -> list[list[float]]:
    x0, y0, x1, y1 = (snap(v) for v in r)
    return [[x0, y0], [x1, y0], [x1, y1], [x0, y1]]


@dataclass
class Plan:
    """A floor plan: free rectangles (their union is the walkable space), obstacle rectangles,
    entrances on the boundary with their inward headings, destinations and the robot's home."""

    name: str
    description: str
    free: list[Rect] = field(default_factory=list)
    obstacles: list[Rect] = field(default_factory=list)
    entrances: list[tuple[str, tuple[float, float], float]] = field(default_factory=list)
    destinations: list[tuple[str, tuple[float, float]]] = field(default_factory=list)
    robot_home: tuple[float, float] | None = None

    def to_dict(self) -> dict[str, Any]:
        """The plan as a map file's content (docs/MAP_FORMAT.md)."""
        data: dict[str, Any] = {
            "format": FORMAT,
            "name": self.name,
            "description": self.description,
            "free_space": [ring(r) for r in self.free],
            "obstacles": [ring(r) for r in self.obstacles],
            "entrances": [
                {"name": n, "position": [snap(x), snap(y)], "heading_deg": h}
                for n, (x, y), h in self.entrances
            ],
            "destinations": [
                {"name": n, "position": [snap(x), snap(y)]} for n, (x, y) in self.destinations
            ],
        }
        if self.robot_home is not None:
            data["robot_home"] = [snap(v) for v in self.robot_home]
        return data


def door(a: Rect, b: Rect, width: float, rng: np.random.Generator, keep: float) -> Rect:
    """A door of ``width`` through the wall between rooms ``a`` and ``b`` (side by side or one
    above the other, a wall apart), placed at random along the wall but ``keep`` from corners."""
    if a[2] <= b[0] or b[2] <= a[0]:  # side by side: the wall runs north-south
        left, right = (a, b) if a[2] <= b[0] else (b, a)
        lo, hi = max(a[1], b[1]) + keep + width / 2, min(a[3], b[3]) - keep - width / 2
        c = draw(rng, (lo, max(lo, hi)))
        return (left[2], c - width / 2, right[0], c + width / 2)
    low, high = (a, b) if a[3] <= b[1] else (b, a)
    lo, hi = max(a[0], b[0]) + keep + width / 2, min(a[2], b[2]) - keep - width / 2
    c = draw(rng, (lo, max(lo, hi)))
    return (c - width / 2, low[3], c + width / 2, high[1])


def on_wall(
    room: Rect, side: str, rng: np.random.Generator, keep: float
) -> tuple[tuple[float, float], float]:
    """A point on ``side`` (south, north, west, east) of ``room``, ``keep`` from its corners,
    and the inward heading [deg] there."""
    x0, y0, x1, y1 = room
    if side in ("south", "north"):
        x = draw(rng, (x0 + keep, max(x0 + keep, x1 - keep)))
        return ((x, y0), 90.0) if side == "south" else ((x, y1), 270.0)
    y = draw(rng, (y0 + keep, max(y0 + keep, y1 - keep)))
    return ((x0, y), 0.0) if side == "west" else ((x1, y), 180.0)


def inside(room: Rect, rng: np.random.Generator, keep: float) -> tuple[float, float]:
    """A point of ``room`` at least ``keep`` from its walls."""
    x0, y0, x1, y1 = room
    return (
        draw(rng, (x0 + keep, max(x0 + keep, x1 - keep))),
        draw(rng, (y0 + keep, max(y0 + keep, y1 - keep))),
    )
