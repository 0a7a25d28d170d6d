"""Import a ROS ``map_server`` occupancy map (YAML + PGM) plus a guideinit sidecar as a MapSpec.

This is how a robot team brings its own SLAM map; the conventions follow ROS map_server.
"""

from __future__ import annotations

import math
import os
import re
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
import shapely
import yaml
from shapely.geometry import Point, Polygon

from guide_env.config import Config
from guide_env.maps.fields import check_keys
from guide_env.maps.model import MapError, MapSpec
from guide_env.maps.parsing import PLACE_KEYS, DuplicateKeyError, Places, parse_places, read_json
from guide_env.maps.validation import BOUNDARY_TOLERANCE, validate

SIDECAR_SUFFIXES = (".guideinit.yaml", ".guideinit.yml", ".guideinit.json")
MODES = ("trinary", "scale", "raw")
_PLACE_ELEMENTS = ("name", "entrances", "destinations", "robot_home", "waiting_points")
_WHITESPACE = b" \t\n\r\v\f"


def load_ros_map(path: str | os.PathLike[str], config: Config | None = None) -> MapSpec:
    """Load a map_server YAML, its PGM image and its sidecar; validate like a JSON map."""
    cfg = config if config is not None else Config()
    yaml_path = Path(path)
    src = str(yaml_path)
    meta = _read_yaml(yaml_path, src)
    if not isinstance(meta, Mapping):
        raise MapError(src, "file", f"expected a YAML mapping, got {type(meta).__name__}")
    image = meta.get("image")
    if not isinstance(image, str) or not image:
        raise MapError(src, "image", f"expected the image file name, got {image!r}")
    resolution = _meta_number(meta, "resolution", src)
    if resolution <= 0:
        raise MapError(src, "resolution", f"must be > 0 (metres per pixel), got {resolution!r}")
    origin = meta.get("origin")
    if not isinstance(origin, list) or len(origin) != 3:
        raise MapError(src, "origin", f"expected [x, y, yaw], got {origin!r}")
    ox, oy, yaw = (_number(v, src, "origin") for v in origin)
    if yaw != 0.0:
        raise MapError(src, "origin", f"yaw {yaw!r} != 0 is unsupported: rotate the image instead")
    negate = meta.get("negate")
    if negate not in (0, 1) or isinstance(negate, float):
        raise MapError(src, "negate", f"expected 0 or 1, got {negate!r}")
    occupied = _meta_number(meta, "occupied_thresh", src)
    free = _meta_number(meta, "free_thresh", src)
    if not 0.0 <= free <= occupied <= 1.0:
        raise MapError(
            src,
            "free_thresh",
            f"need 0 <= free_thresh ({free}) <= occupied_thresh ({occupied}) <= 1",
        )
    mode = meta.get("mode", "trinary")
    if mode not in MODES:
        raise MapError(src, "mode", f"expected one of {', '.join(MODES)}, got {mode!r}")

    image_path = Path(image) if Path(image).is_absolute() else yaml_path.parent / image
    pixels, maxval = read_pgm(image_path)
    mask = free_mask(pixels, maxval, negate=bool(negate), free_thresh=free, mode=mode)
    if not mask.any():
        raise MapError(
            str(image_path), "image", "has no free pixels (check negate and free_thresh)"
        )

    places_src, data = _sidecar(meta, yaml_path)
    check_keys(data, PLACE_KEYS, places_src, "")
    name = data.get("name", yaml_path.stem)
    if not isinstance(name, str) or not name.strip():
        raise MapError(places_src, "name", f"expected a non-empty string, got {name!r}")
    places = parse_places(data, places_src)
    region = free_region(mask, resolution, (ox, oy))
    component = _entrance_component(region, places, places_src)
    free_space = shapely.simplify(component, 0.0, preserve_topology=True)
    spec = MapSpec(
        name=name,
        free_space=free_space,
        entrances=places.entrances,
        destinations=places.destinations,
        robot_home=places.robot_home,
        source=src,
        waiting_points=places.waiting_points,
    )
    try:
        validate(spec, cfg)
    except MapError as exc:
        if places_src != src and exc.element.startswith(_PLACE_ELEMENTS):
            raise MapError(places_src, exc.element, exc.problem) from exc
        raise
    return spec


