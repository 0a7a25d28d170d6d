"""GuideInit: when and whom a service robot should offer wayfinding guidance.

Importing the package registers the Gymnasium ids ``GuideInit-DomainI-v1``,
``GuideInit-DomainII-v1``, ``GuideInit-DomainIII-v1`` and ``GuideInit-Custom-v1`` (pass
``domain="path/to/map.json"``), each with the native vector env of :mod:`guide_env.vector` for
``gym.make_vec``, and ``GuideInit-Procedural-v1`` (``kind=``, ``pool=``, ``seed=``: generated
buildings, :mod:`guide_env.procedural_env`); the same ids at ``-v0`` run the first release
(:mod:`guide_env.versions`). ``guide_env.parallel_env(...)`` builds the PettingZoo env.
"""

from __future__ import annotations

from typing import Any

from guide_env.numba_cache import use_source_keyed_cache

use_source_keyed_cache()  # before any kernel is defined

import gymnasium as gym  # noqa: E402

from guide_env.versions import VERSIONS, env_id  # noqa: E402

__version__ = "0.1.0"

_DOMAINS = {"DomainI": "I", "DomainII": "II", "DomainIII": "III", "Custom": None}
# every id of a single map, at every version, and the map it runs (None: ``domain=`` a file)
ENV_IDS = {env_id(name, v): domain for v in VERSIONS for name, domain in _DOMAINS.items()}
# the ids of pools of generated maps (guide_env.procedural_env), at every version
PROCEDURAL_IDS = tuple(env_id("Procedural", v) for v in VERSIONS)
PROCEDURAL_ID = env_id("Procedural")  # the newest
_ENTRY = "guide_env.env:GuidanceInitiationEnv"
_VECTOR_ENTRY = "guide_env.vector:make_vector_env"
_PROCEDURAL_ENTRY = "guide_env.procedural_env:ProceduralGuidanceEnv"
_PROCEDURAL_VECTOR_ENTRY = "guide_env.procedural_env:make_procedural_vector_env"
_POOL = {"kind": "corridors", "pool": 200, "seed": 0}  # a Procedural id's default pool


def register_envs() -> None:
    """Register every id once (safe to call again)."""
    for version, fields in VERSIONS.items():
        for name, domain in _DOMAINS.items():
            _register(env_id(name, version), _ENTRY, _VECTOR_ENTRY, {"domain": domain, **fields})
        kwargs = {**_POOL, **fields}
        _register(
            env_id("Procedural", version), _PROCEDURAL_ENTRY, _PROCEDURAL_VECTOR_ENTRY, kwargs
        )


def _register(ident: str, entry: str, vector_entry: str, kwargs: dict[str, Any]) -> None:
    if ident not in gym.registry:
        gym.register(id=ident, entry_point=entry, vector_entry_point=vector_entry, kwargs=kwargs)


def parallel_env(**kwargs: Any) -> Any:
    """The PettingZoo ParallelEnv (``guide_env.parallel.GuidanceParallelEnv``), imported lazily."""
    from guide_env.parallel import parallel_env as make

    return make(**kwargs)


register_envs()
