"""The PettingZoo ParallelEnv: several robots share one building and its visitors.

| | |
|---|---|
| Import | `guide_env.parallel_env(domain="II", n_robots=2)` |
| API | Parallel (`pettingzoo.ParallelEnv`), metadata name `guide_init_<version>` |
| Agents | `agents = ["robot_0", ..., "robot_{n_robots - 1}"]` |
| Agents count | `n_robots` (default 2), fixed for the episode |
| Action shape | `Discrete(n_slots + W + 2)` per agent (W waiting points, 0 by default) |
| Observation shape | `Box(-1, 1, (5 + n_slots * (9 + 2G),), float32)` per agent |

## Agents

Each robot is an agent with its own task-switch state (available, switching, guiding); all
share the crowd, the tracker and the belief. They decide together every 1.5 s, applied in index
order: if two pick the same pedestrian, the lower index gets it and the other's action is an
invalid no-op (``infos[agent]["invalid_action"]``). With one robot, the episode is the
Gymnasium environment's for the same seed.

## Action and observation spaces

Those of :class:`guide_env.envs.single.GuidanceInitiationEnv` (its docstring has the tables):
``0`` keep course, ``1 .. n_slots`` initiate guidance to that slot's pedestrian, then one action
per waiting point (``waiting="points"``), the last abort; five robot features (this agent's own
mode, time left in its service, episode time) then the slots, which every agent sees alike
(``is_target`` marks this agent's target).
``infos[agent]["action_mask"]`` (``np.int8``) and :meth:`GuidanceParallelEnv.action_mask`
(bool) give each agent's valid actions. ``observation_space(agent)`` and
``action_space(agent)`` return the same object at every call.

## Rewards

Per agent and decision: the pedestrian seconds saved by the services this robot completed in it
(a visitor who declined its offer loses its stop) minus ``kappa`` times this robot's deployed
seconds (``infos[agent]["reward_terms"]``). Summed
over agents and decisions, the rewards are the episode's net value.

With ``choices_only=True`` a step runs the decision, then keeps course for every robot through
the decisions at which no robot has a choice (each busy, or available with no pedestrian it may
offer guidance), until some robot has one or the episode ends; a reset likewise, handing over
the last decision even without a choice. Each agent's reward is the sum of its rewards over
those decisions, and ``infos[agent]["skipped_decisions"]`` counts them. Agents without a choice
in a step are still asked for an action: their mask offers keeping course (and abort, while
switching). With one robot, the episode is the Gymnasium environment's in the same mode.

## Episode end

Every agent terminates at the same step, after the last decision (667 at the defaults: 1000 s);
services under way are carried through and paid in that step's rewards. Nothing is truncated.
``infos[agent]["metrics"]`` then holds the team's episode report (docs/MODEL.md section 6), and
``agents`` becomes empty.

## Arguments

``domain`` (``"I"``, ``"II"``, ``"III"``, a map file, a ``MapSpec`` or a ``Domain``), ``n_robots``
(2), ``n_slots`` (24), ``choices_only`` (``False``), ``render_mode`` (``None``, ``"rgb_array"``
or ``"human"``: a live window, the ``render`` extra), ``version`` (``"v1"``; ``"v0"`` runs the
first release, as the Gymnasium ids of that version do: :mod:`guide_env.versions`), ``config``
(a whole ``guide_env.config.Config``, whose version fields the ``version``'s override) and any
field of ``Config`` (docs/MODEL.md section 9), which overrides both.
``reset(seed=...)`` seeds the generator that draws each episode's seed
(``infos[agent]["episode_seed"]``);
``reset(options={"episode_seed": s})`` runs episode ``s`` itself, the one ``evaluate.py`` runs
as seed ``s``.
"""

from __future__ import annotations

import os
from typing import Any, ClassVar

import numpy as np
from gymnasium import spaces
from gymnasium.utils import seeding
from pettingzoo import ParallelEnv

from guide_env.build import build_world
from guide_env.config import Config
from guide_env.domain import Domain
from guide_env.envs.codec import ObservationCodec
from guide_env.envs.rendering import Screens
from guide_env.envs.reset_options import episode_seed
from guide_env.envs.single import choice_step_info
from guide_env.maps.model import MapSpec
from guide_env.versions import LATEST, version_fields
from guide_env.world import DEFAULT_SLOTS


