"""The one agent interface (docs/MODEL.md section 5): scripted planners and learned policies alike.

An agent is built from the environment's *public model* only (the map, its precomputed geometry
and the config) and answers each decision from the :class:`~guide_env.view.RobotView` it is
handed. It never holds the world itself, so it cannot read a pedestrian's destination, route
knowledge or random stream (docs/MODEL.md section 4.1).
"""

from __future__ import annotations

import abc
from pathlib import Path
from typing import ClassVar

from baselines.waiting_rule import WaitingRule
from guide_env.config import Config
from guide_env.crowd.rng import TAG_AGENT, derive_key, seed_to_u64
from guide_env.geometry import Geometry
from guide_env.maps.model import MapSpec
from guide_env.view import RobotView
from guide_env.world import Action, GuidanceWorld


class Agent(abc.ABC):
    """Decides, for one robot, to keep course, initiate guidance to a pedestrian, or abort.

    Lifecycle: build once per world, :meth:`reset` at the start of every episode, then
    :meth:`act` once per decision with that decision's view.
    """

    name: ClassVar[str] = ""  # the registry name (``baselines.names()``)
    # The constructor keyword that ``"name:value"`` sets (``baselines.make``), if any.
    argument: ClassVar[str | None] = None

    def __init__(self, world: GuidanceWorld, seed: int = 0, robot: int = 0) -> None:
        if not 0 <= robot < world.n_robots:
            raise ValueError(f"robot must be in [0, {world.n_robots}), got {robot}")
        # Only the public model is kept: the world (and its hidden crowd state) is not.
        self.spec: MapSpec = world.spec
        self.geometry: Geometry = world.geometry
        self.config: Config = world.config
        self.robot = int(robot)
        self.seed = int(seed)  # the agent's own: its random draws, never the world's
        self.episode = 0
        self._waiting = WaitingRule(world.geometry, world.config) if world.n_waits else None

    @classmethod
    def argument_files(cls, value: str) -> list[Path]:
        """The files the agent runs from given an ``argument`` value ("" when none is given),
        e.g. a trained model, so a sweep can record exactly what it ran."""
        return []

    def reset(self, episode: int = 0) -> None:
        """Start an episode (``episode``: the world's episode seed)."""
        self.episode = int(episode)

    def stream_key(self) -> int:
        """The key of this episode's random stream of the agent, from (seed, episode, robot) and
        independent of the world's streams, so runs are reproducible per episode and robots
        draw apart."""
        key = derive_key(seed_to_u64(self.seed), TAG_AGENT, self.episode)
        if self.robot:  # a key as uint64: a Python int above 2**63 fits no int64 argument
            key = derive_key(seed_to_u64(key), TAG_AGENT, self.robot)
        return int(key)

    def idle(self, view: RobotView) -> Action:
        """What the robot does when it offers no guidance: keep course or, where it may be sent
        to wait, the waiting rule's choice (:mod:`baselines.waiting_rule`)."""
        return Action.keep() if self._waiting is None else self._waiting(view)

    @abc.abstractmethod
    def act(self, view: RobotView) -> Action:
        """The action for this decision, from this robot's view alone."""

    def __repr__(self) -> str:
        return f"{type(self).__name__}(seed={self.seed}, robot={self.robot})"
