"""What a map is once loaded: walkable free space plus named entrances and destinations."""

from __future__ import annotations

import hashlib
import itertools
import json
import math
from dataclasses import dataclass

import shapely
from shapely.geometry import Polygon


class MapError(ValueError):
    """A map file is unusable; the message names the file, the element and the problem."""

    def __init__(self, source: str, element: str, problem: str) -> None:
        self.source = source
        self.element = element
        self.problem = problem
        super().__init__(f"{source}: {element}: {problem}")


@dataclass(frozen=True)
class Entrance:
    name: str
    position: tuple[float, float]  # [m] on the free-space boundary
    heading: float  # [rad] inward walking direction, counter-clockwise from +x


@dataclass(frozen=True)
class Destination:
    name: str
    position: tuple[float, float]  # [m] inside free space
    weight: float = 1.0  # [-] relative chance of being a pedestrian's goal


@dataclass(frozen=True)
class MapSpec:
    """A validated map. ``free_space`` is one polygon (holes are obstacles), metric coordinates."""

    name: str
    free_space: Polygon
    entrances: tuple[Entrance, ...]
    destinations: tuple[Destination, ...]
    robot_home: tuple[float, float] | None = None
    source: str = "<memory>"
    # [m] where a robot may be sent to wait (none given: derived from the geometry)
    waiting_points: tuple[tuple[float, float], ...] = ()

    def walls(self) -> list[tuple[tuple[float, float], tuple[float, float]]]:
        """Every boundary edge of the free space (exterior and holes) as a segment."""
        rings = [self.free_space.exterior, *self.free_space.interiors]
        segments = []
        for ring in rings:
            coords = list(ring.coords)
            segments.extend(itertools.pairwise(coords))
        return segments

    def canonical(self) -> dict:
        """A plain-data form that fully determines the map (and so its hash)."""
        geom = shapely.normalize(self.free_space)
        return {
            "free_space_wkt": shapely.to_wkt(geom, rounding_precision=6),
            "entrances": [[e.name, *_r(e.position), round(e.heading, 9)] for e in self.entrances],
            "destinations": [[d.name, *_r(d.position), d.weight] for d in self.destinations],
        }

    def content_hash(self) -> str:
        """Hash of the geometry that matters to the crowd model (name, source and the robot's
        home and waiting points excluded)."""
        blob = json.dumps(self.canonical(), sort_keys=True).encode()
        return hashlib.sha256(blob).hexdigest()[:20]

    @property
    def bounds(self) -> tuple[float, float, float, float]:
        return tuple(self.free_space.bounds)  # type: ignore[return-value]

    def destination_index(self, name: str) -> int:
        for i, d in enumerate(self.destinations):
            if d.name == name:
                return i
        raise KeyError(name)


def _r(p: tuple[float, float]) -> list[float]:
    return [round(float(p[0]), 6), round(float(p[1]), 6)]


def heading_from_degrees(deg: float) -> float:
    """Degrees counter-clockwise from +x as radians in [0, 2*pi)."""
    rad = math.radians(deg) % (2 * math.pi)
    return 0.0 if rad >= 2 * math.pi else rad


def entry_point(entrance: Entrance, inset: float) -> tuple[float, float]:
    """Where a pedestrian entering through ``entrance`` is placed: ``inset`` metres inward."""
    return (
        entrance.position[0] + inset * math.cos(entrance.heading),
        entrance.position[1] + inset * math.sin(entrance.heading),
    )
