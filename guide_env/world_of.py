"""The world behind whatever a caller holds: the world itself or an environment around it.

Beside the world rather than in the Gym adapter, so that the scripted agents and the drawing,
which stand below the adapters, can accept any of them without importing one.
"""

from __future__ import annotations

from typing import Any

from guide_env.world import GuidanceWorld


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
