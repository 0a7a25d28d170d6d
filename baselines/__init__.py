"""Scripted agents behind one interface: ``baselines.make(name, env)``, ``baselines.names()``.

:data:`SCRIPTED` lists them, in the order tables list them: ``keep`` (never guides), ``now``
(pi-Now), ``uncertainty`` (pi-UncertaintyDetect), and the value-based planners ``v0`` (pi-V0) and
``vt`` (pi-Vt). ``make``, ``names``, ``agent_class`` and ``register`` are its methods; an agent of
one's own registered here is seen by the harness too. Learned initiators (``ppo:...``) are added
by the harness (:mod:`harness.policies`, an extension of this registry that leaves it as it is),
which knows both these agents and the trained ones.
"""

from __future__ import annotations

from baselines.agent import Agent
from baselines.registry import Registry, world_of
from baselines.runner import run_episode
from baselines.simple import KeepAgent, NowAgent, UncertaintyAgent
from baselines.value import V0Agent, VtAgent

__all__ = [
    "SCRIPTED",
    "Agent",
    "KeepAgent",
    "NowAgent",
    "Registry",
    "UncertaintyAgent",
    "V0Agent",
    "VtAgent",
    "agent_class",
    "make",
    "names",
    "register",
    "run_episode",
    "world_of",
]

SCRIPTED = Registry(
    {
        "keep": KeepAgent,
        "now": NowAgent,
        "uncertainty": UncertaintyAgent,
        "v0": V0Agent,
        "vt": VtAgent,
    }
)
make = SCRIPTED.make
names = SCRIPTED.names
agent_class = SCRIPTED.agent_class
register = SCRIPTED.register
