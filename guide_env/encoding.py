"""The flat observation and the discrete action: a fixed number of padded pedestrian slots.

A pedestrian keeps its slot from entry until it leaves; new entrants take the lowest free slot.
If more pedestrians are in the map than there are slots, the extra ones are left out of the
observation (and cannot be targeted through the action) until a slot frees; ``overflow`` counts
such decisions. Everything is encoded from the robot's view only.
"""

from __future__ import annotations

import numba as nb
import numpy as np
from gymnasium import spaces

from guide_env.config import Config
from guide_env.geometry import Geometry
from guide_env.robot import RobotMode
from guide_env.world import Action, GuidanceWorld, RobotView

ROBOT_FEATURES = ("available", "switching", "guiding", "remaining", "time")
SLOT_FEATURES = (
    "present", "x", "y", "vx", "vy", "time_in_map", "served", "attempted", "is_target",
)  # fmt: skip
MAX_SPEED = 3.0  # [m/s] velocity features are clipped at this


class SlotCoder:
    """Slots, features and actions from the public model (geometry and config) alone.

    The environment's :class:`SlotEncoder` feeds it the world's live arrays; a learned agent
    feeds it a :class:`~guide_env.world.RobotView` (:meth:`encode_view`). Both go through the
    same compiled kernel, so they give bit-identical observations.
    """

    def __init__(self, geometry: Geometry, config: Config, n_slots: int) -> None:
        if n_slots < 1:
            raise ValueError(f"n_slots must be at least 1, got {n_slots}")
        self.n_slots = n_slots
        self.n_beliefs = 2 * geometry.n_destinations
        self.slot_size = len(SLOT_FEATURES) + self.n_beliefs
        self.size = len(ROBOT_FEATURES) + n_slots * self.slot_size
        self.dt = config.dt
        self.decision_period = config.decision_period
        self.n_decisions = config.n_decisions
        self.busy_steps = {
            RobotMode.SWITCHING: config.switch_steps,
            RobotMode.GUIDING: config.guide_steps,
        }
        extent = np.array([geometry.nx, geometry.ny]) * geometry.cell_size
        self.origin = np.asarray(geometry.origin, dtype=float)  # [m] map box, scaled to [0, 1]
        self.extent = extent
        # origin x, y; 1 / extent x, y; 1 / age limit in steps; 1 / speed limit
        self._scales = np.array([
            geometry.origin[0], geometry.origin[1], 1 / extent[0], 1 / extent[1],
            config.dt / config.max_travel_time, 1.0 / MAX_SPEED,
        ])  # fmt: skip
        SlotCoder.reset(self)

    @property
    def observation_space(self) -> spaces.Box:
        return spaces.Box(-1.0, 1.0, shape=(self.size,), dtype=np.float32)

    @property
    def action_space(self) -> spaces.Discrete:
        """0: keep course; 1..n_slots: initiate guidance to that slot; n_slots + 1: abort."""
        return spaces.Discrete(self.n_slots + 2)

    def reset(self) -> None:
        """Forget the slots: at the start of every episode."""
        self.slot_ped = np.full(self.n_slots, -1, dtype=np.int64)  # pedestrian id per slot
        self.overflow = 0

    def encode_sources(
        self,
        sources: tuple[np.ndarray, ...],
        mode: RobotMode,
        remaining_steps: int,
        decision: int,
        target: int,
        assign: bool,
    ) -> np.ndarray:
        """The observation from per-pedestrian arrays (``GuidanceWorld.view_sources`` layout)
        and the robot's state; with ``assign`` (once per decision), the slots of leavers are
        first freed and entrants given free slots, in the same compiled call."""
        obs = np.zeros(self.size, dtype=np.float32)
        obs[int(mode)] = 1.0
        if mode != RobotMode.AVAILABLE:
            obs[3] = min(1.0, remaining_steps / self.busy_steps[mode])
        obs[4] = min(1.0, decision / self.n_decisions)
        slots = obs[len(ROBOT_FEATURES) :].reshape(self.n_slots, self.slot_size)
        if _encode_slots(assign, sources, self.slot_ped, target, self._scales, slots):
            self.overflow += 1
        return obs

    def encode_view(self, view: RobotView) -> np.ndarray:
        """The observation of a robot's view, assigning slots: call once per decision, every
        decision of the episode, as the environment does."""
        peds = view.pedestrians
        n = int(max(peds.ids.max(initial=-1), self.slot_ped.max(initial=-1))) + 1
        ids = peds.ids
        present = np.zeros(n, dtype=np.bool_)
        present[ids] = True
        window = np.zeros((n, 1, 2))
        window[ids, 0] = peds.position
        velocity = np.zeros((n, 2))
        velocity[ids] = peds.velocity
        belief = np.zeros((n, self.n_beliefs))
        belief[ids] = peds.belief
        age = np.zeros(n, dtype=np.int64)
        age[ids] = np.rint(peds.time_in_map / self.dt).astype(np.int64)
        served = np.zeros(n, dtype=np.bool_)
        served[ids] = peds.served
        attempted = np.zeros(n, dtype=np.bool_)
        attempted[ids] = peds.attempted
        sources = (present, window, velocity, belief, age, served, attempted)
        return self.encode_sources(
            sources,
            view.mode,
            round(view.remaining / self.dt),
            round(view.time / self.decision_period),
            view.target,
            assign=True,
        )

    def slot_of(self, pedestrian: int) -> int:
        """The slot holding ``pedestrian``, or -1."""
        slots = np.flatnonzero(self.slot_ped == pedestrian)
        return int(slots[0]) if slots.size else -1

    def decode(self, action: int) -> Action:
        a = int(action)
        if a == 0:
            return Action.keep()
        if a == self.n_slots + 1:
            return Action.abort()
        if 1 <= a <= self.n_slots:
            pid = self.slot_ped[a - 1]
            return Action.initiate(pid) if pid >= 0 else Action("initiate", -1)
        raise ValueError(f"action {action!r} is outside Discrete({self.n_slots + 2})")


