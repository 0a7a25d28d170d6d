"""Check a map against everything the simulator relies on (see docs/MAP_FORMAT.md).

Every problem raises :class:`MapError` naming the source, the offending element and what is wrong.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np
import shapely
from shapely.geometry import Point, Polygon
from shapely.validation import explain_validity

from guide_env.config import Config
from guide_env.maps.fields import type_name
from guide_env.maps.model import Destination, Entrance, MapError, MapSpec, entry_point

BOUNDARY_TOLERANCE = 0.05  # [m] how far an entrance may lie from the free-space boundary
COMPONENT_TOLERANCE = 1e-6  # [m] a point this close to a walkable component counts as inside it
_CLEARANCE_SLACK = 1e-9  # [m] float slack on clearance comparisons


def validate(spec: MapSpec, config: Config) -> None:
    """Check a map against everything the simulator relies on; raise :class:`MapError` if not."""
    src = spec.source
    _validate_geometry(spec.free_space, src, config)
    if not spec.entrances:
        raise MapError(src, "entrances", "at least one entrance is required")
    if not spec.destinations:
        raise MapError(src, "destinations", "at least one destination is required")
    _unique_names("entrances", [e.name for e in spec.entrances], src)
    _unique_names("destinations", [d.name for d in spec.destinations], src)
    free = spec.free_space
    boundary = free.boundary
    for i, e in enumerate(spec.entrances):
        _validate_entrance(i, e, free, boundary, src, config)
    for i, d in enumerate(spec.destinations):
        _validate_destination(i, d, free, boundary, src, config)
    if spec.robot_home is not None:
        home = _finite_point(spec.robot_home, src, "robot_home")
        if not free.covers(home):
            raise MapError(src, "robot_home", f"{_fmt(spec.robot_home)} is outside free space")
    for i, point in enumerate(spec.waiting_points):
        el = f"waiting_points[{i}]"
        if not free.covers(_finite_point(point, src, el)):
            raise MapError(src, el, f"{_fmt(point)} is outside free space")
    _validate_reachability(spec, config)


def _validate_geometry(free: Any, src: str, config: Config) -> None:
    if not isinstance(free, Polygon):
        parts = len(shapely.get_parts(free)) if isinstance(free, shapely.Geometry) else 0
        raise MapError(
            src,
            "free_space",
            f"is not a single connected polygon (got {type_name(free)}, {parts} parts)",
        )
    if free.is_empty:
        raise MapError(src, "free_space", "is empty")
    if not np.isfinite(shapely.get_coordinates(free)).all():
        raise MapError(src, "free_space", "has a non-finite coordinate")
    if not free.is_valid:
        raise MapError(src, "free_space", f"invalid polygon: {explain_validity(free)}")
    if free.area <= 0.0:
        raise MapError(src, "free_space", "is empty (zero area)")
    xmin, ymin, xmax, ymax = free.bounds
    cell = config.cell_size
    nx, ny = math.ceil((xmax - xmin) / cell), math.ceil((ymax - ymin) / cell)
    if nx * ny > config.max_cells:
        suggestion = _cell_size_for(xmax - xmin, ymax - ymin, config.max_cells)
        note = ""
        if suggestion > config.body_margin:
            note = f" (cell_size may not exceed body_margin {config.body_margin} m: raise it too)"
        raise MapError(
            src,
            "free_space",
            f"map too large for cell_size {cell} m: {xmax - xmin:.2f} x {ymax - ymin:.2f} m needs "
            f"{nx} x {ny} = {nx * ny:,} cells, more than max_cells {config.max_cells:,}; "
            f"use cell_size >= {suggestion} m{note}",
        )


def _cell_size_for(width: float, height: float, max_cells: int) -> float:
    """The smallest cell size (rounded up to 1 mm) whose grid fits in ``max_cells``."""
    cell = math.sqrt(width * height / max_cells)
    while True:
        rounded = math.ceil(cell * 1000.0) / 1000.0
        if math.ceil(width / rounded) * math.ceil(height / rounded) <= max_cells:
            return rounded
        cell = rounded * 1.001


def _unique_names(kind: str, names: list[str], src: str) -> None:
    seen: dict[str, int] = {}
    for i, name in enumerate(names):
        if name in seen:
            raise MapError(
                src, f"{kind}[{i}].name", f"duplicate name {name!r} (also {kind}[{seen[name]}])"
            )
        seen[name] = i


def _validate_entrance(
    i: int, e: Entrance, free: Polygon, boundary: Any, src: str, config: Config
) -> None:
    el = f"entrances[{i}]"
    pos = _finite_point(e.position, src, f"{el}.position")
    if not math.isfinite(e.heading):
        raise MapError(src, f"{el}.heading_deg", f"non-finite heading {e.heading!r}")
    gap = boundary.distance(pos)
    if gap > BOUNDARY_TOLERANCE:
        raise MapError(
            src,
            f"{el}.position",
            f"entrance {e.name!r} at {_fmt(e.position)} is not on the free-space boundary: "
            f"{gap:.3f} m away (at most {BOUNDARY_TOLERANCE} m allowed)",
        )
    inset = config.entry_inset
    ep = entry_point(e, inset)
    where = f"its entry point {inset:g} m inward, {_fmt(ep)}"
    deg = f"heading {math.degrees(e.heading):.1f} deg"
    if not free.contains(Point(ep)):
        raise MapError(
            src,
            f"{el}.heading_deg",
            f"entrance {e.name!r}: {deg} does not point inward: {where}, is outside free space",
        )
    clearance = boundary.distance(Point(ep))
    if clearance < config.placement_clearance - _CLEARANCE_SLACK:
        raise MapError(
            src,
            f"{el}.heading_deg",
            f"entrance {e.name!r}: {deg} does not point inward: {where}, is {clearance:.3f} m from "
            f"a wall (needs >= placement_clearance {config.placement_clearance:g} m)",
        )


def _validate_destination(
    i: int, d: Destination, free: Polygon, boundary: Any, src: str, config: Config
) -> None:
    el = f"destinations[{i}]"
    pos = _finite_point(d.position, src, f"{el}.position")
    if isinstance(d.weight, bool) or not isinstance(d.weight, int | float):
        raise MapError(src, f"{el}.weight", f"expected a number, got {type_name(d.weight)}")
    if not (math.isfinite(d.weight) and d.weight > 0):
        raise MapError(src, f"{el}.weight", f"weight must be finite and > 0, got {d.weight!r}")
    if not free.contains(pos):
        raise MapError(
            src,
            f"{el}.position",
            f"destination {d.name!r} at {_fmt(d.position)} is outside free space",
        )
    clearance = boundary.distance(pos)
    if clearance < config.placement_clearance - _CLEARANCE_SLACK:
        raise MapError(
            src,
            f"{el}.position",
            f"destination {d.name!r} at {_fmt(d.position)} is too close to a wall: "
            f"{clearance:.3f} m (needs >= placement_clearance {config.placement_clearance:g} m)",
        )


def _validate_reachability(spec: MapSpec, config: Config) -> None:
    """Every entry point and destination must share one component of the eroded free space."""
    src = spec.source
    margin = config.body_margin + config.cell_size
    eroded = spec.free_space.buffer(-margin, join_style="mitre")
    parts = [] if eroded.is_empty else list(shapely.get_parts(eroded))
    region = f"the walkable region (free space eroded by {margin:g} m, mitred corners)"

    def component(point: tuple[float, float]) -> int | None:
        if not parts:
            return None
        dist = shapely.distance(parts, Point(point))
        k = int(np.argmin(dist))
        return k if dist[k] <= COMPONENT_TOLERANCE else None

    points = [
        (f"entrances[{i}]", "entrance", e.name, entry_point(e, config.entry_inset))
        for i, e in enumerate(spec.entrances)
    ]
    points += [
        (f"destinations[{i}]", "destination", d.name, d.position)
        for i, d in enumerate(spec.destinations)
    ]
    first = spec.entrances[0].name
    reference: int | None = None
    for el, kind, name, point in points:
        k = component(point)
        if k is None:
            raise MapError(
                src, el, f"{kind} {name!r} is unreachable: {_fmt(point)} is not inside {region}"
            )
        if reference is None:
            reference = k
        elif k != reference:
            raise MapError(
                src,
                el,
                f"{kind} {name!r} is unreachable from entrance {first!r}: they lie in different "
                f"connected parts of {region}; widen the passage between them",
            )


def _finite_point(p: Any, src: str, element: str) -> Point:
    try:
        x, y = float(p[0]), float(p[1])
    except (TypeError, ValueError, IndexError) as exc:
        raise MapError(src, element, f"expected a point (x, y), got {p!r}") from exc
    if not (math.isfinite(x) and math.isfinite(y)):
        raise MapError(src, element, f"non-finite coordinate {p!r}")
    return Point(x, y)


def _fmt(p: Sequence[float]) -> str:
    return f"({p[0]:.3f}, {p[1]:.3f})"
