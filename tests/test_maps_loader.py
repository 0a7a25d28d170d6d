"""Tests for the JSON map format: loading, every validation error, and save/load round trips."""

from __future__ import annotations

import copy
import json
import math
import re
from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from shapely.geometry import MultiPolygon, Polygon, box

from guide_env.config import Config
from guide_env.maps import (
    Destination,
    Entrance,
    MapError,
    MapSpec,
    load_map,
    map_from_dict,
    save_map,
    validate,
)

BOWTIE = [[0, 0], [2, 2], [2, 0], [0, 2]]


def base_map() -> dict[str, Any]:
    """A 10 x 6 m room with one pillar, two entrances and two destinations."""
    return {
        "format": "guideinit-map/1",
        "name": "test room",
        "free_space": [[[0, 0], [10, 0], [10, 6], [0, 6]]],
        "obstacles": [[[6, 2], [7, 2], [7, 3], [6, 3]]],
        "entrances": [
            {"name": "north", "position": [5, 6], "heading_deg": 270},
            {"name": "west", "position": [0, 3], "heading_deg": 0},
        ],
        "destinations": [
            {"name": "library", "position": [8, 5], "weight": 2.0},
            {"name": "cafe", "position": [2, 1]},
        ],
        "robot_home": [1, 5],
    }


def test_valid_map_loads(tmp_path: Path) -> None:
    path = tmp_path / "room.json"
    path.write_text(json.dumps(base_map()))
    spec = load_map(path)
    assert spec.name == "test room"
    assert spec.source == str(path)
    assert spec.free_space.area == pytest.approx(59.0)
    assert len(list(spec.free_space.interiors)) == 1
    assert [e.name for e in spec.entrances] == ["north", "west"]
    assert spec.entrances[0].heading == pytest.approx(3 * math.pi / 2)
    assert spec.entrances[0].position == (5.0, 6.0)
    assert [d.weight for d in spec.destinations] == [2.0, 1.0]
    assert spec.robot_home == (1.0, 5.0)


def test_union_of_free_polygons_and_closing_points() -> None:
    data = base_map()
    data["free_space"] = [
        [[0, 0], [6, 0], [6, 6], [0, 6], [0, 0]],
        [[5, 0], [10, 0], [10, 6], [5, 6]],
    ]
    spec = map_from_dict(data, "mem")
    assert spec.free_space.area == pytest.approx(59.0)
    assert spec.free_space.bounds == (0.0, 0.0, 10.0, 6.0)


def test_comment_keys_and_description_are_accepted() -> None:
    data = base_map()
    data["_comment"] = "drawn by hand"
    data["description"] = "a test room"
    data["destinations"][0]["_note"] = "upstairs"
    assert map_from_dict(data, "mem").name == "test room"


Mutation = Callable[[dict[str, Any]], None]


def _set(path: str, value: Any) -> Mutation:
    """A mutation that sets ``data[...]`` at a dotted path such as ``entrances.0.position``."""

    def mutate(data: dict[str, Any]) -> None:
        keys: list[Any] = [int(k) if k.isdigit() else k for k in path.split(".")]
        target: Any = data
        for key in keys[:-1]:
            target = target[key]
        target[keys[-1]] = value

    return mutate


def _delete(path: str) -> Mutation:
    def mutate(data: dict[str, Any]) -> None:
        keys: list[Any] = [int(k) if k.isdigit() else k for k in path.split(".")]
        target: Any = data
        for key in keys[:-1]:
            target = target[key]
        del target[keys[-1]]

    return mutate


def _append(key: str, value: Any) -> Mutation:
    return lambda data: data[key].append(value)


# A side room reached only through a 0.5 m slot: narrower than twice the 0.4 m walking margin.
SIDE_ROOM = [[10, 2.75], [11, 2.75], [11, 1], [14, 1], [14, 5], [11, 5], [11, 3.25], [10, 3.25]]


def _side_room(extra: Mutation) -> Mutation:
    def mutate(data: dict[str, Any]) -> None:
        data["free_space"].append(SIDE_ROOM)
        extra(data)

    return mutate


