"""Versions of the environment ids: what each one runs, so that a published number stays
reproducible (Gymnasium's rule: a change that can change results is a new version, and the old
one stays registered).

A version is a set of ``Config`` fields; every other field is at its default. The ids are
``GuideInit-<name>-<version>`` for the names of :data:`ENV_NAMES`.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from guide_env.config import FIRST_RELEASE, Config

VERSIONS: dict[str, dict[str, Any]] = {
    # the first release: the robot stays through the guidance, 40 s of its time per service
    "v0": dict(FIRST_RELEASE),
    # the paper's accounting: the robot's 20 s switch, the visitor's 20 s stand on its own
    "v1": {"robot_occupancy": "switch"},
}
LATEST = "v1"
VERSION_FIELDS = tuple(sorted({k for fields in VERSIONS.values() for k in fields}))
CUSTOM, PROCEDURAL = "Custom", "Procedural"  # the envs of any map (domain=) and of pools


def env_name(builtin: str | None = None, family: bool = False) -> str:
    """The name in the ids of the env that runs a domain: ``DomainII`` for a built-in one,
    ``Procedural`` for a family of generated buildings, ``Custom`` for any other map (given as
    ``domain=``)."""
    if builtin is not None:
        return f"Domain{builtin}"
    return PROCEDURAL if family else CUSTOM


ENV_NAMES = (env_name("I"), env_name("II"), env_name("III"), CUSTOM, PROCEDURAL)


def check_version(version: str) -> str:
    """``version`` if it is one of :data:`VERSIONS`, else a ``ValueError`` listing them."""
    if version not in VERSIONS:
        raise ValueError(f"env version must be one of {', '.join(VERSIONS)}, got {version!r}")
    return version


def version_fields(version: str) -> dict[str, Any]:
    """The ``Config`` fields that ``version`` sets (a copy)."""
    return dict(VERSIONS[check_version(version)])


def version_of(config: Config | Mapping[str, Any]) -> str | None:
    """The newest version whose fields ``config`` (a ``Config`` or its fields as a mapping)
    has, or None if it has no version's."""
    fields = config if isinstance(config, Mapping) else config.to_dict()
    for version in reversed(VERSIONS):
        if all(fields.get(k) == v for k, v in VERSIONS[version].items()):
            return version
    return None


def version_overrides(config: Config) -> dict[str, Any]:
    """The fields that set a version, as ``config`` has them: given with ``config=`` to an id,
    they keep the config's own values over the id's version."""
    return {k: getattr(config, k) for k in VERSION_FIELDS}


def env_id(name: str, version: str = LATEST) -> str:
    """The Gymnasium id of env ``name`` (one of :data:`ENV_NAMES`) at ``version``."""
    if name not in ENV_NAMES:
        raise ValueError(f"env name must be one of {', '.join(ENV_NAMES)}, got {name!r}")
    return f"GuideInit-{name}-{check_version(version)}"
