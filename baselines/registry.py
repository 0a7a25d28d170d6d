"""Agents by name: ``make("now", env)`` builds any registered agent for an environment or world.

Modules that define agents register them at import (``register("v0", ValueAgent)``); the names
keep registration order, so tables and benchmarks list agents in a stable order.
"""

from __future__ import annotations

from typing import Any

from baselines.agent import Agent
from guide_env.world import GuidanceWorld

_REGISTRY: dict[str, type[Agent]] = {}


def register(name: str, cls: type[Agent]) -> None:
    """Register ``cls`` under ``name``. Registering the same class again (or its re-import after
    a module reload) is a no-op; giving a taken name to another class is an error."""
    if not (isinstance(cls, type) and issubclass(cls, Agent)):
        raise TypeError(f"an agent class must subclass baselines.Agent, got {cls!r}")
    old = _REGISTRY.get(name)
    if old is not None and (old.__module__, old.__qualname__) != (cls.__module__, cls.__qualname__):
        raise ValueError(f"agent name {name!r} is already registered to {old.__qualname__}")
    _REGISTRY[name] = cls


def names() -> list[str]:
    """Registered agent names, in registration order."""
    return list(_REGISTRY)


def world_of(env_or_world: Any) -> GuidanceWorld:
    """The world behind a GuidanceWorld, a (possibly wrapped) Gymnasium env or a ParallelEnv."""
    if isinstance(env_or_world, GuidanceWorld):
        return env_or_world
    base = getattr(env_or_world, "unwrapped", env_or_world)
    world = getattr(base, "world", None)
    if not isinstance(world, GuidanceWorld):
        raise TypeError(
            "expected a GuidanceWorld, a GuidanceInitiationEnv (possibly wrapped) or a "
            f"GuidanceParallelEnv, got {type(env_or_world).__name__}"
        )
    return world


def make(name: str, env_or_world: Any, seed: int = 0, **params: Any) -> Agent:
    """Build the agent registered as ``name`` for this environment's world; ``params`` go to its
    constructor (e.g. ``robot=1``, ``threshold=0.95``)."""
    cls = _REGISTRY.get(name)
    if cls is None:
        raise ValueError(f"unknown agent {name!r}; registered agents: {', '.join(names())}")
    return cls(world_of(env_or_world), seed=seed, **params)