ERROR_CASES: list[tuple[str, Mutation, str, str]] = [
    ("missing field", _delete("name"), "name", "missing required field"),
    (
        "missing nested field",
        _delete("destinations.1.position"),
        "destinations[1].position",
        "missing required field",
    ),
    (
        "missing heading",
        _delete("entrances.0.heading_deg"),
        "entrances[0].heading_deg",
        "missing required field",
    ),
    ("wrong format", _set("format", "guideinit-map/2"), "format", "expected 'guideinit-map/1'"),
    ("empty name", _set("name", " "), "name", "non-empty string"),
    ("unknown field", _set("obstacle", []), "obstacle", "unknown field"),
    ("unknown nested field", _set("entrances.1.heading", 0), "entrances[1].heading", "unknown"),
    ("wrong type list", _set("free_space", {}), "free_space", "expected a list"),
    ("wrong type entrances", _set("entrances", "north"), "entrances", "expected a list"),
    ("wrong type object", _set("destinations.0", 3), "destinations[0]", "expected an object"),
    (
        "wrong type point",
        _set("destinations.1.position", "here"),
        "destinations[1].position",
        "expected a point",
    ),
    (
        "wrong type number",
        _set("entrances.0.heading_deg", "south"),
        "entrances[0].heading_deg",
        "expected a number",
    ),
    (
        "boolean is not a number",
        _set("destinations.0.weight", True),
        "destinations[0].weight",
        "number",
    ),
    (
        "non-finite polygon coordinate",
        _set("free_space.0.1", [math.inf, 0]),
        "free_space[0][1]",
        "non-finite",
    ),
    (
        "non-finite position",
        _set("entrances.0.position", [math.nan, 6]),
        "entrances[0].position",
        "non-finite",
    ),
    ("no free polygons", _set("free_space", []), "free_space", "at least one polygon"),
    (
        "too few points",
        _append("free_space", [[0, 0], [1, 1], [0, 0]]),
        "free_space[1]",
        "3 distinct",
    ),
    ("self-intersecting", _append("free_space", BOWTIE), "free_space[1]", "Self-intersection"),
    ("invalid obstacle", _set("obstacles.0", BOWTIE), "obstacles[0]", "Self-intersection"),
    (
        "disconnected union",
        _append("free_space", [[20, 0], [25, 0], [25, 5], [20, 5]]),
        "free_space",
        "not a single connected polygon",
    ),
    (
        "obstacle splits free space",
        _append("obstacles", [[4.9, -1], [5.1, -1], [5.1, 7], [4.9, 7]]),
        "free_space",
        "not a single connected polygon",
    ),
    (
        "obstacle outside free space",
        _append("obstacles", [[20, 0], [21, 0], [21, 1]]),
        "obstacles[1]",
        "entirely outside free space",
    ),
    (
        "obstacles cover free space",
        _append("obstacles", [[-1, -1], [11, -1], [11, 7], [-1, 7]]),
        "free_space",
        "is empty",
    ),
    (
        "duplicate entrance",
        _set("entrances.1.name", "north"),
        "entrances[1].name",
        "duplicate name 'north'",
    ),
    (
        "duplicate destination",
        _set("destinations.1.name", "library"),
        "destinations[1].name",
        "duplicate name 'library'",
    ),
    ("no entrance", _set("entrances", []), "entrances", "at least one entrance"),
    ("no destination", _set("destinations", []), "destinations", "at least one destination"),
    (
        "entrance off the boundary",
        _set("entrances.0.position", [5, 5.5]),
        "entrances[0].position",
        "not on the free-space boundary",
    ),
    (
        "entrance heading outward",
        _set("entrances.0.heading_deg", 90),
        "entrances[0].heading_deg",
        "does not point inward",
    ),
    (
        "entrance heading along the wall",
        _set("entrances.1.heading_deg", 60),
        "entrances[1].heading_deg",
        "does not point inward",
    ),
    (
        "destination outside",
        _set("destinations.1.position", [12, 3]),
        "destinations[1].position",
        "outside free space",
    ),
    (
        "destination inside a pillar",
        _set("destinations.1.position", [6.5, 2.5]),
        "destinations[1].position",
        "outside free space",
    ),
    (
        "destination near a wall",
        _set("destinations.1.position", [0.2, 1]),
        "destinations[1].position",
        "too close to a wall",
    ),
    (
        "destination in a mitred corner",
        _set("destinations.1.position", [7.3, 3.3]),
        "destinations[1]",
        "unreachable",
    ),
    (
        "destination unreachable",
        _side_room(_append("destinations", {"name": "side", "position": [12.5, 3]})),
        "destinations[2]",
        "unreachable from entrance 'north'",
    ),
    (
        "entrance unreachable",
        _side_room(_append("entrances", {"name": "east", "position": [14, 3], "heading_deg": 180})),
        "entrances[2]",
        "unreachable from entrance 'north'",
    ),
    ("zero weight", _set("destinations.0.weight", 0), "destinations[0].weight", "finite and > 0"),
    ("negative weight", _set("destinations.0.weight", -1), "destinations[0].weight", "> 0"),
    (
        "non-finite weight",
        _set("destinations.0.weight", math.nan),
        "destinations[0].weight",
        "non-finite",
    ),
    ("robot home outside", _set("robot_home", [6.5, 2.5]), "robot_home", "outside free space"),
    ("robot home wrong type", _set("robot_home", [1, 2, 3]), "robot_home", "expected a point"),
]


