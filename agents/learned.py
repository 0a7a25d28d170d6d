"""A trained policy as an agent: ``harness.policies.make("ppo:PATH.zip", env)`` or ``"ppo:II"``.

The agent sees what every agent sees, the robot's view: it encodes the view into the
environment's observation (:class:`guide_env.envs.codec.ObservationCodec`, the environment's own
encoding of the same view) and asks the policy, masked by the view's action mask. Like training
(:class:`agents.wrappers.ChoicesOnly`), it keeps course without asking while no pedestrian can be
offered guidance, and it never aborts. Decisions are the policy's most likely action, so
episodes are deterministic.

``ppo:I``, ``ppo:II`` and ``ppo:III`` name the models shipped in ``agents/pretrained/``; plain
``ppo`` picks the shipped model trained on the world's map, if there is one. In a world of
several robots both pick the model trained with a fleet (``train.py --robots N``, one policy
shared by its robots) where one is shipped, and the one trained alone otherwise. A model trained on
one map runs on that map only; one trained on a pool of generated buildings
(``train.py --domain procedural:KIND``) runs on any map with no more destinations than its
observations hold: ``ppo:procedural:rooms`` (and ``corridors``, ``open``) names the shipped one
of each kind.

The model file is read as data, never run (:mod:`agents.model_file`).
"""

from __future__ import annotations

import warnings
from pathlib import Path
from typing import ClassVar

import torch as th
from sb3_contrib.common.maskable.policies import MaskableActorCriticPolicy

from agents.model_file import PRETRAINED_DIR, load_model, run_config
from agents.shipped_models import BODIES, body_of, model_path, shipped_model
from agents.wrappers import has_choice
from baselines.agent import Agent
from guide_env.config import Config, as_ran
from guide_env.envs.codec import (
    BODY_FEATURES,
    ROBOT_FEATURES,
    SIGHT_FEATURES,
    SLOT_FEATURES,
    ObservationCodec,
)
from guide_env.versions import VERSION_FIELDS, version_of
from guide_env.view import RobotView
from guide_env.world import Action, GuidanceWorld


class LearnedAgent(Agent):
    """A PPO or MaskablePPO policy trained with ``train.py`` (``model``: its ``.zip`` file,
    ``I`` / ``II`` / ``III`` for the shipped ones, or "" for the shipped one of this map).

    With several robots, another robot's target is masked out, as in the environment."""

    name = "ppo"
    argument: ClassVar[str | None] = "model"

    def __init__(
        self, world: GuidanceWorld, seed: int = 0, robot: int = 0, model: str = ""
    ) -> None:
        super().__init__(world, seed=seed, robot=robot)
        body = body_of(world.config)
        map_hash = world.spec.content_hash()
        fleet = world.n_robots > 1  # a shipped model trained with several robots, where one is
        self.path = (
            model_path(model, body, fleet) if model else shipped_model(map_hash, body, fleet)
        )
        trained = load_model(self.path)
        self.policy = trained.policy
        self.masked = isinstance(self.policy, MaskableActorCriticPolicy)
        size = trained.description["observation_size"]
        n_slots = trained.description["policy_kwargs"].get("n_slots", world.n_slots)
        n_robot = len(ROBOT_FEATURES) + (len(BODY_FEATURES) if world.config.drives else 0)
        per_slot, extra = divmod(size - n_robot, max(int(n_slots), 1))
        # beliefs of a model trained on a pool of maps are padded to the pool's most destinations
        sight = len(SIGHT_FEATURES) if world.config.sensing == "line_of_sight" else 0
        n_destinations, odd = divmod(per_slot - len(SLOT_FEATURES) - sight, 2)
        if extra or odd or n_destinations < world.geometry.n_destinations:
            raise ValueError(
                f"{self.path} takes observations of size {size}, which do not fit this map "
                f"({world.geometry.n_destinations} destinations, {n_slots} observation slots)"
            )
        if n_slots != world.n_slots:
            raise ValueError(
                f"{self.path} was trained with {n_slots} observation slots, the world has "
                f"{world.n_slots}: build it with n_slots={n_slots}"
            )
        self.codec = ObservationCodec(
            world.geometry, world.config, n_slots, n_destinations, world.n_waits
        )
        if trained.description["n_actions"] != self.codec.n_actions:
            raise ValueError(
                f"{self.path} chooses among {trained.description['n_actions']} actions, this "
                f"world has {self.codec.n_actions} ({world.n_waits} waiting points): train a "
                f"model with waiting={world.config.waiting!r} (train.py --waiting)"
            )
        trained_on = trained.description["map_hash"]
        if trained_on is not None and trained_on != world.spec.content_hash():
            raise ValueError(
                f"{self.path} was trained on another map than {world.spec.name!r} (map hash "
                f"{trained_on}, this one {world.spec.content_hash()})"
            )
        _warn_of_another_version(self.path, world.config)

    @classmethod
    def argument_files(cls, value: str) -> list[Path]:
        # plain ``ppo`` picks among the shipped models by map: any of them may run; a built-in
        # domain's id names its model for the robot's body in the world it runs in
        if not value:
            return sorted(PRETRAINED_DIR.glob("*.zip"))
        paths = (model_path(value, body, fleet) for body in BODIES for fleet in (False, True))
        return list(dict.fromkeys(paths))

    def act(self, view: RobotView) -> Action:
        mask = view.action_mask
        if not has_choice(mask):  # also while busy: the mask then offers no pedestrian
            return Action.keep()
        obs = self.codec.encode(view)
        with th.no_grad():
            if self.masked:
                # a copy: torch wants arrays it may write, the view's mask is read-only
                action, _ = self.policy.predict(obs, deterministic=True, action_masks=mask.copy())
            else:
                action, _ = self.policy.predict(obs, deterministic=True)
        return self.codec.decode(int(action), view.slots)

    def __repr__(self) -> str:
        return f"LearnedAgent(model={str(self.path)!r})"


def _warn_of_another_version(path: Path, config: Config) -> None:
    """A model trained on another version of the environment still runs (its observations
    fit), but what it learned may not hold: say so, naming the fields that differ."""
    saved = run_config(path).get("world_config")
    if not isinstance(saved, dict):
        return  # no run configuration beside the model: nothing to compare
    trained = as_ran(saved)
    differ = sorted(f for f in VERSION_FIELDS if trained.get(f) != getattr(config, f))
    if differ:
        ran = ", ".join(f"{f}={trained.get(f)!r}" for f in differ)
        now = ", ".join(f"{f}={getattr(config, f)!r}" for f in differ)
        then, here = version_of(trained) or "none", version_of(config) or "none"
        warnings.warn(
            f"{path} was trained with {ran} (env version {then}); this world has {now} (env "
            f"version {here}): what it learned may not hold here",
            stacklevel=3,
        )
