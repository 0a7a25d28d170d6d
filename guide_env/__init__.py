"""GuideInit: when and whom a service robot should offer wayfinding guidance.

Importing the package registers the Gymnasium ids ``GuideInit-DomainI-v0``,
``GuideInit-DomainII-v0``, ``GuideInit-DomainIII-v0`` and ``GuideInit-Custom-v0`` (pass
``domain="path/to/map.json"``), each with the native vector env of :mod:`guide_env.vector` for
``gym.make_vec``, and ``GuideInit-Procedural-v0`` (``kind=``, ``pool=``, ``seed=``: generated
buildings, :mod:`guide_env.procedural_env`); ``guide_env.parallel_env(...)`` builds the
PettingZoo env.
"""

from __future__ import annotations

from typing import Any

from guide_env.numba_cache import use_source_keyed_cache

use_source_keyed_cache()  # before any kernel is defined

import gymnasium as gym  # noqa: E402

__version__ = "0.1.0"

ENV_IDS = {
    "GuideInit-DomainI-v0": "I",
    "GuideInit-DomainII-v0": "II",
    "GuideInit-DomainIII-v0": "III",
    "GuideInit-Custom-v0": None,
}
_ENTRY = "guide_env.env:GuidanceInitiationEnv"
_VECTOR_ENTRY = "guide_env.vector:make_vector_env"
PROCEDURAL_ID = "GuideInit-Procedural-v0"  # a pool of generated maps (guide_env.procedural_env)
_PROCEDURAL_ENTRY = "guide_env.procedural_env:ProceduralGuidanceEnv"
_PROCEDURAL_VECTOR_ENTRY = "guide_env.procedural_env:make_procedural_vector_env"


def register_envs() -> None:
    """Register every id once (safe to call again)."""
    for env_id, domain in ENV_IDS.items():
        if env_id in gym.registry:
            continue
        gym.register(
            id=env_id,
            entry_point=_ENTRY,
            vector_entry_point=_VECTOR_ENTRY,
            kwargs={"domain": domain},
        )
    if PROCEDURAL_ID not in gym.registry:
        gym.register(id=PROCEDURAL_ID, entry_point=_PROCEDURAL_ENTRY,
                     vector_entry_point=_PROCEDURAL_VECTOR_ENTRY,
                     kwargs={"kind": "corridors", "pool": 200, "seed": 0})  # fmt: skip


def parallel_env(**kwargs: Any) -> Any:
    """The PettingZoo ParallelEnv (``guide_env.parallel.GuidanceParallelEnv``), imported lazily."""
    from guide_env.parallel import parallel_env as make

    return make(**kwargs)


register_envs()
