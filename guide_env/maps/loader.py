"""Load, validate and save maps in the documented JSON format (see docs/MAP_FORMAT.md).

Every problem raises :class:`MapError` naming the file, the offending element and what is wrong.
"""

from __future__ import annotations

import json
import math
import os
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np
import shapely
from shapely.geometry import Point, Polygon
from shapely.validation import explain_validity

from guide_env.config import Config
from guide_env.maps.model import (
    Destination,
    Entrance,
    MapError,
    MapSpec,
    entry_point,
    heading_from_degrees,
)

FORMAT = "guideinit-map/1"
BOUNDARY_TOLERANCE = 0.05  # [m] how far an entrance may lie from the free-space boundary
COMPONENT_TOLERANCE = 1e-6  # [m] a point this close to a walkable component counts as inside it
_CLEARANCE_SLACK = 1e-9  # [m] float slack on clearance comparisons

_TOP_KEYS = frozenset(
    {
        "format",
        "name",
        "description",
        "free_space",
        "obstacles",
        "entrances",
        "destinations",
        "robot_home",
    }
)
PLACE_KEYS = frozenset({"name", "description", "entrances", "destinations", "robot_home"})
_ENTRANCE_KEYS = frozenset({"name", "position", "heading_deg", "description"})
_DESTINATION_KEYS = frozenset({"name", "position", "weight", "description"})


class Places(NamedTuple):
    """The named points of a map, as parsed from a JSON map or a ROS sidecar."""

    entrances: tuple[Entrance, ...]
    destinations: tuple[Destination, ...]
    robot_home: tuple[float, float] | None


# --------------------------------------------------------------------------- loading


def load_map(path: str | os.PathLike[str], config: Config | None = None) -> MapSpec:
    """Load and validate a map: ``.json`` (this format) or ``.yaml``/``.yml`` (ROS map_server)."""
    p = Path(path)
    suffix = p.suffix.lower()
    if suffix in (".yaml", ".yml"):
        from guide_env.maps.ros import load_ros_map  # lazy: ros.py builds on this module

        return load_ros_map(p, config)
    if suffix != ".json":
        raise MapError(
            str(p), "file", f"unsupported suffix {p.suffix!r} (expected .json, .yaml or .yml)"
        )
    return map_from_dict(read_json(p), str(p), config)


def read_json(path: Path) -> Any:
    """The parsed JSON in ``path``; unreadable files and bad JSON raise :class:`MapError`."""
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise MapError(str(path), "file", f"cannot read: {exc}") from exc
    try:
        return json.loads(text, object_pairs_hook=_unique_keys)
    except json.JSONDecodeError as exc:
        raise MapError(
            str(path), "file", f"invalid JSON at line {exc.lineno} column {exc.colno}: {exc.msg}"
        ) from exc
    except DuplicateKeyError as exc:
        raise MapError(str(path), "file", str(exc)) from exc


class DuplicateKeyError(ValueError):
    """An object of a map file gives one key twice; a parser would keep only the last value."""

    def __init__(self, key: Any, line: int | None = None) -> None:
        where = "" if line is None else f" at line {line}"
        super().__init__(
            f"duplicate key {key!r}{where}: only its last value would count; give it once"
        )
        self.key = key


def _unique_keys(pairs: list[tuple[str, Any]]) -> dict[str, Any]:
    """``json``'s object hook that refuses a key given twice in one object."""
    out: dict[str, Any] = {}
    for key, value in pairs:
        if key in out:
            raise DuplicateKeyError(key)
        out[key] = value
    return out


def map_from_dict(data: Any, source: str, config: Config | None = None) -> MapSpec:
    """Build and validate a map from already-parsed JSON-format data (built-in maps, tests)."""
    cfg = config if config is not None else Config()
    if not isinstance(data, Mapping):
        raise MapError(source, "file", f"expected an object at the top level, got {_kind(data)}")
    check_keys(data, _TOP_KEYS, source, "")
    fmt = _require(data, "format", source, "")
    if fmt != FORMAT:
        raise MapError(source, "format", f"expected {FORMAT!r}, got {fmt!r}")
    name = _string(_require(data, "name", source, ""), source, "name")
    if "description" in data:
        _string(data["description"], source, "description")
    free = _polygons(_require(data, "free_space", source, ""), source, "free_space")
    if not free:
        raise MapError(source, "free_space", "needs at least one polygon")
    obstacles = _polygons(data.get("obstacles", []), source, "obstacles")
    free_space = _free_space(free, obstacles, source)
    places = parse_places(data, source)
    spec = MapSpec(
        name=name,
        free_space=free_space,
        entrances=places.entrances,
        destinations=places.destinations,
        robot_home=places.robot_home,
        source=source,
    )
    validate(spec, cfg)
    return spec


