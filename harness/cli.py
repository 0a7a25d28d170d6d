"""What the command-line tools share: checks of their output folder and of world arguments,
made before any work so that a bad argument costs nothing and leaves nothing behind."""

from __future__ import annotations

import argparse
import os
import tempfile
from collections.abc import Sequence
from pathlib import Path

from guide_env.config import (
    OBSERVATION_MODELS,
    ROBOT_MOTIONS,
    SENSINGS,
    WAITINGS,
    Config,
    ConfigError,
)
from guide_env.domain import Domain, parse_domain, parse_domains
from guide_env.versions import LATEST, VERSIONS, version_fields

WORLD_ARGUMENTS = {
    "duration": "--duration",
    "inflow": "--inflow",
    "inflow_max": "--inflow-max",
    "kappa": "--kappa",
    "acceptance": "--acceptance",
    "refusal_stop": "--refusal-stop",
    "robot_motion": "--robot-motion",
    "robot_speed": "--robot-speed",
    "drive_prep": "--drive-prep",
    "reach": "--reach",
    "approach_limit": "--approach-limit",
    "sensing": "--sensing",
    "sensor_range": "--sensor-range",
    "sensor_fov": "--sensor-fov",
    "waiting": "--waiting",
}
"""``Config`` fields that ``evaluate.py`` and ``train.py`` take as arguments."""


class ArgumentError(ValueError):
    """A command-line argument cannot be used; the message names it and its value."""


def command_name(prog: str) -> str:
    """How a command's messages name it: a checkout's script by its file (``python evaluate.py``
    says ``evaluate.py``), any other by its whole name (``guideinit evaluate``)."""
    return prog.removeprefix("python ") if prog.endswith(".py") else prog


def check_out(out: Path, argument: str = "--out") -> None:
    """Refuse an output folder that is a file, lies below one, or cannot be written, without
    creating anything: the nearest existing folder on its path must take a new entry (tried
    with a temporary folder that is removed again, which also holds for root and read-only
    file systems, where permission bits tell nothing)."""
    if os.path.lexists(out) and not out.is_dir():
        raise ArgumentError(f"argument {argument}: {out} exists and is not a folder")
    base = out.absolute()
    while not os.path.lexists(base):
        base = base.parent
    if not base.is_dir():
        raise ArgumentError(f"argument {argument}: cannot create {out}: {base} is not a folder")
    try:
        os.rmdir(tempfile.mkdtemp(prefix=".write-check-", dir=base))
    except OSError as exc:
        raise ArgumentError(
            f"argument {argument}: cannot create {out}: nothing can be created in {base} "
            f"({exc.strerror or exc})"
        ) from exc


def add_env_version(parser: argparse.ArgumentParser) -> None:
    """The ``--env-version`` argument: which version of the environment ids a run reproduces."""
    parser.add_argument(
        "--env-version",
        choices=list(VERSIONS),
        default=LATEST,
        help=f"the environment's version (default {LATEST}; v0: the first release, the robot "
        "staying through each guidance): see guide_env.versions",
    )


def add_observation_model(parser: argparse.ArgumentParser) -> None:
    """The ``--observation-model`` argument: how the robot's belief is formed."""
    parser.add_argument(
        "--observation-model",
        choices=list(OBSERVATION_MODELS),
        default="model",
        help="how the robot's belief scores tracks: the pedestrian model's own likelihood "
        "(default) or the paper's straight/turn detector windows; oracle, a diagnostic: each "
        "pedestrian's true destination and certainty (an upper bound, not a perception)",
    )


