"""The benchmark's policy names: the scripted agents of :mod:`baselines` and learned ones.

The harness is the one place that knows both the scripted agents and the learned initiators, so
its registry, :data:`POLICIES`, is ``baselines.SCRIPTED`` extended by ``ppo`` (a model trained
with ``train.py``: ``ppo:PATH.zip``, or ``ppo:II`` for a shipped one); ``baselines`` itself is
left without it, and an agent registered there later is a policy here too. The learned agent
needs torch, so it is given by path and imported on first use.
"""

from __future__ import annotations

from baselines import SCRIPTED

__all__ = ["POLICIES", "agent_class", "make", "names"]

POLICIES = SCRIPTED.extended({"ppo": "agents.learned:LearnedAgent"})
make = POLICIES.make
names = POLICIES.names
agent_class = POLICIES.agent_class