class GuidanceParallelEnv(ParallelEnv):
    metadata: ClassVar[dict[str, Any]] = {
        "render_modes": ["rgb_array", "human"],
        "name": f"guide_init_{LATEST}",
        "render_fps": 4,
    }

    def __init__(
        self,
        domain: str | os.PathLike[str] | Domain | MapSpec = "II",
        n_robots: int = 2,
        n_slots: int = DEFAULT_SLOTS,
        render_mode: str | None = None,
        version: str = LATEST,
        config: Config | None = None,
        choices_only: bool = False,
        **overrides: Any,
    ) -> None:
        self.choices_only = bool(choices_only)
        self._screens = Screens(
            render_mode, self.metadata["render_modes"], self.metadata["render_fps"]
        )
        overrides = {**version_fields(version), **overrides}
        self.metadata = {**self.metadata, "name": f"guide_init_{version}"}
        self.world = build_world(domain, n_robots, n_slots, config, **overrides)
        self.config = self.world.config
        self.codec = ObservationCodec(
            self.world.geometry, self.config, n_slots, n_waits=self.world.n_waits
        )
        self.possible_agents = [f"robot_{i}" for i in range(n_robots)]
        self.agents: list[str] = []
        # One space object per agent, returned on every call (PettingZoo's convention).
        self._observation_spaces = {a: self.codec.observation_space for a in self.possible_agents}
        self._action_spaces = {a: self.codec.action_space for a in self.possible_agents}
        self.render_mode = render_mode
        self._np_random, _ = seeding.np_random(None)
        self._started = False

    def observation_space(self, agent: str) -> spaces.Box:
        return self._observation_spaces[agent]

    def action_space(self, agent: str) -> spaces.Discrete:
        return self._action_spaces[agent]

    def _observations(self) -> dict[str, np.ndarray]:
        return {
            a: self.codec.encode(self.world.view(i)) for i, a in enumerate(self.possible_agents)
        }

    def _mask(self, i: int) -> np.ndarray:
        return self.world.view(i).action_mask.astype(np.int8)  # the dtype Discrete.sample takes

    def reset(
        self, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[dict[str, np.ndarray], dict[str, dict]]:
        if seed is not None:
            self._np_random, _ = seeding.np_random(seed)
        seed_of_episode = episode_seed(self._np_random, options)
        self.world.reset(seed_of_episode)
        self._started = True
        self.agents = list(self.possible_agents)
        first: dict[str, Any] = {"episode_seed": seed_of_episode}
        if self.choices_only:  # the last decision is handed over even if it offers no choice
            first["skipped_decisions"] = self.world.keep_course(self.world.n_decisions - 1)[0]
        infos = {a: {**first, "action_mask": self._mask(i)} for i, a in enumerate(self.agents)}
        if self._screens.live:
            self.render()
        return self._observations(), infos

    def step(self, actions: dict[str, Any]) -> tuple[dict, dict, dict, dict, dict]:
        if not self.agents:
            raise RuntimeError(
                "the episode has ended: call reset()" if self._started else "call reset() first"
            )
        unknown = sorted(set(actions) - set(self.possible_agents))
        if unknown:
            raise ValueError(f"no such agents: {unknown}; the agents are {self.possible_agents}")
        decoded = [
            self.codec.decode(actions.get(a, 0), self.world.view(i).slots)
            for i, a in enumerate(self.possible_agents)
        ]
        outcomes = self.world.decide(decoded)
        skipped, later = self.world.keep_course() if self.choices_only else (0, [])
        done, kappa = self.world.done, self.config.kappa
        rewards, infos = {}, {}
        for i, (agent, out) in enumerate(zip(self.possible_agents, outcomes, strict=True)):
            rewards[agent], infos[agent] = out.step_info(kappa)
            if self.choices_only:
                rewards[agent], infos[agent] = choice_step_info(
                    rewards[agent], infos[agent], skipped, [o[i] for o in later], kappa
                )
            infos[agent]["action_mask"] = self._mask(i)
            if done:
                infos[agent]["metrics"] = self.world.metrics()
        terminations = {a: done for a in self.possible_agents}
        truncations = {a: False for a in self.possible_agents}
        if done:
            self.agents = []
        if self._screens.live:
            self.render()
        return self._observations(), rewards, terminations, truncations, infos

    def action_mask(self, agent: str) -> np.ndarray:
        """Valid actions of ``agent`` now, as bools (a copy: the view's own is read-only)."""
        if not self._started:
            raise RuntimeError("call reset() before reading an agent's action mask")
        return self.world.view(self.possible_agents.index(agent)).action_mask.copy()

    def render(self) -> np.ndarray | None:
        frames = self._screens.draw([self.world], self._started)
        return None if frames is None else frames[0]

    def close(self) -> None:
        self._screens.close()


def parallel_env(**kwargs: Any) -> GuidanceParallelEnv:
    """PettingZoo convention: ``guide_env.parallel_env(domain="II", n_robots=2, ...)``."""
    return GuidanceParallelEnv(**kwargs)
