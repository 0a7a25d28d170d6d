"""The flat observation and the discrete action: a fixed number of padded pedestrian slots.

A pedestrian keeps its slot from entry until it leaves; new entrants take the lowest free slot.
If more pedestrians are in the map than there are slots, the extra ones are left out of the
observation (and cannot be targeted through the action) until a slot frees; ``overflow`` counts
such decisions. Everything is encoded from the robot's view only.
"""

from __future__ import annotations

import numpy as np
from gymnasium import spaces

from guide_env.robot import RobotMode
from guide_env.world import Action, GuidanceWorld, RobotView

ROBOT_FEATURES = ("available", "switching", "guiding", "remaining", "time")
SLOT_FEATURES = (
    "present", "x", "y", "vx", "vy", "time_in_map", "served", "attempted", "is_target",
)  # fmt: skip
MAX_SPEED = 3.0  # [m/s] velocity features are clipped at this


class SlotEncoder:
    """Maps a world's robot views to observations and slot actions to world actions."""

    def __init__(self, world: GuidanceWorld, n_slots: int) -> None:
        if n_slots < 1:
            raise ValueError(f"n_slots must be at least 1, got {n_slots}")
        self.world = world
        self.n_slots = n_slots
        self.n_beliefs = 2 * world.geometry.n_destinations
        self.slot_size = len(SLOT_FEATURES) + self.n_beliefs
        self.size = len(ROBOT_FEATURES) + n_slots * self.slot_size
        x0, y0 = world.geometry.origin
        self._origin = np.array([x0, y0])
        self._extent = np.array([world.geometry.nx, world.geometry.ny]) * world.geometry.cell_size
        self.reset()

    @property
    def observation_space(self) -> spaces.Box:
        return spaces.Box(-1.0, 1.0, shape=(self.size,), dtype=np.float32)

    @property
    def action_space(self) -> spaces.Discrete:
        """0: keep course; 1..n_slots: initiate guidance to that slot; n_slots + 1: abort."""
        return spaces.Discrete(self.n_slots + 2)

    def reset(self) -> None:
        self.slot_ped = np.full(self.n_slots, -1, dtype=np.int64)  # pedestrian id per slot
        self.overflow = 0

    def assign(self) -> None:
        """Free the slots of leavers, give free slots to entrants (call once per decision)."""
        present = self.world.present()
        held = self.slot_ped >= 0
        gone = held & ~present[np.where(held, self.slot_ped, 0)]
        self.slot_ped[gone] = -1
        placed = np.zeros(present.shape[0], dtype=bool)
        placed[self.slot_ped[self.slot_ped >= 0]] = True
        waiting = np.flatnonzero(present & ~placed)
        free = np.flatnonzero(self.slot_ped < 0)
        k = min(len(waiting), len(free))
        self.slot_ped[free[:k]] = waiting[:k]
        if len(waiting) > k:
            self.overflow += 1

    def encode(self, view: RobotView) -> np.ndarray:
        obs = np.zeros(self.size, dtype=np.float32)
        cfg = self.world.config
        obs[view.mode.value] = 1.0
        busy = cfg.switch_cost if view.mode == RobotMode.SWITCHING else cfg.guide_cost
        obs[3] = min(1.0, view.remaining / busy) if view.mode != RobotMode.AVAILABLE else 0.0
        obs[4] = min(1.0, view.time / cfg.duration)
        peds = view.pedestrians
        slots = obs[len(ROBOT_FEATURES) :].reshape(self.n_slots, self.slot_size)
        occupied = np.flatnonzero(self.slot_ped >= 0)
        pids = self.slot_ped[occupied]
        rows = np.searchsorted(peds.ids, pids)  # view rows are in id order
        seen = rows < len(peds)
        seen[seen] = peds.ids[rows[seen]] == pids[seen]
        occupied, pids, rows = occupied[seen], pids[seen], rows[seen]
        f = slots[occupied]
        f[:, 0] = 1.0
        f[:, 1:3] = np.clip((peds.position[rows] - self._origin) / self._extent, 0.0, 1.0)
        f[:, 3:5] = np.clip(peds.velocity[rows] / MAX_SPEED, -1.0, 1.0)
        f[:, 5] = np.minimum(1.0, peds.time_in_map[rows] / cfg.max_travel_time)
        f[:, 6] = peds.served[rows]
        f[:, 7] = peds.attempted[rows]
        f[:, 8] = pids == view.target
        f[:, len(SLOT_FEATURES) :] = peds.belief[rows]
        slots[occupied] = f
        return obs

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

    def mask(self, robot: int) -> np.ndarray:
        """Which actions are valid for ``robot`` now (for MaskablePPO)."""
        m = np.zeros(self.n_slots + 2, dtype=bool)
        m[0] = True
        r = self.world.robots[robot]
        if r.mode == RobotMode.SWITCHING:
            m[-1] = True
        if r.can_initiate():
            for slot, pid in enumerate(self.slot_ped):
                m[slot + 1] = pid >= 0 and not self.world.eligible(int(pid))
        return m