class SlotEncoder(SlotCoder):
    """The environment's coder: observations and masks from a world's live state."""

    def __init__(self, world: GuidanceWorld, n_slots: int) -> None:
        self.world = world
        super().__init__(world.geometry, world.config, n_slots)

    def reset(self) -> None:
        """Forget the slots; call after the world's reset (it binds this episode's arrays)."""
        super().reset()
        # One plain tuple: numba types it faster than seven separate array arguments.
        self._sources = self.world.view_sources()

    def encode(self, robot: int = 0, assign: bool = False) -> np.ndarray:
        """The observation of ``robot``: the fields of its view (``world.view``), slot by
        slot (see :meth:`SlotCoder.encode_sources`)."""
        r = self.world.robots[robot]
        return self.encode_sources(
            self._sources, r.mode, r.remaining, self.world.decision, r.target, assign
        )

    def mask(self, robot: int) -> np.ndarray:
        """Which actions are valid for ``robot`` now (for MaskablePPO)."""
        m = np.zeros(self.n_slots + 2, dtype=bool)
        m[0] = True
        r = self.world.robots[robot]
        if r.mode == RobotMode.SWITCHING:
            m[-1] = True
        if r.can_initiate():
            m[1:-1] = self.world.targetable(self.slot_ped)
        return m

    def sample_mask(self, robot: int) -> np.ndarray:
        """:meth:`mask` as ``np.int8``, the dtype Gymnasium's ``Discrete.sample(mask=...)``
        requires (and PettingZoo's API test samples with): the ``action_mask`` of the infos."""
        return self.mask(robot).astype(np.int8)


@nb.njit(cache=True)
def _assign(present: np.ndarray, slot_ped: np.ndarray) -> bool:
    """Slots of pedestrians who left become free; entrants take the lowest free slots in id
    order. Returns whether some present pedestrian found no slot."""
    placed = np.zeros(present.shape[0], dtype=np.bool_)
    for k in range(slot_ped.shape[0]):
        pid = slot_ped[k]
        if pid >= 0:
            if present[pid]:
                placed[pid] = True
            else:
                slot_ped[k] = -1
    k = 0
    for pid in range(present.shape[0]):
        if present[pid] and not placed[pid]:
            while k < slot_ped.shape[0] and slot_ped[k] >= 0:
                k += 1
            if k == slot_ped.shape[0]:
                return True
            slot_ped[k] = pid
    return False


@nb.njit(cache=True)
def _encode_slots(
    assign: bool,
    sources: tuple,
    slot_ped: np.ndarray,
    target: int,
    scales: np.ndarray,
    out: np.ndarray,
) -> bool:
    """Write the slot features into ``out``; returns whether slot assignment overflowed."""
    present, window, velocity, belief, age, served, attempted = sources
    overflow = _assign(present, slot_ped) if assign else False
    last = window.shape[1] - 1
    n_feat = out.shape[1] - belief.shape[1]
    for k in range(slot_ped.shape[0]):
        pid = slot_ped[k]
        if pid < 0:
            continue
        out[k, 0] = 1.0
        for a in range(2):
            x = (window[pid, last, a] - scales[a]) * scales[2 + a]
            out[k, 1 + a] = min(1.0, max(0.0, x))
            out[k, 3 + a] = min(1.0, max(-1.0, velocity[pid, a] * scales[5]))
        out[k, 5] = min(1.0, age[pid] * scales[4])
        out[k, 6] = served[pid]
        out[k, 7] = attempted[pid]
        out[k, 8] = pid == target
        for j in range(belief.shape[1]):
            out[k, n_feat + j] = belief[pid, j]
    return overflow
