"""The flat observation and the discrete action: a plain encoding of the robot's view.

The observation holds the robot's state, then one block per observation slot of the view
(:attr:`~guide_env.view.RobotView.slots`): empty slots are zeros. The action names a slot, so an
action means the pedestrian in that slot of the view it answers; where the robot may be sent to
wait, the actions after the slots name the waiting points. The environment and a learned
agent encode the same view, so they see the same numbers.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from gymnasium import spaces

from guide_env.config import Config
from guide_env.envs.encoding import (
    BODY_FEATURES,
    ROBOT_FEATURES,
    SIGHT_FEATURES,
    SLOT_FEATURES,
    encode_rows,
    encode_world,
    encode_worlds,
)
from guide_env.geometry import Geometry
from guide_env.jit import compiled_for
from guide_env.view import RobotView
from guide_env.world import ABORT, INITIATE, KEEP, MOVE, Action, GuidanceWorld

__all__ = [
    "BODY_FEATURES",
    "MAX_SPEED",
    "ROBOT_FEATURES",
    "SIGHT_FEATURES",
    "SLOT_FEATURES",
    "ObservationCodec",
]

MAX_SPEED = 3.0  # [m/s] velocity features are clipped at this


class ObservationCodec:
    """Observations of views and the meaning of actions, from the public model (geometry and
    config) and the number of slots."""

    def __init__(
        self,
        geometry: Geometry,
        config: Config,
        n_slots: int,
        n_destinations: int | None = None,
        n_waits: int = 0,
    ) -> None:
        if n_slots < 1:
            raise ValueError(f"n_slots must be at least 1, got {n_slots}")
        if n_waits < 0:
            raise ValueError(f"n_waits must be at least 0, got {n_waits}")
        n_g = geometry.n_destinations if n_destinations is None else n_destinations
        if n_g < geometry.n_destinations:
            raise ValueError(
                f"n_destinations must be at least the map's "
                f"{geometry.n_destinations}, got {n_destinations}"
            )
        self.n_slots = n_slots
        self.n_waits = n_waits  # waiting points the actions name (0: the robot waits in place)
        self.n_actions = n_slots + n_waits + 2
        self.n_destinations = n_g  # belief entries per half: the map's, or a pool's most
        self.n_beliefs = 2 * n_g
        sight = len(SIGHT_FEATURES) if config.sensing == "line_of_sight" else 0
        self.slot_features = len(SLOT_FEATURES) + sight
        self.slot_size = self.slot_features + self.n_beliefs
        self.robot_size = len(ROBOT_FEATURES) + (len(BODY_FEATURES) if config.drives else 0)
        self.size = self.robot_size + n_slots * self.slot_size
        self._map_destinations = geometry.n_destinations
        # the compiled encoder for the arrays of the episode last encoded (see encode_world)
        self._encoder: Any = None
        self._encoder_of: tuple | None = None
        extent = np.array([geometry.nx, geometry.ny]) * geometry.cell_size
        # read by position in the compiled encoder
        self._consts = np.array(
            [
                geometry.origin[0],  # 0, 1: origin x, y
                geometry.origin[1],
                1 / extent[0],  # 2, 3: 1 / extent x, y
                1 / extent[1],
                config.dt / config.max_travel_time,  # 4: 1 / age limit in steps
                1.0 / MAX_SPEED,  # 5: 1 / speed limit
                config.dt,  # 6: [s]
                config.n_decisions,  # 7: decisions per episode
                # 8: steps of a switch (a drive's: its limit)
                config.approach_steps if config.drives else config.switch_steps,
                config.guide_steps,  # 9: steps of a guidance
                self.robot_size,  # 10: the robot's features (the first slot's offset)
                self.slot_features,  # 11: a slot's features before its belief
            ]
        )

    def __getstate__(self) -> dict:
        state = self.__dict__.copy()
        state["_encoder"] = state["_encoder_of"] = None  # machine code: resolved on first use
        return state

    @property
    def observation_space(self) -> spaces.Box:
        return spaces.Box(-1.0, 1.0, shape=(self.size,), dtype=np.float32)

    @property
    def action_space(self) -> spaces.Discrete:
        """0: keep course; 1 .. n_slots: initiate guidance to that slot; n_slots + 1 ..
        n_slots + n_waits: move to that waiting point; n_slots + n_waits + 1: abort."""
        return spaces.Discrete(self.n_actions)

    def encode(self, view: RobotView) -> np.ndarray:
        """The observation of ``view`` (a world's: every slot's pedestrian is one of its rows)."""
        if (
            view.slots.shape[0] != self.n_slots
            or view.pedestrians.belief.shape[1] != 2 * self._map_destinations
        ):
            raise ValueError(
                f"the view has {view.slots.shape[0]} slots and {view.pedestrians.belief.shape[1]} "
                f"belief entries, this encoding {self.n_slots} and {2 * self._map_destinations}"
            )
        obs = np.zeros(self.size, dtype=np.float32)
        p = view.pedestrians
        x, y = (np.nan, np.nan) if view.position is None else view.position
        encode_rows(
            int(view.mode),
            view.remaining_time,
            x,
            y,
            view.decision,
            view.target,
            view.slots,
            p.ids,
            p.position,
            p.velocity,
            p.time_in_map,
            p.unseen,
            p.served,
            p.attempted,
            p.belief,
            self._consts,
            self.slot_size,
            obs,
        )
        return obs

    def encode_world(self, world: GuidanceWorld, robot: int = 0) -> tuple[np.ndarray, np.ndarray]:
        """The observation and action mask of ``robot``'s view of ``world``:
        ``encode(world.view(robot))`` and its ``action_mask``, read straight from the world's
        arrays without building the view (what an environment's step needs)."""
        obs = np.empty(self.size, dtype=np.float32)
        mask = np.empty(self.n_actions, dtype=np.bool_)
        me = world.robots[robot]
        if world.view_tuple is not self._encoder_of:  # another episode's arrays: type them
            self._check_world(world)
            self._encoder = compiled_for(
                encode_world,
                world.view_tuple,
                robot,
                0,
                0.0,
                0.0,
                0.0,
                0,
                0,
                0,
                self._consts,
                0,
                obs,
                mask,
            )
            self._encoder_of = world.view_tuple
        x, y = _position(world, robot)
        self._encoder(
            world.view_tuple,
            robot,
            int(me.mode),
            world.remaining_time(robot),
            x,
            y,
            world.decision,
            world.crowd.step_index,
            me.target,
            self._consts,
            self.slot_size,
            obs,
            mask,
        )
        mask.flags.writeable = False  # what the actions of this decision mean: never edited
        return obs, mask

    def _check_world(self, world: GuidanceWorld) -> None:
        ours = (self.n_slots, self._map_destinations, self.n_waits)
        theirs = (world.n_slots, world.geometry.n_destinations, world.n_waits)
        if ours != theirs:
            raise ValueError(
                f"the world has {theirs[0]} slots, {theirs[1]} destinations and {theirs[2]} "
                f"waiting points, this encoding {ours[0]}, {ours[1]} and {ours[2]}"
            )

    @property
    def constants(self) -> np.ndarray:
        """What the encoding scales by (the map's extent and the config's units), as
        :meth:`encode_worlds` takes them per world."""
        return self._consts.copy()

    def encode_worlds(
        self,
        worlds: list[GuidanceWorld],
        args: list,
        constants: np.ndarray,
        obs: np.ndarray,
        masks: np.ndarray,
    ) -> None:
        """The observations and action masks of robot 0's views of ``worlds`` into ``obs`` and
        ``masks``, in one compiled call and without building the views: each is
        ``codec.encode(world.view(0))`` and its mask, for a codec of this one's slots and
        destinations whose :attr:`constants` are ``constants[w]`` (worlds may be of different
        maps). ``args`` is a typed list holding each world's ``view_args`` as a plain tuple."""
        state = np.array([_robot_state(w) for w in worlds])
        encode_worlds(args, state, constants, self.slot_size, obs, masks)

    def decode(self, action: int, slots: np.ndarray) -> Action:
        """The world action that Discrete ``action`` means at a decision whose observation
        slots are ``slots`` (its view's ``slots``)."""
        a = int(action)
        if a == 0:
            return Action.keep()
        if a == self.n_actions - 1:
            return Action.abort()
        if 1 <= a <= self.n_slots:
            pid = slots[a - 1]
            return Action.initiate(pid) if pid >= 0 else Action(INITIATE, -1)
        if self.n_slots < a < self.n_actions - 1:
            return Action.move(a - self.n_slots - 1)
        raise ValueError(f"action {action!r} is outside Discrete({self.n_actions})")

    def action_of(self, action: Action, view: RobotView) -> int:
        """The Discrete action meaning ``action`` in ``view``: keep -> 0, initiate -> the
        target's slot + 1, move -> ``n_slots + 1`` + the waiting point, abort -> the last. A
        pedestrian without a slot (more in the map than there are slots) cannot be named by the
        action space: keep (0)."""
        if action.kind == KEEP:
            return 0
        if action.kind == ABORT:
            return self.n_actions - 1
        if action.kind == MOVE:
            if not 0 <= action.target < self.n_waits:
                raise ValueError(f"waiting point {action.target} is not one of {self.n_waits}")
            return self.n_slots + 1 + action.target
        if action.kind == INITIATE:
            slots = np.flatnonzero(view.slots == action.target)
            return int(slots[0]) + 1 if slots.size else 0
        raise ValueError(f"unknown action kind {action.kind!r}")


def _robot_state(world: GuidanceWorld) -> tuple[float, ...]:
    """Robot 0's mode, remaining time, decision, target, position and the model step, for the
    encoder."""
    me = world.robots[0]
    step = world.crowd.step_index
    return (
        int(me.mode),
        world.remaining_time(0),
        world.decision,
        me.target,
        *_position(world, 0),
        step,
    )


def _position(world: GuidanceWorld, robot: int) -> tuple[float, float]:
    """[m] where ``robot`` is now (NaN, NaN: it has no body)."""
    where = world.robots[robot].where(world.crowd.step_index)
    return (np.nan, np.nan) if where is None else (float(where[0]), float(where[1]))
