"""Building a world: its ``Config`` (defaults, a whole ``Config``, fields overridden) and its
map (any :class:`~guide_env.domain.Domain`, a domain name, or a :class:`MapSpec`)."""

from __future__ import annotations

import os

from guide_env.config import Config, ConfigError
from guide_env.domain import Domain, parse_domain
from guide_env.geometry import get_geometry
from guide_env.maps import validate
from guide_env.maps.model import MapSpec
from guide_env.world import DEFAULT_SLOTS, GuidanceWorld


def world_config(config: Config | None = None, **overrides: object) -> Config:
    """``config`` (default ``Config()``) with fields overridden; a bad field or value raises
    ``ConfigError``."""
    try:
        return (config if config is not None else Config()).replace(**overrides)
    except TypeError as exc:  # a field given a value of the wrong type
        raise ConfigError(str(exc)) from exc


def build_world(
    domain: Domain | MapSpec | str | os.PathLike[str],
    n_robots: int = 1,
    n_slots: int = DEFAULT_SLOTS,
    config: Config | None = None,
    **overrides: object,
) -> GuidanceWorld:
    """A world for a domain (a parsed :class:`Domain` or its name: a built-in id, a map file,
    a generated map ``procedural:KIND:SEED``) or a :class:`MapSpec`, in ``config`` (default
    ``Config()``) with fields overridden (``inflow=0.1``, ...)."""
    config = world_config(config, **overrides)
    if isinstance(domain, MapSpec):
        spec = domain
        validate(spec, config)  # checked against this config, as a loaded map is
    else:
        spec = parse_domain(domain).load(config)
    return GuidanceWorld(spec, get_geometry(spec, config), config, n_robots, n_slots)
