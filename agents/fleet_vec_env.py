"""Stable-Baselines3's ``VecEnv`` over fleets: every robot of every world is one environment
of a policy shared by all of them (parameter sharing).

:class:`FleetVecEnv` runs ``n_worlds`` PettingZoo environments
(:class:`~guide_env.envs.parallel.GuidanceParallelEnv`) of ``n_robots`` robots each, in their
``choices_only`` mode: SB3's env ``w * n_robots + k`` is robot ``k`` of world ``w``. A step
hands over the decisions at which some robot of a world has a choice; the world's other robots
are asked too, and their masks then offer keeping course only (abort is masked out, as for
every learned initiator), so those steps teach the value function and leave the policy as it
is. Each robot's reward is its own (the pedestrian time its services saved, less ``kappa``
times its deployed time), scaled by ``reward_scale``; a world's robots end their episodes
together, and the world is reset at once with the next seed of its stream (same-step
autoreset, the last observation in ``info["terminal_observation"]``).
"""

from __future__ import annotations

from collections.abc import Iterator, Sequence
from typing import Any

import numpy as np
from stable_baselines3.common.vec_env.base_vec_env import VecEnvStepReturn

from agents.settings import TrainSettings
from agents.vec_env import MaskedVecEnv
from guide_env.envs.parallel import GuidanceParallelEnv
from guide_env.versions import version_overrides


class FleetVecEnv(MaskedVecEnv):
    """SB3's view of the robots of ``len(worlds)`` choices-only PettingZoo environments, one
    stream of episode seeds per world (``seeds``)."""

    def __init__(
        self,
        worlds: Sequence[GuidanceParallelEnv],
        seeds: Sequence[Iterator[int]],
        reward_scale: float = 1.0,
    ) -> None:
        if not worlds or len(seeds) != len(worlds):
            raise ValueError(f"need one seed stream per world: {len(worlds)} worlds, {len(seeds)}")
        if not all(w.choices_only for w in worlds):
            raise ValueError("FleetVecEnv needs GuidanceParallelEnv(..., choices_only=True)")
        if not reward_scale > 0:
            raise ValueError(f"reward_scale must be > 0, got {reward_scale!r}")
        self.worlds, self.seeds = list(worlds), list(seeds)
        self.agents = worlds[0].possible_agents
        if any(w.possible_agents != self.agents for w in self.worlds):
            raise ValueError("every world of a FleetVecEnv needs the same robots")
        self.n_robots = len(self.agents)
        self.reward_scale = float(reward_scale)
        self.render_mode = None
        first = worlds[0]
        super().__init__(
            len(worlds) * self.n_robots,
            first.observation_space(self.agents[0]),
            first.action_space(self.agents[0]),
        )
        self._obs = np.zeros((self.num_envs, *self.observation_space.shape), dtype=np.float32)
        self._masks = np.zeros((self.num_envs, self.action_space.n), dtype=bool)
        self._actions: np.ndarray | None = None
        self.reset_infos: list[dict[str, Any]] = [{} for _ in range(self.num_envs)]

    def reset(self) -> np.ndarray:
        for w in range(len(self.worlds)):
            self._reset_world(w)
        self._reset_seeds()  # episodes come from the seed streams, not from seed()
        return self._obs.copy()

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = np.asarray(actions).reshape(len(self.worlds), self.n_robots)

    def step_wait(self) -> VecEnvStepReturn:
        if self._actions is None:
            raise RuntimeError("step_async() must come before step_wait()")
        rewards = np.zeros(self.num_envs, dtype=np.float32)
        dones = np.zeros(self.num_envs, dtype=bool)
        infos: list[dict[str, Any]] = [{} for _ in range(self.num_envs)]
        for w, (world, chosen) in enumerate(zip(self.worlds, self._actions, strict=True)):
            actions = {a: int(chosen[k]) for k, a in enumerate(self.agents)}
            obs, reward, ended, _, info = world.step(actions)
            rows = slice(w * self.n_robots, (w + 1) * self.n_robots)
            rewards[rows] = [reward[a] * self.reward_scale for a in self.agents]
            if not ended[self.agents[0]]:
                self._store(w, obs)
                continue
            dones[rows] = True
            for k, agent in enumerate(self.agents):
                infos[rows.start + k] = {
                    **info[agent],
                    "terminal_observation": obs[agent],
                    "TimeLimit.truncated": False,  # the episode's end is its last decision
                }
            self._reset_world(w)
        self._actions = None
        return self._obs.copy(), rewards, dones, infos

    def action_masks(self) -> np.ndarray:
        """(num_envs, n_actions) bool; abort is never offered (learned initiators do not abort)."""
        masks = self._masks.copy()
        masks[:, -1] = False
        return masks

    def close(self) -> None:
        for world in self.worlds:
            world.close()

    def get_images(self) -> Sequence[np.ndarray | None]:
        return [None] * self.num_envs

    def _reset_world(self, w: int) -> None:
        obs, info = self.worlds[w].reset(options={"episode_seed": next(self.seeds[w])})
        self._store(w, obs)
        for k, agent in enumerate(self.agents):
            self.reset_infos[w * self.n_robots + k] = info[agent]

    def _store(self, w: int, obs: dict[str, np.ndarray]) -> None:
        world = self.worlds[w]
        for k, agent in enumerate(self.agents):
            self._obs[w * self.n_robots + k] = obs[agent]
            self._masks[w * self.n_robots + k] = world.action_mask(agent)


def fleet_vec_env(
    settings: TrainSettings, reward_scale: float, seeds: Sequence[Iterator[int]]
) -> FleetVecEnv:
    """The robots of ``len(seeds)`` worlds of the run's map, ``settings.robots`` robots each,
    as one :class:`FleetVecEnv`."""
    worlds = [
        GuidanceParallelEnv(
            settings.parsed_domain,
            n_robots=settings.robots,
            choices_only=True,
            config=settings.world,
            **version_overrides(settings.world),  # the config's own version, not the latest's
        )
        for _ in seeds
    ]
    return FleetVecEnv(worlds, seeds, reward_scale)
