"""Generated floor plans of three kinds of building: rooms, corridors and open areas.

``generate("corridors", seed=7)`` draws a plan from the kind's parameter ranges (the defaults
give the layouts that the calibration of generated buildings stretches, and redraws where they
cannot fit, so that most maps' unguided travel times fall in the paper's row for that kind:
``python -m harness.procedural_calibration --maps 100``) and returns it as a
validated :class:`~guide_env.maps.MapSpec`, which ``save_map`` writes as an ordinary map file.
The same kind, seed and parameters give the same plan in any process.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from typing import Any

import numpy as np

from guide_env.config import Config
from guide_env.maps.model import MapSpec
from guide_env.maps.parsing import map_from_dict
from guide_env.maps.procedural.corridors import CorridorsParams, generate_corridors
from guide_env.maps.procedural.open_area import OpenParams, generate_open
from guide_env.maps.procedural.plan import Plan
from guide_env.maps.procedural.rooms import RoomsParams, generate_rooms

KINDS: dict[str, tuple[type, Callable[..., Plan]]] = {
    "rooms": (RoomsParams, generate_rooms),
    "corridors": (CorridorsParams, generate_corridors),
    "open": (OpenParams, generate_open),
}
# the lengths a plan's ``scale`` stretches (door, wall and corridor widths stay as drawn)
SIZES = {
    "rooms": ("room_width", "room_depth"),
    "corridors": ("length", "network"),
    "open": ("hall_width", "hall_depth", "hallway_length", "corridor_length", "partition_length"),
}
REDRAWN = "layout draw"  # in the name of a plan drawn with ``draw`` > 0
_STREAM = {"rooms": 1, "corridors": 2, "open": 3}  # each kind's own random stream


def kind_params(kind: str, scale: float = 1.0, **overrides: Any) -> Any:
    """The parameter ranges of ``kind`` (its defaults, with ``overrides``), with its
    :data:`SIZES` multiplied by ``scale``, checked."""
    if kind not in KINDS:
        raise ValueError(f"unknown building kind {kind!r}; valid ones: {', '.join(KINDS)}")
    cls = KINDS[kind][0]
    names = {f.name for f in dataclasses.fields(cls)}
    unknown = sorted(set(overrides) - names)
    if unknown:
        raise ValueError(
            f"unknown {kind} parameter(s) {', '.join(map(repr, unknown))}; valid "
            f"ones: {', '.join(sorted(names))}"
        )
    if not (isinstance(scale, int | float) and 0.1 <= scale <= 10.0):
        raise ValueError(f"scale must be a number in [0.1, 10], got {scale!r}")
    params = cls(**overrides)
    if scale != 1.0:
        params = dataclasses.replace(
            params, **{f: tuple(v * scale for v in getattr(params, f)) for f in SIZES[kind]}
        )
    params.check()
    return params


def generate(
    kind: str,
    seed: int,
    config: Config | None = None,
    scale: float = 1.0,
    draw: int = 0,
    **overrides: Any,
) -> MapSpec:
    """Plan ``seed`` of ``kind`` (``"rooms"``, ``"corridors"`` or ``"open"``), validated
    against ``config``; ``overrides`` replace parameter ranges (see the kind's ``*Params``),
    and ``scale`` stretches the plan's lengths (the same layout, drawn from the same stream).
    ``draw`` > 0 draws another layout for the same seed (the calibration's redraws)."""
    for label, value in (("seed", seed), ("draw", draw)):
        if isinstance(value, bool) or not isinstance(value, int | np.integer) or value < 0:
            raise ValueError(f"{label} must be a non-negative integer, got {value!r}")
    params = kind_params(kind, scale, **overrides)
    entropy = [int(seed), _STREAM[kind]] + ([int(draw)] if draw else [])
    rng = np.random.default_rng(np.random.SeedSequence(entropy))
    name = f"procedural {kind} {seed}" + (f", {REDRAWN} {draw}" if draw else "")
    plan = KINDS[kind][1](params, rng, name)
    if scale != 1.0:
        plan.description += f"; lengths stretched x{scale:g}"
    return map_from_dict(plan.to_dict(), f"procedural:{kind}:{seed}", config)


__all__ = [
    "KINDS",
    "REDRAWN",
    "SIZES",
    "CorridorsParams",
    "OpenParams",
    "RoomsParams",
    "generate",
    "kind_params",
]
