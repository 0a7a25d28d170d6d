"""Gymnasium wrappers that turn the environment into a learning problem.

- :class:`EpisodeSeeds` runs the episodes of a given seed stream (see :mod:`agents.seeds`).
- :class:`ChoicesOnly` hands the learner only the decisions where it has a choice: while the
  robot is busy, or no pedestrian can be offered guidance, it keeps course on the learner's
  behalf and adds up the rewards. In the built-in domains at 0.05 arrivals/s about 30 of an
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
    """Whether some pedestrian can be offered guidance (action mask of the environment)."""
    return bool(mask[1:-1].any())


class ChoicesOnly(gym.Wrapper, gym.utils.RecordConstructorArgs):
    """Keeps course through forced decisions; rewards are summed and scaled by
    ``reward_scale`` (pedestrian seconds are large numbers for a value network)."""

    def __init__(self, env: gym.Env, reward_scale: float = 1.0) -> None:
        gym.utils.RecordConstructorArgs.__init__(self, reward_scale=reward_scale)
        gym.Wrapper.__init__(self, env)
        if not reward_scale > 0:
            raise ValueError(f"reward_scale must be > 0, got {reward_scale!r}")
        self.reward_scale = float(reward_scale)

    def reset(self, **kwargs: Any) -> tuple[Any, dict[str, Any]]:
        obs, info = self.env.reset(**kwargs)
        world = self.env.unwrapped.world
        skipped = 0
        # A reset cannot end the episode: the last decision is handed over even if forced.
        while world.decision < world.n_decisions - 1 and not has_choice(self._mask()):
            obs, *_ = self.env.unwrapped.step(0)  # no service can have completed yet
            skipped += 1
        return obs, {**info, "skipped_decisions": skipped}

    def step(self, action: Any) -> tuple[Any, float, bool, bool, dict[str, Any]]:
        obs, reward, terminated, truncated, info = self.env.step(action)
        total, skipped = float(reward), 0
        base = self.env.unwrapped  # forced keep-course steps need no checking wrappers
        while not (terminated or truncated) and not has_choice(self._mask()):
            obs, reward, terminated, truncated, info = base.step(0)
            total += float(reward)
            skipped += 1
        info["skipped_decisions"] = skipped
        return obs, total * self.reward_scale, terminated, truncated, info

    def _mask(self) -> np.ndarray:
        return self.env.unwrapped.action_masks()

    def action_masks(self) -> np.ndarray:
        mask = self._mask().copy()
        mask[-1] = False  # learned initiators never abort
        return mask