def _read_yaml(path: Path, src: str) -> Any:
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise MapError(src, "file", f"cannot read: {exc}") from exc
    try:
        return yaml.load(text, Loader=_UniqueKeyLoader)  # a SafeLoader: plain data only
    except DuplicateKeyError as exc:
        raise MapError(src, "file", str(exc)) from exc
    except yaml.YAMLError as exc:
        raise MapError(src, "file", f"invalid YAML: {exc}") from exc


class _UniqueKeyLoader(yaml.SafeLoader):
    """PyYAML's safe loader, refusing a key given twice in one mapping (it would keep the last
    value). Keys merged in with ``<<`` may still be overridden, as YAML intends."""

    def construct_mapping(self, node: yaml.Node, deep: bool = False) -> dict[Any, Any]:
        seen: set[Any] = set()
        if isinstance(node, yaml.MappingNode):
            for key_node, _ in node.value:
                if key_node.tag == "tag:yaml.org,2002:merge":
                    continue
                key = self.construct_object(key_node, deep=True)
                try:
                    duplicate = key in seen
                except TypeError:  # an unhashable key: the base class reports it
                    break
                if duplicate:
                    raise DuplicateKeyError(key, key_node.start_mark.line + 1)
                seen.add(key)
        return super().construct_mapping(node, deep=deep)


def _number(value: Any, src: str, element: str) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        raise MapError(src, element, f"expected a finite number, got {value!r}")
    return float(value)


def _meta_number(meta: Mapping[str, Any], key: str, src: str) -> float:
    if key not in meta:
        raise MapError(src, key, "missing required field")
    return _number(meta[key], src, key)


def _sidecar(meta: Mapping[str, Any], yaml_path: Path) -> tuple[str, Mapping[str, Any]]:
    """Where the entrances and destinations come from: a ``guideinit:`` key or a sidecar file."""
    files = [
        p
        for p in (yaml_path.with_name(yaml_path.stem + s) for s in SIDECAR_SUFFIXES)
        if p.is_file()
    ]
    embedded = meta.get("guideinit")
    src = str(yaml_path)
    if embedded is not None and files:
        raise MapError(src, "guideinit", f"given both in the YAML and in {files[0]}: keep one")
    if len(files) > 1:
        raise MapError(src, "guideinit", f"several sidecar files: {', '.join(map(str, files))}")
    if embedded is not None:
        if not isinstance(embedded, Mapping):
            raise MapError(src, "guideinit", f"expected a mapping, got {type(embedded).__name__}")
        return src, embedded
    if not files:
        raise MapError(
            src,
            "guideinit",
            f"no entrances/destinations: add a 'guideinit:' key or a file "
            f"{yaml_path.stem}{SIDECAR_SUFFIXES[0]} next to the YAML",
        )
    side = files[0]
    data = read_json(side) if side.suffix == ".json" else _read_yaml(side, str(side))
    if not isinstance(data, Mapping):
        raise MapError(str(side), "file", f"expected a mapping, got {type(data).__name__}")
    return str(side), data


# --------------------------------------------------------------------------- image


def read_pgm(path: str | os.PathLike[str]) -> tuple[np.ndarray, int]:
    """Read a PGM (P5 binary or P2 ascii) as ``(pixels[row, col], maxval)``; row 0 is the top."""
    src = str(path)
    try:
        raw = Path(path).read_bytes()
    except OSError as exc:
        raise MapError(src, "image", f"cannot read: {exc}") from exc
    tokens: list[bytes] = []
    pos = 0
    while len(tokens) < 4:
        while pos < len(raw) and (raw[pos] in _WHITESPACE or raw[pos] == ord("#")):
            if raw[pos] == ord("#"):
                end = raw.find(b"\n", pos)
                pos = len(raw) if end < 0 else end
            pos += 1
        start = pos
        while pos < len(raw) and raw[pos] not in _WHITESPACE and raw[pos] != ord("#"):
            pos += 1
        if start == pos:
            raise MapError(src, "image", "truncated PGM header")
        tokens.append(raw[start:pos])
    magic = tokens[0].decode("ascii", "replace")
    if magic not in ("P5", "P2"):
        raise MapError(src, "image", f"unsupported image type {magic!r}: need a PGM (P5 or P2)")
    try:
        width, height, maxval = (int(t) for t in tokens[1:])
    except ValueError as exc:
        raise MapError(src, "image", f"bad PGM header {tokens!r}") from exc
    if width <= 0 or height <= 0 or not 0 < maxval < 65536:
        raise MapError(src, "image", f"bad PGM size {width}x{height} or maxval {maxval}")
    count = width * height
    if magic == "P5":
        dtype = np.dtype(np.uint8) if maxval < 256 else np.dtype(">u2")
        data = raw[pos + 1 : pos + 1 + count * dtype.itemsize]
        if len(data) < count * dtype.itemsize:
            raise MapError(src, "image", f"truncated PGM data: need {count} pixels")
        pixels = np.frombuffer(data, dtype=dtype).astype(np.int64)
    else:
        body = re.sub(rb"#[^\n]*", b" ", raw[pos:])
        try:
            pixels = np.array([int(t) for t in body.split()], dtype=np.int64)
        except ValueError as exc:
            raise MapError(src, "image", "P2 pixel data must be integers") from exc
        if pixels.size != count:
            raise MapError(src, "image", f"P2 data has {pixels.size} values, expected {count}")
    if pixels.size and (pixels.min() < 0 or pixels.max() > maxval):
        raise MapError(src, "image", f"pixel values outside 0..{maxval}")
    return pixels.reshape(height, width), maxval


