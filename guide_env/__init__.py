"""GuideInit: when and whom a service robot should offer wayfinding guidance.

Importing the package registers the Gymnasium ids ``GuideInit-DomainI-v1``,
``GuideInit-DomainII-v1``, ``GuideInit-DomainIII-v1`` and ``GuideInit-Custom-v1`` (pass
``domain="path/to/map.json"``), each with the native vector env of :mod:`guide_env.envs.vector` for
``gym.make_vec``, and ``GuideInit-Procedural-v1`` (``kind=``, ``pool=``, ``seed=``: generated
buildings, :mod:`guide_env.envs.generated`); the same ids at ``-v0`` run the first release
(:mod:`guide_env.versions`). ``guide_env.parallel_env(...)`` builds the PettingZoo env.
"""

from __future__ import annotations

from typing import Any

from guide_env.numba_cache import use_source_keyed_cache

use_source_keyed_cache()  # before any kernel is defined

from guide_env.envs.registration import (  # noqa: E402
    ENV_IDS,
    PROCEDURAL_ID,
    PROCEDURAL_IDS,
    register_envs,
)

__version__ = "0.1.0"
__all__ = ["ENV_IDS", "PROCEDURAL_ID", "PROCEDURAL_IDS", "parallel_env", "register_envs"]


def parallel_env(**kwargs: Any) -> Any:
    """The PettingZoo ParallelEnv (:class:`guide_env.envs.parallel.GuidanceParallelEnv`), imported
    lazily."""
    from guide_env.envs.parallel import parallel_env as make

    return make(**kwargs)


register_envs()