@pytest.mark.parametrize(
    ("mutate", "element", "phrase"),
    [pytest.param(m, e, p, id=name) for name, m, e, p in ERROR_CASES],
)
def test_validation_error_names_element(mutate: Mutation, element: str, phrase: str) -> None:
    data = copy.deepcopy(base_map())
    mutate(data)
    with pytest.raises(MapError) as info:
        map_from_dict(data, "case.json")
    err = info.value
    assert err.source == "case.json"
    assert err.element == element
    assert phrase in err.problem
    assert str(err).startswith(f"case.json: {element}: ")


def test_map_too_large_names_numbers_and_suggests_cell_size() -> None:
    with pytest.raises(MapError) as info:
        map_from_dict(base_map(), "mem", Config(max_cells=1000))
    err = info.value
    assert err.element == "free_space"
    assert "too large for cell_size 0.1 m" in err.problem
    assert "100 x 60 = 6,000 cells" in err.problem
    assert "max_cells 1,000" in err.problem
    match = re.search(r"use cell_size >= ([0-9.]+) m", err.problem)
    assert match is not None
    suggested = float(match.group(1))
    map_from_dict(base_map(), "mem", Config(max_cells=1000, cell_size=suggested))


def test_too_large_suggestion_mentions_body_margin() -> None:
    with pytest.raises(MapError, match="may not exceed body_margin"):
        map_from_dict(base_map(), "mem", Config(max_cells=100))


def _spec(**changes: Any) -> MapSpec:
    spec = map_from_dict(base_map(), "mem")
    fields = {
        "name": spec.name,
        "free_space": spec.free_space,
        "entrances": spec.entrances,
        "destinations": spec.destinations,
        "robot_home": spec.robot_home,
        "source": "spec",
    }
    fields.update(changes)
    return MapSpec(**fields)


@pytest.mark.parametrize(
    ("changes", "element", "phrase"),
    [
        pytest.param(
            {"free_space": MultiPolygon([box(0, 0, 1, 1), box(2, 0, 3, 1)])},
            "free_space",
            "not a single connected polygon",
            id="multipolygon",
        ),
        pytest.param(
            {"free_space": Polygon(BOWTIE)}, "free_space", "invalid polygon", id="invalid polygon"
        ),
        pytest.param({"free_space": Polygon()}, "free_space", "is empty", id="empty"),
        pytest.param(
            {"free_space": Polygon([(0, 0), (math.inf, 0), (0, 1)])},
            "free_space",
            "non-finite",
            id="non-finite free space",
        ),
        pytest.param(
            {"destinations": (Destination("x", (2.0, 1.0), math.inf),)},
            "destinations[0].weight",
            "finite and > 0",
            id="infinite weight",
        ),
        pytest.param(
            {"entrances": (Entrance("w", (0.0, 3.0), math.nan),)},
            "entrances[0].heading_deg",
            "non-finite",
            id="non-finite heading",
        ),
        pytest.param(
            {"robot_home": (math.nan, 1.0)}, "robot_home", "non-finite", id="non-finite home"
        ),
    ],
)
def test_validate_in_memory_spec(changes: dict[str, Any], element: str, phrase: str) -> None:
    with pytest.raises(MapError) as info:
        validate(_spec(**changes), Config())
    assert info.value.source == "spec"
    assert info.value.element == element
    assert phrase in info.value.problem


def test_validate_accepts_loaded_spec() -> None:
    validate(_spec(), Config())


def test_missing_file_is_named(tmp_path: Path) -> None:
    path = tmp_path / "nope.json"
    with pytest.raises(MapError) as info:
        load_map(path)
    assert info.value.source == str(path)
    assert info.value.element == "file"
    assert "cannot read" in info.value.problem


def test_bad_json_is_named(tmp_path: Path) -> None:
    path = tmp_path / "bad.json"
    path.write_text('{"format": "guideinit-map/1",\n "name": }')
    with pytest.raises(MapError, match=r"bad\.json: file: invalid JSON at line 2"):
        load_map(path)


def test_top_level_must_be_object(tmp_path: Path) -> None:
    path = tmp_path / "list.json"
    path.write_text("[1, 2]")
    with pytest.raises(MapError, match="file: expected an object"):
        load_map(path)


def test_unknown_suffix(tmp_path: Path) -> None:
    path = tmp_path / "room.txt"
    path.write_text("{}")
    with pytest.raises(MapError, match="unsupported suffix"):
        load_map(path)