def parse_places(data: Mapping[str, Any], source: str) -> Places:
    """Parse ``entrances``, ``destinations`` and the optional ``robot_home`` of a map or sidecar."""
    entrances = []
    for i, item in enumerate(_list(_require(data, "entrances", source, ""), source, "entrances")):
        el = f"entrances[{i}]"
        obj = _object(item, source, el)
        check_keys(obj, _ENTRANCE_KEYS, source, el)
        heading = _number(_require(obj, "heading_deg", source, el), source, f"{el}.heading_deg")
        entrances.append(
            Entrance(
                name=_string(_require(obj, "name", source, el), source, f"{el}.name"),
                position=_point(_require(obj, "position", source, el), source, f"{el}.position"),
                heading=_heading(heading),
            )
        )
    destinations = []
    items = _list(_require(data, "destinations", source, ""), source, "destinations")
    for i, item in enumerate(items):
        el = f"destinations[{i}]"
        obj = _object(item, source, el)
        check_keys(obj, _DESTINATION_KEYS, source, el)
        weight = _number(obj.get("weight", 1.0), source, f"{el}.weight")
        destinations.append(
            Destination(
                name=_string(_require(obj, "name", source, el), source, f"{el}.name"),
                position=_point(_require(obj, "position", source, el), source, f"{el}.position"),
                weight=float(weight),
            )
        )
    home = data.get("robot_home")
    robot_home = None if home is None else _point(home, source, "robot_home")
    return Places(tuple(entrances), tuple(destinations), robot_home)


def check_keys(obj: Mapping[Any, Any], allowed: frozenset[str], source: str, element: str) -> None:
    """Refuse unknown keys (typos would pass unnoticed); keys starting with ``_`` are comments."""
    for key in obj:
        if not isinstance(key, str) or (key not in allowed and not key.startswith("_")):
            where = f"{element}.{key}" if element else str(key)
            raise MapError(
                source, where, f"unknown field (known fields: {', '.join(sorted(allowed))})"
            )


def _free_space(free: list[Polygon], obstacles: list[Polygon], source: str) -> Polygon:
    """Union of the free polygons minus the obstacles, which must be one connected polygon."""
    if len(free) == 1 and obstacles:
        # A shell with disjoint interior holes is used as given, so save/load keeps every vertex.
        direct = Polygon(free[0].exterior, [o.exterior for o in obstacles])
        if direct.is_valid:
            return direct
    union = free[0] if len(free) == 1 else shapely.union_all(free)
    for i, obstacle in enumerate(obstacles):
        if obstacle.intersection(union).area == 0.0:
            raise MapError(source, f"obstacles[{i}]", "lies entirely outside free space")
    geom = union.difference(shapely.union_all(obstacles)) if obstacles else union
    if geom.is_empty:
        raise MapError(source, "free_space", "is empty after subtracting the obstacles")
    if not isinstance(geom, Polygon):
        parts = sorted(shapely.get_parts(geom), key=lambda g: -g.area)
        where = ", ".join(
            f"area {g.area:.2f} m^2 near ({g.centroid.x:.2f}, {g.centroid.y:.2f})" for g in parts
        )
        raise MapError(
            source,
            "free_space",
            f"is not a single connected polygon after union and obstacle subtraction: "
            f"{len(parts)} separate parts ({where})",
        )
    return geom


def _polygons(value: Any, source: str, element: str) -> list[Polygon]:
    return [
        _polygon(item, source, f"{element}[{i}]")
        for i, item in enumerate(_list(value, source, element))
    ]


def _polygon(value: Any, source: str, element: str) -> Polygon:
    """One outer ring given as ``[[x, y], ...]`` (closing point optional), checked for validity."""
    points = [
        _point(p, source, f"{element}[{j}]") for j, p in enumerate(_list(value, source, element))
    ]
    if len(points) > 1 and points[0] == points[-1]:
        points = points[:-1]
    if len(set(points)) < 3:
        raise MapError(source, element, "a polygon needs at least 3 distinct points")
    poly = Polygon(points)
    if not poly.is_valid:
        raise MapError(source, element, f"invalid polygon: {explain_validity(poly)}")
    if poly.area <= 0.0:
        raise MapError(source, element, "invalid polygon: zero area")
    return poly


# --------------------------------------------------------------------------- typed fields


