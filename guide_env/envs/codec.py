"""The flat observation and the discrete action: a plain encoding of the robot's view.

The observation holds the robot's state, then one block per observation slot of the view
(:attr:`~guide_env.view.RobotView.slots`): empty slots are zeros. The action names a slot, so an
action means the pedestrian in that slot of the view it answers. The environment and a learned
agent encode the same view, so they see the same numbers.
"""

from __future__ import annotations

from typing import Any

import numba as nb
import numpy as np
from gymnasium import spaces

from guide_env.config import Config
from guide_env.geometry import Geometry
from guide_env.jit import compiled_for
from guide_env.robot import RobotMode
from guide_env.view import RobotView, ViewArgs, write_action_mask
from guide_env.world import ABORT, INITIATE, KEEP, Action, GuidanceWorld

ROBOT_FEATURES = ("available", "switching", "guiding", "remaining", "time")
SLOT_FEATURES = (
    "present",
    "x",
    "y",
    "vx",
    "vy",
    "time_in_map",
    "served",
    "attempted",
    "is_target",
)
MAX_SPEED = 3.0  # [m/s] velocity features are clipped at this
AVAILABLE, SWITCHING = int(RobotMode.AVAILABLE), int(RobotMode.SWITCHING)


class ObservationCodec:
    """Observations of views and the meaning of actions, from the public model (geometry and
    config) and the number of slots."""

    def __init__(
        self, geometry: Geometry, config: Config, n_slots: int, n_destinations: int | None = None
    ) -> None:
        if n_slots < 1:
            raise ValueError(f"n_slots must be at least 1, got {n_slots}")
        n_g = geometry.n_destinations if n_destinations is None else n_destinations
        if n_g < geometry.n_destinations:
            raise ValueError(
                f"n_destinations must be at least the map's "
                f"{geometry.n_destinations}, got {n_destinations}"
            )
        self.n_slots = n_slots
        self.n_destinations = n_g  # belief entries per half: the map's, or a pool's most
        self.n_beliefs = 2 * n_g
        self.slot_size = len(SLOT_FEATURES) + self.n_beliefs
        self.size = len(ROBOT_FEATURES) + n_slots * self.slot_size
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
                config.switch_steps,  # 8: steps of a switch
                config.guide_steps,  # 9: steps of a guidance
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
        """0: keep course; 1..n_slots: initiate guidance to that slot; n_slots + 1: abort."""
        return spaces.Discrete(self.n_slots + 2)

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
        _encode(
            int(view.mode),
            view.remaining_time,
            view.decision,
            view.target,
            view.slots,
            p.ids,
            p.position,
            p.velocity,
            p.time_in_map,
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
        mask = np.empty(self.n_slots + 2, dtype=np.bool_)
        me = world.robots[robot]
        if world.view_tuple is not self._encoder_of:  # another episode's arrays: type them
            if (
                world.n_slots != self.n_slots
                or world.geometry.n_destinations != self._map_destinations
            ):
                raise ValueError(
                    f"the world has {world.n_slots} slots and {world.geometry.n_destinations} "
                    f"destinations, this encoding {self.n_slots} and {self._map_destinations}"
                )
            self._encoder = compiled_for(
                _encode_world, world.view_tuple, robot, 0, 0.0, 0, 0, self._consts, 0, obs, mask
            )
            self._encoder_of = world.view_tuple
        self._encoder(
            world.view_tuple,
            robot,
            int(me.mode),
            world.remaining_time(robot),
            world.decision,
            me.target,
            self._consts,
            self.slot_size,
            obs,
            mask,
        )
        mask.flags.writeable = False  # what the actions of this decision mean: never edited
        return obs, mask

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
        state = np.array(
            [
                (int(w.robots[0].mode), w.remaining_time(0), w.decision, w.robots[0].target)
                for w in worlds
            ]
        )
        _encode_worlds(args, state, constants, self.slot_size, obs, masks)

    def decode(self, action: int, slots: np.ndarray) -> Action:
        """The world action that Discrete ``action`` means at a decision whose observation
        slots are ``slots`` (its view's ``slots``)."""
        a = int(action)
        if a == 0:
            return Action.keep()
        if a == self.n_slots + 1:
            return Action.abort()
        if 1 <= a <= self.n_slots:
            pid = slots[a - 1]
            return Action.initiate(pid) if pid >= 0 else Action(INITIATE, -1)
        raise ValueError(f"action {action!r} is outside Discrete({self.n_slots + 2})")

    def action_of(self, action: Action, view: RobotView) -> int:
        """The Discrete action meaning ``action`` in ``view``: keep -> 0, initiate -> the
        target's slot + 1, abort -> ``n_slots + 1``. A pedestrian without a slot (more in the
        map than there are slots) cannot be named by the action space: keep (0)."""
        if action.kind == KEEP:
            return 0
        if action.kind == ABORT:
            return self.n_slots + 1
        if action.kind == INITIATE:
            slots = np.flatnonzero(view.slots == action.target)
            return int(slots[0]) + 1 if slots.size else 0
        raise ValueError(f"unknown action kind {action.kind!r}")


@nb.njit(cache=True)
def _encode_robot(
    mode: int, remaining_time: float, decision: int, c: np.ndarray, obs: np.ndarray
) -> None:
    """The robot's features into the zeroed ``obs``."""
    obs[mode] = 1.0
    if mode != AVAILABLE:
        # the robot counts in whole model steps: the view's seconds are a multiple of dt
        busy = c[8] if mode == SWITCHING else c[9]
        obs[3] = min(1.0, np.rint(remaining_time / c[6]) / busy)
    obs[4] = min(1.0, decision / c[7])


@nb.njit(cache=True)
def _encode_slot(
    obs: np.ndarray,
    o: int,
    position: np.ndarray,
    velocity: np.ndarray,
    time_in_map: float,
    served: bool,
    attempted: bool,
    is_target: bool,
    belief: np.ndarray,
    c: np.ndarray,
    slot_size: int,
) -> None:
    """One filled slot's features, from offset ``o`` of ``obs``: ``position`` and ``velocity``
    (2,), ``belief`` (2G,) the pedestrian's."""
    n_feat = len(SLOT_FEATURES)
    n_g = belief.shape[0] // 2
    padded = (slot_size - n_feat) // 2  # a pool's destinations: each half padded to as many
    obs[o] = 1.0
    for a in range(2):
        x = (position[a] - c[a]) * c[2 + a]
        obs[o + 1 + a] = min(1.0, max(0.0, x))
        obs[o + 3 + a] = min(1.0, max(-1.0, velocity[a] * c[5]))
    # in model steps, as the tracker counts them (seconds are a multiple of dt)
    obs[o + 5] = min(1.0, np.rint(time_in_map / c[6]) * c[4])
    obs[o + 6] = served
    obs[o + 7] = attempted
    obs[o + 8] = is_target
    for g in range(n_g):
        obs[o + n_feat + g] = belief[g]
        obs[o + n_feat + padded + g] = belief[n_g + g]


@nb.njit(cache=True)
def _encode(
    mode: int,
    remaining_time: float,
    decision: int,
    target: int,
    slots: np.ndarray,
    ids: np.ndarray,
    position: np.ndarray,
    velocity: np.ndarray,
    time_in_map: np.ndarray,
    served: np.ndarray,
    attempted: np.ndarray,
    belief: np.ndarray,
    c: np.ndarray,
    slot_size: int,
    obs: np.ndarray,
) -> None:
    """Write the robot's features, then those of each filled slot, into the zeroed ``obs``
    (from a view's rows)."""
    _encode_robot(mode, remaining_time, decision, c, obs)
    start = len(ROBOT_FEATURES)
    for k in range(slots.shape[0]):
        pid = slots[k]
        if pid < 0:
            continue
        r = np.searchsorted(ids, pid)  # rows are in id order
        _encode_slot(
            obs,
            start + k * slot_size,
            position[r],
            velocity[r],
            time_in_map[r],
            served[r],
            attempted[r],
            pid == target,
            belief[r],
            c,
            slot_size,
        )


@nb.njit(cache=True)
def _encode_world(
    args: tuple,
    robot: int,
    mode: int,
    remaining_time: float,
    decision: int,
    target: int,
    c: np.ndarray,
    slot_size: int,
    obs: np.ndarray,
    mask: np.ndarray,
) -> None:
    """:func:`_encode` of ``robot``'s view, read straight from a world's arrays (``args``: the
    fields of its :class:`ViewArgs`) without building the view, and the view's action mask into
    ``mask``."""
    v = ViewArgs(*args)
    obs[:] = 0.0
    _encode_robot(mode, remaining_time, decision, c, obs)
    start = len(ROBOT_FEATURES)
    last = v.window.shape[1] - 1
    for k in range(v.slots.shape[0]):
        pid = v.slots[k]
        if pid < 0:
            continue
        _encode_slot(
            obs,
            start + k * slot_size,
            v.window[pid, last],
            v.velocity[pid],
            v.age[pid] * c[6],
            v.served[pid],
            v.attempted[pid],
            pid == target,
            v.belief[pid],
            c,
            slot_size,
        )
    write_action_mask(
        mask, v.slots, v.present, v.closed, v.targets, mode == AVAILABLE, mode == SWITCHING
    )


@nb.njit(cache=True)
def _encode_worlds(
    worlds: list,
    state: np.ndarray,
    c: np.ndarray,
    slot_size: int,
    obs: np.ndarray,
    masks: np.ndarray,
) -> None:
    """:func:`_encode_world` for each world's robot 0 (``state``: its mode, remaining time,
    decision and target; ``c[w]`` its codec's constants). In this thread: a few microseconds a
    world, less than waking others would cost."""
    for w in range(len(worlds)):
        _encode_world(
            worlds[w],
            0,
            int(state[w, 0]),
            state[w, 1],
            int(state[w, 2]),
            int(state[w, 3]),
            c[w],
            slot_size,
            obs[w],
            masks[w],
        )
