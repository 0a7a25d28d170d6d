"""Parse maps in the documented JSON format (see docs/MAP_FORMAT.md) into a validated MapSpec.

Every problem raises :class:`MapError` naming the file, the offending element and what is wrong.
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from pathlib import Path
from typing import Any, NamedTuple

import shapely
from shapely.geometry import Polygon
from shapely.validation import explain_validity

from guide_env.config import Config
from guide_env.maps.fields import (
    as_list,
    as_number,
    as_object,
    as_point,
    as_string,
    check_keys,
    heading_radians,
    require,
    type_name,
)
from guide_env.maps.model import Destination, Entrance, MapError, MapSpec
from guide_env.maps.validation import validate

FORMAT = "guideinit-map/1"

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
        "waiting_points",
    }
)
PLACE_KEYS = frozenset(
    {"name", "description", "entrances", "destinations", "robot_home", "waiting_points"}
)
_ENTRANCE_KEYS = frozenset({"name", "position", "heading_deg", "description"})
_DESTINATION_KEYS = frozenset({"name", "position", "weight", "description"})


class Places(NamedTuple):
    """The named points of a map, as parsed from a JSON map or a ROS sidecar."""

    entrances: tuple[Entrance, ...]
    destinations: tuple[Destination, ...]
    robot_home: tuple[float, float] | None
    waiting_points: tuple[tuple[float, float], ...] = ()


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
        raise MapError(
            source, "file", f"expected an object at the top level, got {type_name(data)}"
        )
    check_keys(data, _TOP_KEYS, source, "")
    fmt = require(data, "format", source, "")
    if fmt != FORMAT:
        raise MapError(source, "format", f"expected {FORMAT!r}, got {fmt!r}")
    name = as_string(require(data, "name", source, ""), source, "name")
    if "description" in data:
        as_string(data["description"], source, "description")
    free = _polygons(require(data, "free_space", source, ""), source, "free_space")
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
        waiting_points=places.waiting_points,
    )
    validate(spec, cfg)
    return spec


def parse_places(data: Mapping[str, Any], source: str) -> Places:
    """Parse ``entrances``, ``destinations`` and the optional ``robot_home`` and
    ``waiting_points`` of a map or sidecar."""
    entrances = []
    for i, item in enumerate(as_list(require(data, "entrances", source, ""), source, "entrances")):
        el = f"entrances[{i}]"
        obj = as_object(item, source, el)
        check_keys(obj, _ENTRANCE_KEYS, source, el)
        heading = as_number(require(obj, "heading_deg", source, el), source, f"{el}.heading_deg")
        entrances.append(
            Entrance(
                name=as_string(require(obj, "name", source, el), source, f"{el}.name"),
                position=as_point(require(obj, "position", source, el), source, f"{el}.position"),
                heading=heading_radians(heading),
            )
        )
    destinations = []
    items = as_list(require(data, "destinations", source, ""), source, "destinations")
    for i, item in enumerate(items):
        el = f"destinations[{i}]"
        obj = as_object(item, source, el)
        check_keys(obj, _DESTINATION_KEYS, source, el)
        weight = as_number(obj.get("weight", 1.0), source, f"{el}.weight")
        destinations.append(
            Destination(
                name=as_string(require(obj, "name", source, el), source, f"{el}.name"),
                position=as_point(require(obj, "position", source, el), source, f"{el}.position"),
                weight=float(weight),
            )
        )
    home = data.get("robot_home")
    robot_home = None if home is None else as_point(home, source, "robot_home")
    points = as_list(data.get("waiting_points", []), source, "waiting_points")
    waiting = tuple(as_point(p, source, f"waiting_points[{i}]") for i, p in enumerate(points))
    return Places(tuple(entrances), tuple(destinations), robot_home, waiting)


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
        for i, item in enumerate(as_list(value, source, element))
    ]


def _polygon(value: Any, source: str, element: str) -> Polygon:
    """One outer ring given as ``[[x, y], ...]`` (closing point optional), checked for validity."""
    items = as_list(value, source, element)
    points = [as_point(p, source, f"{element}[{j}]") for j, p in enumerate(items)]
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