_DEFAULT = Config()
# the world options beyond the paper's setting: (field, type, help)
WORLD_OPTIONS = (
    (
        "acceptance",
        float,
        "the chance that a visitor accepts an offer (default 1: everyone does); one who "
        "declines stands --refusal-stop seconds, then walks on",
    ),
    ("refusal_stop", float, "[s] how long a visitor who declines an offer stands (default 3)"),
    (
        "robot_motion",
        str,
        "lump: a switch takes the paper's 20 s wherever the visitor is (default); drive: the "
        "robot prepares --drive-prep seconds, then drives to the visitor at --robot-speed",
    ),
    ("robot_speed", float, "[m/s] a driving robot's speed (default 1)"),
    ("drive_prep", float, "[s] a driving switch's preparation before it moves off (default 2)"),
    ("reach", float, "[m] the robot speaks to a visitor this close and in sight (default 1.5)"),
    ("approach_limit", float, "[s] a drive that has not reached its visitor fails (default 60)"),
    (
        "sensing",
        str,
        "global: the robot tracks everyone in the building (default, the paper's); "
        "line_of_sight: only whom its sensor sees (needs --robot-motion drive)",
    ),
    ("sensor_range", float, "[m] farthest the sensor sees (default 10)"),
    ("sensor_fov", float, "[rad] the sensor's full field of view (default 4.712: 270 degrees)"),
    (
        "waiting",
        str,
        "in_place: an available robot stays where it is (default); points: it may be sent to "
        "the map's waiting points, and the scripted agents send it by their waiting rule "
        "(needs --robot-motion drive)",
    ),
)


def add_episode_world(parser: argparse.ArgumentParser) -> None:
    """``--inflow``, ``--duration`` and ``--kappa`` of a command that runs one world (a replay,
    a dataset): the world's fields that the paper's setting varies."""
    parser.add_argument("--inflow", type=float, default=0.05, help="[1/s] (default 0.05)")
    parser.add_argument("--duration", type=float, default=1000.0, help="[s] arrival window")
    parser.add_argument("--kappa", type=float, default=0.0, help="weight of deployed time")


def add_world_options(parser: argparse.ArgumentParser) -> None:
    """The world's options beyond the paper's setting (:data:`WORLD_OPTIONS`): how visitors
    answer the robot's offers, whether the robot drives to them, what its sensor sees and where
    it waits."""
    for field, kind, text in WORLD_OPTIONS:
        options = {"robot_motion": ROBOT_MOTIONS, "sensing": SENSINGS, "waiting": WAITINGS}.get(
            field
        )
        extra = {"choices": list(options)} if options else {}
        parser.add_argument(
            WORLD_ARGUMENTS[field], type=kind, default=getattr(_DEFAULT, field), help=text, **extra
        )


def world_options(args: argparse.Namespace) -> dict[str, float | str]:
    """The ``Config`` fields of :func:`add_world_options`' arguments."""
    return {field: getattr(args, field) for field, _, _ in WORLD_OPTIONS}


def world_arguments(args: argparse.Namespace) -> str:
    """The world options given away from their defaults, as command-line arguments (for a
    command that should run in the same world)."""
    given = world_options(args)
    return "".join(
        f" {WORLD_ARGUMENTS[f]} {v}" for f, v in given.items() if v != getattr(_DEFAULT, f)
    )


def check_world(version: str = LATEST, **overrides: object) -> Config:
    """The world ``Config`` of env ``version`` with these overrides; a bad field raises
    :class:`ArgumentError` naming the command-line argument it came from (``Config`` is the one
    judge of values)."""
    try:
        return Config().replace(**version_fields(version), **overrides)
    except ConfigError as exc:
        raise ArgumentError(config_message(exc)) from exc


def config_message(exc: ConfigError) -> str:
    """A ``ConfigError``'s message led by the arguments that set its fields, if any."""
    named = [WORLD_ARGUMENTS[f] for f in exc.fields if f in WORLD_ARGUMENTS]
    return f"argument {'/'.join(named)}: {exc}" if named else str(exc)


def check_domain(name: str, argument: str = "--domain") -> Domain:
    """The domain a command line's argument names; a malformed name raises
    :class:`ArgumentError` naming the argument."""
    try:
        return parse_domain(name)
    except ValueError as exc:
        raise ArgumentError(f"argument {argument}: {exc}") from exc


def check_maps(names: Sequence[str], argument: str = "--domain") -> tuple[Domain, ...]:
    """The maps named for a tool that runs single maps: built-in ids, ``all``, map files and
    generated maps (``procedural:KIND:SEED``); a family or a malformed name raises
    :class:`ArgumentError` naming the argument."""
    for name in names:
        if check_domain(name, argument).is_family:  # ("all" reads as a map file here)
            raise ArgumentError(
                f"argument {argument}: {name!r} is a family of generated buildings; "
                f"name one of its maps ({name}:SEED)"
            )
    return parse_domains(names, maps=1)
