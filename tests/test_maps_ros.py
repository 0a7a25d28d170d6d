"""Tests for the ROS map_server import: PGM reading, pixel classification, geometry and sidecars."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from guide_env.maps import MapError, load_map
from guide_env.maps.ros import free_mask, free_region, read_pgm

RES = 0.1
ORIGIN = [-1.0, 2.0, 0.0]
FREE, OCCUPIED, UNKNOWN = 254, 0, 205
H, W = 30, 40


def write_pgm(
    path: Path, pixels: np.ndarray, kind: str = "P5", maxval: int = 255, comment: bool = True
) -> None:
    """Write a PGM the way image tools do, with a header comment."""
    height, width = pixels.shape
    note = b"# CREATOR: test\n" if comment else b""
    header = kind.encode() + b"\n" + note + f"{width} {height}\n# size above\n{maxval}\n".encode()
    if kind == "P5":
        dtype = np.uint8 if maxval < 256 else np.dtype(">u2")
        path.write_bytes(header + pixels.astype(dtype).tobytes())
    else:
        rows = "\n".join(" ".join(str(int(v)) for v in row) for row in pixels)
        path.write_bytes(header + rows.encode() + b"\n")


def room_image() -> np.ndarray:
    """Occupied border; free rows 5..24, cols 5..34 (3 x 2 m); an unknown 3 x 3 patch inside."""
    img = np.full((H, W), OCCUPIED, dtype=np.int64)
    img[5:25, 5:35] = FREE
    img[10:13, 20:23] = UNKNOWN
    return img


# In world coordinates the free room is x in [-0.5, 2.5], y in [2.5, 4.5].
PLACES: dict[str, Any] = {
    "name": "lab",
    "entrances": [{"name": "door", "position": [-0.5, 3.5], "heading_deg": 0}],
    "destinations": [
        {"name": "desk", "position": [2.0, 4.0]},
        {"name": "sofa", "position": [0.5, 3.0], "weight": 2},
    ],
    "robot_home": [0.0, 3.0],
}


def write_map(
    tmp_path: Path,
    pixels: np.ndarray,
    *,
    kind: str = "P5",
    places: dict[str, Any] | None = None,
    sidecar: str | None = "yaml",
    **meta: Any,
) -> Path:
    """A map_server YAML + PGM in ``tmp_path``; ``sidecar`` is 'yaml', 'json', 'embed' or None."""
    write_pgm(tmp_path / "lab.pgm", pixels, kind)
    doc: dict[str, Any] = {
        "image": "lab.pgm",
        "resolution": RES,
        "origin": ORIGIN,
        "negate": 0,
        "occupied_thresh": 0.65,
        "free_thresh": 0.196,
    }
    doc.update(meta)
    data = PLACES if places is None else places
    if sidecar == "embed":
        doc["guideinit"] = data
    elif sidecar == "yaml":
        (tmp_path / "lab.guideinit.yaml").write_text(yaml.safe_dump(data))
    elif sidecar == "json":
        (tmp_path / "lab.guideinit.json").write_text(json.dumps(data))
    path = tmp_path / "lab.yaml"
    path.write_text(yaml.safe_dump(doc))
    return path


@pytest.mark.parametrize("kind", ["P5", "P2"])
def test_free_space_area_matches_free_pixels(tmp_path: Path, kind: str) -> None:
    img = room_image()
    spec = load_map(write_map(tmp_path, img, kind=kind))
    free_pixels = int((img == FREE).sum())
    assert free_pixels == 20 * 30 - 9
    assert spec.free_space.area == pytest.approx(free_pixels * RES * RES)
    assert spec.free_space.bounds == pytest.approx((-0.5, 2.5, 2.5, 4.5))
    assert len(spec.free_space.interiors) == 1
    assert len(spec.free_space.exterior.coords) == 5  # collinear staircase points removed
    assert spec.name == "lab"
    assert spec.source == str(tmp_path / "lab.yaml")
    assert [d.weight for d in spec.destinations] == [1.0, 2.0]
    assert spec.robot_home == (0.0, 3.0)


def test_p5_and_p2_give_the_same_map(tmp_path: Path) -> None:
    (tmp_path / "a").mkdir()
    (tmp_path / "b").mkdir()
    a = load_map(write_map(tmp_path / "a", room_image(), kind="P5"))
    b = load_map(write_map(tmp_path / "b", room_image(), kind="P2"))
    assert a.content_hash() == b.content_hash()


def test_y_axis_points_up(tmp_path: Path) -> None:
    img = np.full((H, W), OCCUPIED, dtype=np.int64)
    img[2:12, 5:35] = FREE  # near the top of the image
    places = {
        "entrances": [{"name": "door", "position": [-0.5, 4.3], "heading_deg": 0}],
        "destinations": [{"name": "desk", "position": [2.0, 4.3]}],
    }
    spec = load_map(write_map(tmp_path, img, places=places))
    # Row 0 is the top edge at origin_y + H * RES = 5.0; rows 2..11 span y in [3.8, 4.8].
    assert spec.free_space.bounds == pytest.approx((-0.5, 3.8, 2.5, 4.8))
    assert spec.name == "lab"  # the YAML stem when the sidecar gives no name


def test_negate(tmp_path: Path) -> None:
    (tmp_path / "a").mkdir()
    (tmp_path / "b").mkdir()
    plain = load_map(write_map(tmp_path / "a", room_image()))
    negated = load_map(write_map(tmp_path / "b", 255 - room_image(), negate=1))
    assert negated.content_hash() == plain.content_hash()
    with pytest.raises(MapError):
        load_map(write_map(tmp_path / "b", 255 - room_image(), negate=0))


@pytest.mark.parametrize("sidecar", ["yaml", "json", "embed"])
def test_sidecar_forms(tmp_path: Path, sidecar: str) -> None:
    spec = load_map(write_map(tmp_path, room_image(), sidecar=sidecar))
    assert [e.name for e in spec.entrances] == ["door"]
    assert [d.name for d in spec.destinations] == ["desk", "sofa"]


def test_raw_mode(tmp_path: Path) -> None:
    img = np.where(room_image() == FREE, 0, 100)
    spec = load_map(write_map(tmp_path, img, mode="raw"))
    assert spec.free_space.area == pytest.approx(591 * RES * RES)


def test_16_bit_pgm(tmp_path: Path) -> None:
    img = room_image() * 257  # the same shades at maxval 65535
    path = tmp_path / "deep.pgm"
    write_pgm(path, img, "P5", maxval=65535)
    pixels, maxval = read_pgm(path)
    assert maxval == 65535
    assert np.array_equal(pixels, img)


def _moved(**changes: Any) -> dict[str, Any]:
    places = json.loads(json.dumps(PLACES))
    for key, value in changes.items():
        kind, index, field = key.split("__")
        places[kind][int(index)][field] = value
    return places


@pytest.mark.parametrize(
    ("places", "element", "phrase"),
    [
        pytest.param(
            _moved(destinations__0__position=[2.7, 4.0]),
            "destinations[0].position",
            "outside free space",
            id="destination in occupied pixels",
        ),
        pytest.param(
            _moved(destinations__0__position=[1.15, 3.85]),
            "destinations[0].position",
            "outside free space",
            id="destination in unknown pixels",
        ),
        pytest.param(
            _moved(entrances__0__position=[0.5, 3.5]),
            "entrances[0].position",
            "not on the free-space boundary",
            id="entrance inside the room",
        ),
        pytest.param(
            _moved(entrances__0__position=[-0.7, 3.5]),
            "entrances[0].position",
            "not on the free-space boundary",
            id="entrance in the wall",
        ),
        pytest.param(
            _moved(entrances__0__heading_deg=180),
            "entrances[0].heading_deg",
            "does not point inward",
            id="entrance heading outward",
        ),
    ],
)
def test_bad_places_are_refused(
    tmp_path: Path, places: dict[str, Any], element: str, phrase: str
) -> None:
    with pytest.raises(MapError) as info:
        load_map(write_map(tmp_path, room_image(), places=places))
    assert info.value.source == str(tmp_path / "lab.guideinit.yaml")
    assert info.value.element == element
    assert phrase in info.value.problem


def test_component_with_the_entrance_is_kept(tmp_path: Path) -> None:
    img = room_image()
    img[27:29, 2:4] = FREE  # a separate 2 x 2 pixel speck
    spec = load_map(write_map(tmp_path, img))
    assert spec.free_space.area == pytest.approx(591 * RES * RES)


def test_entrances_in_different_components(tmp_path: Path) -> None:
    img = room_image()
    img[5:25, 19] = OCCUPIED  # a wall splits the room at x in [0.9, 1.0]
    places = _moved()
    places["entrances"].append({"name": "east", "position": [2.5, 3.5], "heading_deg": 180})
    with pytest.raises(MapError) as info:
        load_map(write_map(tmp_path, img, places=places))
    assert info.value.element == "entrances[1]"
    assert "different connected free region" in info.value.problem


@pytest.mark.parametrize(
    ("meta", "element", "phrase"),
    [
        pytest.param({"origin": [-1.0, 2.0, 0.5]}, "origin", "unsupported", id="yaw"),
        pytest.param({"origin": [0.0, 0.0]}, "origin", "expected [x, y, yaw]", id="origin"),
        pytest.param({"resolution": 0}, "resolution", "must be > 0", id="resolution"),
        pytest.param({"negate": 2}, "negate", "expected 0 or 1", id="negate"),
        pytest.param({"mode": "fancy"}, "mode", "expected one of", id="mode"),
        pytest.param({"free_thresh": 0.9}, "free_thresh", "free_thresh", id="thresholds"),
        pytest.param({"image": "missing.pgm"}, "image", "cannot read", id="missing image"),
    ],
)
def test_bad_yaml_fields(tmp_path: Path, meta: dict[str, Any], element: str, phrase: str) -> None:
    with pytest.raises(MapError) as info:
        load_map(write_map(tmp_path, room_image(), **meta))
    assert info.value.element == element
    assert phrase in info.value.problem


def test_missing_yaml_field(tmp_path: Path) -> None:
    path = write_map(tmp_path, room_image())
    doc = yaml.safe_load(path.read_text())
    del doc["free_thresh"]
    path.write_text(yaml.safe_dump(doc))
    with pytest.raises(MapError, match="free_thresh: missing required field"):
        load_map(path)


def test_missing_sidecar(tmp_path: Path) -> None:
    with pytest.raises(MapError, match=r"guideinit: no entrances/destinations"):
        load_map(write_map(tmp_path, room_image(), sidecar=None))


def test_two_sidecars_are_ambiguous(tmp_path: Path) -> None:
    path = write_map(tmp_path, room_image(), sidecar="embed")
    (tmp_path / "lab.guideinit.json").write_text(json.dumps(PLACES))
    with pytest.raises(MapError, match="guideinit: given both"):
        load_map(path)


def test_unknown_sidecar_field(tmp_path: Path) -> None:
    places = {**PLACES, "destination": []}
    with pytest.raises(MapError, match="destination: unknown field"):
        load_map(write_map(tmp_path, room_image(), places=places))


def test_no_free_pixels(tmp_path: Path) -> None:
    with pytest.raises(MapError, match="no free pixels"):
        load_map(write_map(tmp_path, np.zeros((H, W), dtype=np.int64)))


@pytest.mark.parametrize(
    ("content", "phrase"),
    [
        pytest.param(b"P6\n2 2\n255\n" + bytes(12), "unsupported image type", id="colour"),
        pytest.param(b"P5\n4 4\n255\n" + bytes(10), "truncated PGM data", id="truncated"),
        pytest.param(b"P2\n2 2\n255\n1 2 3\n", "has 3 values", id="short ascii"),
        pytest.param(b"P2\n1 1\n15\n16\n", "outside 0..15", id="above maxval"),
        pytest.param(b"P5\n# only a comment", "truncated PGM header", id="no header"),
    ],
)
def test_bad_pgm(tmp_path: Path, content: bytes, phrase: str) -> None:
    path = tmp_path / "bad.pgm"
    path.write_bytes(content)
    with pytest.raises(MapError) as info:
        read_pgm(path)
    assert info.value.source == str(path)
    assert info.value.element == "image"
    assert phrase in info.value.problem


@settings(max_examples=40, deadline=None)
@given(
    img=hnp.arrays(
        np.int64, st.tuples(st.integers(1, 12), st.integers(1, 12)), elements=st.integers(0, 255)
    ),
    kind=st.sampled_from(["P5", "P2"]),
    comment=st.booleans(),
)
def test_pgm_round_trip(
    tmp_path_factory: pytest.TempPathFactory, img: np.ndarray, kind: str, comment: bool
) -> None:
    path = tmp_path_factory.mktemp("pgm") / "x.pgm"
    write_pgm(path, img, kind, comment=comment)
    pixels, maxval = read_pgm(path)
    assert maxval == 255
    assert np.array_equal(pixels, img)


@settings(max_examples=60, deadline=None)
@given(mask=hnp.arrays(np.bool_, st.tuples(st.integers(1, 16), st.integers(1, 16))))
def test_free_region_area_is_free_pixel_area(mask: np.ndarray) -> None:
    region = free_region(mask, 0.05, (3.0, -2.0))
    assert region.area == pytest.approx(mask.sum() * 0.05**2)
    if mask.any():
        height = mask.shape[0]
        rows, cols = np.nonzero(mask)
        xmin, ymin, xmax, ymax = region.bounds
        assert xmin == pytest.approx(3.0 + cols.min() * 0.05)
        assert xmax == pytest.approx(3.0 + (cols.max() + 1) * 0.05)
        assert ymax == pytest.approx(-2.0 + (height - rows.min()) * 0.05)
        assert ymin == pytest.approx(-2.0 + (height - 1 - rows.max()) * 0.05)


def test_free_mask_thresholds() -> None:
    pixels = np.array([[0, 100, 204, 205, 206, 255]])
    mask = free_mask(pixels, 255, negate=False, free_thresh=0.196)
    assert mask.tolist() == [[False, False, False, False, True, True]]
    negated = free_mask(255 - pixels, 255, negate=True, free_thresh=0.196)
    assert negated.tolist() == mask.tolist()


@pytest.mark.parametrize("where", ["map", "sidecar_yaml", "sidecar_json"])
def test_a_duplicated_key_is_refused_naming_file_key_and_line(tmp_path: Path, where: str) -> None:
    # PyYAML and json both keep the last value of a repeated key without a word
    sidecar = "json" if where == "sidecar_json" else "yaml"
    path = write_map(tmp_path, room_image(), sidecar=sidecar)
    target = {"map": path, "sidecar_yaml": tmp_path / "lab.guideinit.yaml"}.get(
        where, tmp_path / "lab.guideinit.json"
    )
    text = target.read_text()
    if where == "sidecar_json":
        target.write_text(text.replace('{"name": "lab"', '{"name": "lab", "name": "hall"', 1))
        key, line = "name", ""
    else:
        key = "resolution" if where == "map" else "name"
        line = f" at line {len(text.splitlines()) + 1}"
        target.write_text(text + f"{key}: {'0.2' if where == 'map' else 'hall'}\n")
    with pytest.raises(MapError) as info:
        load_map(path)
    message = str(info.value)
    assert message.startswith(f"{target}: ")
    assert f"duplicate key {key!r}{line}" in message


def test_yaml_merge_keys_may_still_be_overridden(tmp_path: Path) -> None:
    path = write_map(tmp_path, room_image())
    text = path.read_text().replace("resolution: 0.1\n", "")
    path.write_text("<<: {resolution: 0.5}\nresolution: 0.1\n" + text)  # YAML's own override
    assert load_map(path).free_space.area == pytest.approx(591 * RES * RES)
