"""Gymnasium wrappers that turn the environment into a learning problem.

- :class:`EpisodeSeeds` runs the episodes of a given seed stream (see :mod:`agents.seeds`).
- :class:`ChoicesOnly` hands the learner only the decisions where it has a choice: while the
  robot is busy, or no pedestrian can be offered guidance, the environment keeps course on the
  learner's behalf and adds up the rewards (its ``choices_only`` mode, which the native vector
  env of :mod:`agents.vec_env` runs too). In the built-in domains at 0.05 arrivals/s about 30 of an
  episode's 667 decisions are choices, so every sample the learner gets is one that matters.
  Learned initiators never abort a switch, so abort is masked out.
  :class:`agents.learned.LearnedAgent` acts exactly so in evaluation.
"""

from __future__ import annotations

from collections.abc import Iterator
from typing import Any

import gymnasium as gym
import numpy as np


class EpisodeSeeds(gym.Wrapper):
    """Every reset runs the next episode of ``seeds`` (``info["episode_seed"]`` tells which)."""

    def __init__(self, env: gym.Env, seeds: Iterator[int]) -> None:
        super().__init__(env)
        self._seeds = seeds

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[Any, dict[str, Any]]:
        options = {**(options or {}), "episode_seed": next(self._seeds)}
        return self.env.reset(seed=seed, options=options)


def has_choice(mask: np.ndarray) -> bool:
    """Whether the environment's action mask allows more than keeping course and aborting: some
    pedestrian to offer guidance or some waiting point to move to."""
    return bool(mask[1:-1].any())


class ChoicesOnly(gym.Wrapper, gym.utils.RecordConstructorArgs):
    """The environment in its ``choices_only`` mode (forced decisions kept course through, their
    rewards summed: :meth:`guide_env.world.GuidanceWorld.advance_to_choice`), rewards scaled by
    ``reward_scale`` (pedestrian seconds are large numbers for a value network), abort masked."""

    def __init__(self, env: gym.Env, reward_scale: float = 1.0) -> None:
        gym.utils.RecordConstructorArgs.__init__(self, reward_scale=reward_scale)
        gym.Wrapper.__init__(self, env)
        if not reward_scale > 0:
            raise ValueError(f"reward_scale must be > 0, got {reward_scale!r}")
        self.reward_scale = float(reward_scale)
        env.unwrapped.choices_only = True

    def step(self, action: Any) -> tuple[Any, float, bool, bool, dict[str, Any]]:
        obs, reward, terminated, truncated, info = self.env.step(action)
        return obs, float(reward) * self.reward_scale, terminated, truncated, info

    def action_masks(self) -> np.ndarray:
        mask = self.env.unwrapped.action_masks()
        mask[-1] = False  # learned initiators never abort
        return mask
