"""The benchmark's policy names: the scripted agents of :mod:`baselines` and learned ones.

The harness is the one place that knows both the scripted agents and the learned initiators, so
it is the one that registers ``ppo`` (a model trained with ``train.py``: ``ppo:PATH.zip``, or
``ppo:II`` for a shipped one) with the agents' registry. The learned agent needs torch, so it is
registered by path and imported on first use.
"""

from __future__ import annotations

from baselines import agent_class, make, names, register

__all__ = ["agent_class", "make", "names"]

register("ppo", "agents.learned:LearnedAgent")