def test_save_load_round_trip(tmp_path: Path) -> None:
    spec = map_from_dict(base_map(), "mem")
    path = tmp_path / "saved.json"
    save_map(spec, path)
    loaded = load_map(path)
    assert loaded.content_hash() == spec.content_hash()
    assert loaded.name == spec.name
    assert loaded.robot_home == spec.robot_home
    assert loaded.entrances == spec.entrances
    assert loaded.destinations == spec.destinations
    assert json.loads(path.read_text())["format"] == "guideinit-map/1"


def test_save_refuses_other_suffix(tmp_path: Path) -> None:
    with pytest.raises(MapError, match=r"use a \.json suffix"):
        save_map(map_from_dict(base_map(), "mem"), tmp_path / "x.yaml")


@st.composite
def room_chains(draw: st.DrawFn) -> dict[str, Any]:
    """Maps of 1-4 bottom-aligned rectangular rooms in a row, some with a pillar (in rooms
    roomy enough that its clearance leaves the entrance and the centre walkable)."""
    n = draw(st.integers(1, 4))
    size = st.floats(2.0, 8.0, allow_nan=False)
    x = draw(st.floats(-50.0, 50.0, allow_nan=False))
    y = draw(st.floats(-50.0, 50.0, allow_nan=False))
    rooms, obstacles, destinations = [], [], []
    left = x
    for i in range(n):
        w, h = draw(size), draw(size)
        rooms.append([[left, y], [left + w, y], [left + w, y + h], [left, y + h]])
        cx, cy = left + w / 2, y + h / 2
        if w >= 3.0 and h >= 3.0 and draw(st.booleans()):
            px, py = left + 0.75 * w, cy + 0.6
            obstacles.append(
                [[px - 0.15, py], [px + 0.15, py], [px + 0.15, py + 0.3], [px - 0.15, py + 0.3]]
            )
        weight = draw(st.floats(0.1, 10.0, allow_nan=False))
        destinations.append({"name": f"room{i}", "position": [cx, cy], "weight": weight})
        left += w
    h0 = rooms[0][2][1] - y
    heading = draw(st.floats(-30.0, 30.0, allow_nan=False))
    return {
        "format": "guideinit-map/1",
        "name": "chain",
        "free_space": rooms,
        "obstacles": obstacles,
        "entrances": [{"name": "door", "position": [x, y + h0 / 2], "heading_deg": heading}],
        "destinations": destinations,
    }


@settings(max_examples=40, deadline=None)
@given(data=room_chains())
def test_random_rooms_round_trip(
    tmp_path_factory: pytest.TempPathFactory, data: dict[str, Any]
) -> None:
    spec = map_from_dict(data, "mem")
    path = tmp_path_factory.mktemp("maps") / "chain.json"
    save_map(spec, path)
    loaded = load_map(path)
    assert loaded.content_hash() == spec.content_hash()
    assert loaded.destinations == spec.destinations
    for a, b in zip(loaded.entrances, spec.entrances, strict=True):
        assert (a.name, a.position) == (b.name, b.position)
        assert a.heading == pytest.approx(b.heading, abs=1e-12)
    # Not every radian value has an exact degree spelling; a saved map is a fixed point.
    again = tmp_path_factory.mktemp("maps") / "again.json"
    save_map(loaded, again)
    assert load_map(again).entrances == loaded.entrances


def test_documented_example_loads() -> None:
    doc = Path(__file__).resolve().parents[1] / "docs" / "MAP_FORMAT.md"
    match = re.search(r"```json\n(.*?)```", doc.read_text(), re.DOTALL)
    assert match is not None
    spec = map_from_dict(json.loads(match.group(1)), str(doc))
    assert [d.name for d in spec.destinations] == ["library", "cafe", "lab"]
    assert spec.free_space.area == pytest.approx(8 * 6 + 6 * 2 - 1)


def test_tiny_negative_heading_is_zero_not_two_pi() -> None:
    data = base_map()
    data["entrances"][1]["heading_deg"] = -1e-300
    assert map_from_dict(data, "mem").entrances[1].heading == 0.0


@pytest.mark.parametrize(
    ("text", "key"),
    [
        ('{"name": "a", "name": "b"}', "name"),  # at the top level
        ('{"entrances": [{"name": "door", "position": [0, 3], "position": [5, 6]}]}', "position"),
    ],
)
def test_a_duplicated_json_key_is_refused_naming_file_and_key(
    tmp_path: Path, text: str, key: str
) -> None:
    # JSON parsers keep the last value of a repeated key: a map would silently lose the first
    data = base_map()
    path = tmp_path / "dup.json"
    path.write_text("{" + text[1:-1] + ", " + json.dumps(data)[1:])
    with pytest.raises(MapError) as info:
        load_map(path)
    assert str(path) in str(info.value)
    assert f"duplicate key {key!r}" in str(info.value)
    assert "\n" not in str(info.value)
