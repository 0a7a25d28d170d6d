"""The shipped models: which one ``ppo`` and ``ppo:I`` / ``ppo:II`` / ``ppo:III`` pick for a
world, by its map, the robot's body (how it moves, what it sees, where it waits) and whether it
has several robots."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from agents.model_file import (
    PRETRAINED_DIR,
    ModelFileError,
    read_description,
    refused,
    run_config,
)
from guide_env.config import Config, as_ran
from guide_env.domain import parse_domain

# the world fields a model's observations and actions depend on
BODY_FIELDS = ("robot_motion", "sensing", "waiting")
Body = tuple[str, str, str]
PAPER_BODY: Body = ("lump", "global", "in_place")
BODIES = {
    PAPER_BODY: "",
    ("drive", "global", "in_place"): "_drive",
    ("drive", "line_of_sight", "in_place"): "_see",
}
"""A shipped built-in domain's model file suffix per robot body (motion, sensing, waiting)."""
FLEET_SUFFIX = "_fleet"  # a shipped model trained with several robots: ppo's pick for fleets


def body_of(config: Config | dict[str, Any]) -> Body:
    """The robot's body in ``config`` (a ``Config`` or a saved one): its motion, sensing and
    waiting."""
    fields = as_ran(config) if isinstance(config, dict) else config.to_dict()
    return fields["robot_motion"], fields["sensing"], fields["waiting"]


def model_path(model: str, body: Body = PAPER_BODY, fleet: bool = False) -> Path:
    """The file a model argument names: a built-in domain id means its shipped model (the one
    trained with the robot's ``body``, :data:`BODIES`, where one was; for a ``fleet``, the one
    trained with several robots, where one was), a family of generated buildings
    (``procedural:KIND``) the shipped model trained on a pool of them."""
    named = parse_domain(model)
    if named.builtin is not None and not Path(model).exists():
        stem = f"domain_{named.builtin}"
        suffix = BODIES.get(body, "")
        names = [f"{stem}{suffix}{FLEET_SUFFIX}"] if fleet else []
        names += [f"{stem}{suffix}", stem]
        for name in names:
            if (path := PRETRAINED_DIR / f"{name}.zip").is_file():
                return path
        return PRETRAINED_DIR / f"{stem}.zip"
    if named.is_family:
        return PRETRAINED_DIR / f"procedural_{named.kind}.zip"
    return Path(model)


def shipped_model(map_hash: str, body: Body = PAPER_BODY, fleet: bool = False) -> Path:
    """The shipped model trained on the map with this content hash, with the robot's ``body``
    (:func:`body_of`: how it moves and what it sees); for a ``fleet``, the one trained with
    several robots where one was, else the one trained alone."""
    matches = []
    for path in sorted(PRETRAINED_DIR.glob("*.zip")):
        try:
            trained_on = read_description(path)["map_hash"]
        except ModelFileError as exc:
            raise refused(path, exc) from None
        if trained_on == map_hash and body_of(run_config(path).get("world_config", {})) == body:
            matches.append((path.stem.endswith(FLEET_SUFFIX), path))
    if matches:  # trained with several robots first for a fleet, trained alone first else
        return min(matches, key=lambda m: m[0] != fleet)[1]
    how = ", ".join(f"{f}={v!r}" for f, v in zip(BODY_FIELDS, body, strict=True))
    how = "" if body == PAPER_BODY else f" with {how}"
    raise ValueError(
        f"no shipped model was trained on this map{how}: name one, ppo:PATH.zip (see train.py)"
    )