def free_mask(
    pixels: np.ndarray, maxval: int, *, negate: bool, free_thresh: float, mode: str = "trinary"
) -> np.ndarray:
    """Walkable pixels by the map_server rule: free iff occupancy p < free_thresh.

    ``p = (maxval - v) / maxval``, or ``v / maxval`` when negated; in raw mode, free iff v == 0.
    Occupied and unknown pixels are both not walkable, so occupied_thresh does not matter here.
    """
    if mode == "raw":
        return np.asarray(pixels == 0)
    value = pixels.astype(np.float64)
    p = value / maxval if negate else (maxval - value) / maxval
    return np.asarray(p < free_thresh)


def free_region(mask: np.ndarray, resolution: float, origin: tuple[float, float]) -> Any:
    """Union of the free pixels; ``origin`` is the lower-left corner of the bottom-left pixel.

    Runs of free pixels per row merge over consecutive rows with the same span before the union.
    """
    if not mask.any():
        return Polygon()
    height, width = mask.shape
    padded = np.zeros((height, width + 2), dtype=np.int8)
    padded[:, 1:-1] = mask
    step = np.diff(padded, axis=1)
    rows, starts = np.nonzero(step == 1)
    _, ends = np.nonzero(step == -1)
    order = np.lexsort((rows, ends, starts))
    rows, starts, ends = rows[order], starts[order], ends[order]
    new = np.ones(rows.size, dtype=bool)
    new[1:] = (starts[1:] != starts[:-1]) | (ends[1:] != ends[:-1]) | (rows[1:] != rows[:-1] + 1)
    first = np.flatnonzero(new)
    last = np.append(first[1:] - 1, rows.size - 1)
    xs = origin[0] + np.arange(width + 1) * resolution
    ys = origin[1] + np.arange(height + 1) * resolution  # ys[k]: k pixels up from the bottom edge
    boxes = shapely.box(
        xs[starts[first]], ys[height - 1 - rows[last]], xs[ends[first]], ys[height - rows[first]]
    )
    return shapely.union_all(boxes)


def _entrance_component(region: Any, places: Places, src: str) -> Polygon:
    """The connected free region that holds every entrance (the largest one if there are none)."""
    parts = list(shapely.get_parts(region))
    if not places.entrances:
        return max(parts, key=lambda g: g.area)
    chosen: list[int] = []
    for i, e in enumerate(places.entrances):
        dist = shapely.distance(parts, Point(e.position))
        k = int(np.argmin(dist))
        if dist[k] > BOUNDARY_TOLERANCE:
            raise MapError(
                src,
                f"entrances[{i}].position",
                f"entrance {e.name!r} at ({e.position[0]:.3f}, {e.position[1]:.3f}) is not on the "
                f"free-space boundary: {dist[k]:.3f} m from the nearest free pixel "
                f"(at most {BOUNDARY_TOLERANCE} m allowed)",
            )
        chosen.append(k)
    for i, k in enumerate(chosen):
        if k != chosen[0]:
            raise MapError(
                src,
                f"entrances[{i}]",
                f"entrance {places.entrances[i].name!r} lies in a different connected free region "
                f"of the occupancy map than entrance {places.entrances[0].name!r}",
            )
    return parts[chosen[0]]
