"""Write a MapSpec in the documented JSON format (see docs/MAP_FORMAT.md)."""

from __future__ import annotations

import json
import math
import os
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from guide_env.maps.fields import heading_radians
from guide_env.maps.model import MapError, MapSpec
from guide_env.maps.parsing import FORMAT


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
    if spec.waiting_points:
        fields.append(("waiting_points", [_plain(p) for p in spec.waiting_points]))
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
                if heading_radians(candidate) == heading:
                    return candidate
                candidate = math.nextafter(candidate, direction)
    return deg