def _heading(deg: float) -> float:
    """Radians in [0, 2*pi) for a heading in degrees (a tiny negative angle must not give 2*pi)."""
    rad = heading_from_degrees(deg)
    return 0.0 if rad >= 2 * math.pi else rad


def _kind(value: Any) -> str:
    return "null" if value is None else type(value).__name__


def _require(obj: Mapping[str, Any], key: str, source: str, element: str) -> Any:
    if key not in obj:
        raise MapError(source, f"{element}.{key}" if element else key, "missing required field")
    return obj[key]


def _object(value: Any, source: str, element: str) -> Mapping[str, Any]:
    if not isinstance(value, Mapping):
        raise MapError(source, element, f"expected an object, got {_kind(value)}")
    return value


def _list(value: Any, source: str, element: str) -> Sequence[Any]:
    if not isinstance(value, list | tuple):
        raise MapError(source, element, f"expected a list, got {_kind(value)}")
    return value


def _string(value: Any, source: str, element: str) -> str:
    if not isinstance(value, str) or not value.strip():
        raise MapError(source, element, f"expected a non-empty string, got {value!r}")
    return value


def _number(value: Any, source: str, element: str) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise MapError(source, element, f"expected a number, got {_kind(value)}")
    if not math.isfinite(value):
        raise MapError(source, element, f"non-finite number {value!r}")
    return float(value)


def _point(value: Any, source: str, element: str) -> tuple[float, float]:
    if not isinstance(value, list | tuple) or len(value) != 2:
        raise MapError(source, element, f"expected a point [x, y], got {value!r}")
    return (_number(value[0], source, element), _number(value[1], source, element))


# --------------------------------------------------------------------------- validation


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
    _validate_reachability(spec, config)


def _validate_geometry(free: Any, src: str, config: Config) -> None:
    if not isinstance(free, Polygon):
        parts = len(shapely.get_parts(free)) if isinstance(free, shapely.Geometry) else 0
        raise MapError(
            src,
            "free_space",
            f"is not a single connected polygon (got {_kind(free)}, {parts} parts)",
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
        raise MapError(src, f"{el}.weight", f"expected a number, got {_kind(d.weight)}")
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


# --------------------------------------------------------------------------- saving


def save_map(spec: MapSpec, path: str | os.PathLike[str]) -> None:
    """Write ``spec`` in the JSON format; loading the file gives the same ``content_hash``."""
    p = Path(path)
    if p.suffix.lower() != ".json":
        raise MapError(str(p), "file", "save_map writes the JSON format: use a .json suffix")
    free = spec.free_space
    entrances = [
        {"name": e.name, "position": _plain(e.position), "heading_deg": _degrees_for(e.heading)}
        for e in spec.entrances
    ]
    destinations = [
        {"name": d.name, "position": _plain(d.position), "weight": float(d.weight)}
        for d in spec.destinations
    ]
    fields: list[tuple[str, Any]] = [
        ("format", FORMAT),
        ("name", spec.name),
        ("free_space", [_ring(free.exterior)]),
        ("obstacles", [_ring(r) for r in free.interiors]),
        ("entrances", entrances),
        ("destinations", destinations),
    ]
    if spec.robot_home is not None:
        fields.append(("robot_home", _plain(spec.robot_home)))
    lines = []
    for key, value in fields:
        if isinstance(value, list) and value and not isinstance(value[0], float):
            items = ",\n".join(f"    {json.dumps(v, allow_nan=False)}" for v in value)
            lines.append(f"  {json.dumps(key)}: [\n{items}\n  ]")
        else:
            lines.append(f"  {json.dumps(key)}: {json.dumps(value, allow_nan=False)}")
    text = "{\n" + ",\n".join(lines) + "\n}\n"
    try:
        p.write_text(text, encoding="utf-8")
    except OSError as exc:
        raise MapError(str(p), "file", f"cannot write: {exc}") from exc


def _ring(ring: Any) -> list[list[float]]:
    return [_plain(c) for c in list(ring.coords)[:-1]]


def _plain(p: Sequence[float]) -> list[float]:
    return [float(p[0]), float(p[1])]


def _degrees_for(heading: float) -> float:
    """Degrees that convert back to ``heading`` (radians): exactly where a float allows it."""
    deg = math.degrees(heading)
    for base in (deg, deg - 360.0):
        for direction in (math.inf, -math.inf):
            candidate = base
            for _ in range(16):
                if _heading(candidate) == heading:
                    return candidate
                candidate = math.nextafter(candidate, direction)
    return deg
