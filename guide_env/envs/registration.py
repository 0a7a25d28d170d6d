"""The Gymnasium ids: one per built-in domain, one for a map file and one for pools of generated
buildings, at every version of :mod:`guide_env.versions`, each with its native vector env for
``gym.make_vec``."""

from __future__ import annotations

from typing import Any

import gymnasium as gym

from guide_env.maps.builtin import BUILTIN_DOMAINS
from guide_env.versions import CUSTOM, PROCEDURAL, VERSIONS, env_id, env_name

_DOMAINS = {**{env_name(d): d for d in BUILTIN_DOMAINS}, CUSTOM: None}
# every id of a single map, at every version, and the map it runs (None: ``domain=`` a file)
ENV_IDS = {env_id(name, v): domain for v in VERSIONS for name, domain in _DOMAINS.items()}
# the ids of pools of generated maps (guide_env.envs.generated), at every version
PROCEDURAL_IDS = tuple(env_id(PROCEDURAL, v) for v in VERSIONS)
PROCEDURAL_ID = env_id(PROCEDURAL)  # the newest
_ENTRY = "guide_env.envs.single:GuidanceInitiationEnv"
_VECTOR_ENTRY = "guide_env.envs.vector:make_vector_env"
_PROCEDURAL_ENTRY = "guide_env.envs.generated:ProceduralGuidanceEnv"
_PROCEDURAL_VECTOR_ENTRY = "guide_env.envs.generated:make_procedural_vector_env"
_POOL = {"kind": "corridors", "pool": 200, "seed": 0}  # a Procedural id's default pool


def register_envs() -> None:
    """Register every id once (safe to call again)."""
    for version, fields in VERSIONS.items():
        for name, domain in _DOMAINS.items():
            _register(env_id(name, version), _ENTRY, _VECTOR_ENTRY, {"domain": domain, **fields})
        kwargs = {**_POOL, **fields}
        _register(env_id(PROCEDURAL, version), _PROCEDURAL_ENTRY, _PROCEDURAL_VECTOR_ENTRY, kwargs)


def _register(ident: str, entry: str, vector_entry: str, kwargs: dict[str, Any]) -> None:
    if ident not in gym.registry:
        gym.register(id=ident, entry_point=entry, vector_entry_point=vector_entry, kwargs=kwargs)
