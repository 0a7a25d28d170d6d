"""Scripted agents behind one interface: ``baselines.make(name, env)``, ``baselines.names()``.

Registered here: ``keep`` (never guides), ``now`` (pi-Now), ``uncertainty``
(pi-UncertaintyDetect); ``baselines.value`` registers the value-based planners ``v0`` (pi-V0)
and ``vt`` (pi-Vt). Learned initiators (``ppo:...``) are registered by the harness
(:mod:`harness.policies`), which knows both these agents and the trained ones.
"""

from __future__ import annotations

from baselines.agent import Agent
from baselines.registry import agent_class, make, names, register, world_of
from baselines.runner import run_episode
from baselines.simple import KeepAgent, NowAgent, UncertaintyAgent

__all__ = [
    "Agent",
    "KeepAgent",
    "NowAgent",
    "UncertaintyAgent",
    "agent_class",
    "make",
    "names",
    "register",
    "run_episode",
    "world_of",
]

register("keep", KeepAgent)
register("now", NowAgent)
register("uncertainty", UncertaintyAgent)

import baselines.value  # noqa: E402, F401 - registers v0 and vt (it imports this package)
