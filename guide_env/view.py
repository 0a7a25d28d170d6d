"""The robot's view: everything an agent may know at a decision, and nothing hidden.

A :class:`RobotView` is the one way data leaves the world. It is a snapshot (its arrays are its
own, so an agent may keep it), filled by one compiled call from the world's tracker and service
state: the pedestrians in the map as the robot perceives them, in id (arrival) order, which of
them another robot is serving and which may be offered guidance, the robot's own task state,
and the observation slots with the action mask. Who may be offered guidance is decided in one
place, :func:`offerable`, for the mask, the rows and the world's check of an action alike.
Scripted agents read the pedestrian rows; the Gymnasium observation
(:mod:`guide_env.envs.codec`) is a plain encoding of the slots, so the environment and a learned
agent that is handed the view see the same numbers and the same mask.

Slots: a pedestrian keeps its slot from entry until it leaves; entrants take the lowest free
slot, in id order. If more pedestrians are in the map than there are slots, the extra ones have
none (they cannot be named by the Discrete action) until a slot frees.
"""

from __future__ import annotations

from typing import NamedTuple

import numba as nb
import numpy as np

from guide_env.perception.belief import p_uncertain
from guide_env.robot import Robot, RobotMode


class PedestriansView:
    """The pedestrians in the map as the robot perceives them: one row each, in id order.

    A view is shared by everyone acting on the same decision: read its arrays, do not write
    them (the slots and the action mask are read-only)."""

    __slots__ = (
        "_p_uncertain",
        "attempted",
        "belief",
        "heading",
        "ids",
        "offerable",
        "other_target",
        "position",
        "served",
        "time_in_map",
        "unseen",
        "velocity",
    )

    def __init__(
        self,
        ids: np.ndarray,  # (m,) int64 arrival index: stable while in the map
        position: np.ndarray,  # (m, 2) [m] tracked, filtered
        velocity: np.ndarray,  # (m, 2) [m/s] estimated from the track
        time_in_map: np.ndarray,  # (m,) [s]
        belief: np.ndarray,  # (m, 2G) P(destination g, certain) for g < G, then P(g, uncertain)
        heading: np.ndarray,  # (m, D) P(heading sector k) if searching ("model" observations)
        served: np.ndarray,  # (m,) bool: already guided (by any robot)
        attempted: np.ndarray,  # (m,) bool: some robot has switched towards them
        other_target: np.ndarray,  # (m,) bool: another robot is switching to or guiding them
        offerable: np.ndarray,  # (m,) bool: may be offered guidance (:func:`offerable`)
        unseen: np.ndarray | None = None,  # (m,) [s] since last seen (0: in sight now)
    ) -> None:
        self.ids = ids
        self.position = position
        self.velocity = velocity
        self.time_in_map = time_in_map
        self.belief = belief
        self.heading = heading
        self.served = served
        self.attempted = attempted
        self.other_target = other_target
        self.offerable = offerable
        self.unseen = np.zeros(len(ids)) if unseen is None else unseen
        self._p_uncertain: np.ndarray | None = None

    @property
    def p_uncertain(self) -> np.ndarray:
        """(m,) P(uncertain): the belief's uncertain half, summed (on first use)."""
        if self._p_uncertain is None:
            self._p_uncertain = p_uncertain(self.belief)
        return self._p_uncertain

    def __len__(self) -> int:
        return int(self.ids.shape[0])

    def take(self, rows: np.ndarray) -> PedestriansView:
        """The view of some of these pedestrians (``rows`` in increasing order keep the id
        order)."""
        return PedestriansView(
            self.ids[rows],
            self.position[rows],
            self.velocity[rows],
            self.time_in_map[rows],
            self.belief[rows],
            self.heading[rows],
            self.served[rows],
            self.attempted[rows],
            self.other_target[rows],
            self.offerable[rows],
            self.unseen[rows],
        )

    def row_of(self, pedestrian: int) -> int:
        """The row of ``pedestrian``, or -1 if it is not in the map."""
        row = int(np.searchsorted(self.ids, pedestrian))  # ids are sorted
        return row if row < len(self) and self.ids[row] == pedestrian else -1


NO_WAITING_POINTS = np.zeros((0, 3))
NO_WAITING_POINTS.flags.writeable = False


class RobotView(NamedTuple):
    """Everything an agent may know at a decision (docs/MODEL.md section 5)."""

    time: float  # [s] since the episode began
    decision: int  # index of this decision in the episode
    robot: int  # index of the robot this view is for
    mode: RobotMode
    target: int  # pedestrian id being switched to or guided, or -1
    remaining_time: float  # [s] left in the current switch or guidance
    pedestrians: PedestriansView
    slots: np.ndarray  # (n_slots,) int64 pedestrian id in each observation slot, or -1
    # (n_slots + W + 2,) bool: keep, initiate to slot 0 .. n_slots - 1, move to waiting point
    # 0 .. W - 1, abort; which are possible now
    action_mask: np.ndarray
    position: np.ndarray | None = None  # (2,) [m] the robot's, if it drives (None: no body)
    heading: float = 0.0  # [rad] where a driving robot faces (its sensor's axis)
    # (W, 3) the waiting points' poses (x, y, heading), the home first (none: it waits in place)
    waiting_points: np.ndarray = NO_WAITING_POINTS
    goal: int = -1  # the waiting point the robot was sent to and is at or on its way to, or -1

    @property
    def can_initiate(self) -> bool:
        return self.mode == RobotMode.AVAILABLE

    @property
    def candidates(self) -> np.ndarray:
        """(m,) bool: the rows this robot may initiate guidance to now, slotted or not (the
        action mask's rule)."""
        peds = self.pedestrians
        return peds.offerable if self.can_initiate else np.zeros(len(peds), dtype=bool)


class ViewArgs(NamedTuple):
    """What a world's views are built from (:func:`snapshot`): its per-pedestrian arrays,
    indexed by id, every robot's target and the slots. The world's own arrays, read only here;
    compiled calls take them as a plain tuple of these fields (faster to type than a named one)."""

    present: np.ndarray  # (n,) bool in the map
    window: np.ndarray  # (n, h + 1, 2) [m] the last tracked positions, the newest last
    velocity: np.ndarray  # (n, 2) [m/s] estimated from the track
    belief: np.ndarray  # (n, 2G) P(g, certain) for g < G, then P(g, uncertain)
    heading: np.ndarray  # (n, D) P(heading sector k)
    age: np.ndarray  # (n,) [model steps] since entry
    served: np.ndarray  # (n,) bool already guided
    attempted: np.ndarray  # (n,) bool some robot has switched towards them
    targets: np.ndarray  # (n_robots,) int64 every robot's target, or -1
    slots: np.ndarray  # (n_slots,) int64 pedestrian id per observation slot, or -1
    closed: np.ndarray  # (n,) bool offered nothing more: guided, or declined an offer
    last_seen: np.ndarray  # (n,) int64 model step each was last seen at


def snapshot(
    args: ViewArgs,
    index: int,
    robot: Robot,
    time: float,
    decision: int,
    dt: float,
    step: int,
    waiting: np.ndarray = NO_WAITING_POINTS,
) -> RobotView:
    """Robot ``index``'s view at model step ``step``: the present pedestrians' rows, the slots
    and the action mask in one compiled call, and the robot's own state (``waiting``: the
    waiting points' poses it may be sent to)."""
    available, switching = robot.mode == RobotMode.AVAILABLE, robot.mode == RobotMode.SWITCHING
    state = (index, available, switching, dt, step, len(waiting))
    ids, rows, flags, slots, mask = snapshot_rows(tuple(args), *state)
    # what the actions of this decision mean, for everyone who reads its view: never edited
    slots.flags.writeable = False
    mask.flags.writeable = False
    b = 6 + args.belief.shape[1]
    peds = PedestriansView(
        ids,
        rows[:, 0:2],
        rows[:, 2:4],
        rows[:, 4],
        rows[:, 6:b],
        rows[:, b:],
        flags[:, 0],
        flags[:, 1],
        flags[:, 2],
        flags[:, 3],
        rows[:, 5],
    )
    remaining = robot.remaining_steps * dt
    pose = None if robot.position is None else robot.poses(step, step + 1)[0]
    where, heading = (None, 0.0) if pose is None else (pose[:2].copy(), float(pose[2]))
    state = (robot.mode, robot.target, remaining)
    body = (where, heading, waiting, robot.goal)
    return RobotView(time, decision, index, *state, peds, slots, mask, *body)


@nb.njit(cache=True)
def snapshot_rows(args, robot, available, switching, dt, step, n_waits):
    """Rows: x, y, vx, vy, time in map, time unseen, belief, heading (at model step ``step``);
    flags: served, attempted, another
    robot's target, offerable; then the slots and the action mask. ``args``: the fields of a
    :class:`ViewArgs`. One allocation each, so the call returns few arrays (fast to box)."""
    v = ViewArgs(*args)
    m = 0
    for pid in range(v.present.shape[0]):
        m += v.present[pid]
    last = v.window.shape[1] - 1
    b = 6 + v.belief.shape[1]
    ids = np.empty(m, np.int64)
    rows = np.empty((m, b + v.heading.shape[1]))
    flags = np.zeros((m, 4), np.bool_)
    r = 0
    for pid in range(v.present.shape[0]):
        if not v.present[pid]:
            continue
        ids[r] = pid
        for a in range(2):
            rows[r, a] = v.window[pid, last, a]
            rows[r, 2 + a] = v.velocity[pid, a]
        rows[r, 4] = v.age[pid] * dt
        rows[r, 5] = (step - v.last_seen[pid]) * dt
        rows[r, 6:b] = v.belief[pid, :]
        rows[r, b:] = v.heading[pid, :]
        flags[r, 0] = v.served[pid]
        flags[r, 1] = v.attempted[pid]
        for k in range(v.targets.shape[0]):
            if k != robot and v.targets[k] == pid:
                flags[r, 2] = True
        flags[r, 3] = offerable(pid, v.present, v.closed, v.targets)
        r += 1
    mask = np.empty(v.slots.shape[0] + n_waits + 2, np.bool_)
    write_action_mask(mask, v.slots, v.present, v.closed, v.targets, available, switching)
    return ids, rows, flags, v.slots.copy(), mask


@nb.njit(cache=True)
def assign_slots(present: np.ndarray, slots: np.ndarray) -> bool:
    """Free the slots of pedestrians who left and give entrants the lowest free slots, in id
    order. Returns whether some present pedestrian found no slot."""
    placed = np.zeros(present.shape[0], dtype=np.bool_)
    for k in range(slots.shape[0]):
        pid = slots[k]
        if pid >= 0:
            if present[pid]:
                placed[pid] = True
            else:
                slots[k] = -1
    k = 0
    for pid in range(present.shape[0]):
        if present[pid] and not placed[pid]:
            while k < slots.shape[0] and slots[k] >= 0:
                k += 1
            if k == slots.shape[0]:
                return True
            slots[k] = pid
    return False


@nb.njit(cache=True)
def write_action_mask(
    mask: np.ndarray,
    slots: np.ndarray,
    present: np.ndarray,
    closed: np.ndarray,
    targets: np.ndarray,
    available: bool,
    switching: bool,
) -> None:
    """The action mask into ``mask`` (n_slots + W + 2,): keep is always possible; initiating
    to a slot while the robot is available, if its pedestrian may be offered guidance
    (:func:`offerable`); moving to any of the W waiting points while it is available; abort
    while switching."""
    mask[:] = False
    mask[0] = True
    mask[-1] = switching
    if available:
        for k in range(slots.shape[0]):
            mask[k + 1] = offerable(slots[k], present, closed, targets)
        mask[slots.shape[0] + 1 : mask.shape[0] - 1] = True


@nb.njit(cache=True)
def offerable(pid: int, present: np.ndarray, closed: np.ndarray, targets: np.ndarray) -> bool:
    """Whether pedestrian ``pid`` (-1: an empty slot) may be offered guidance: in the map, not
    yet guided, never having declined (``closed``: either) and no robot's target."""
    if pid < 0 or not present[pid] or closed[pid]:
        return False
    for t in targets:
        if t == pid:
            return False
    return True
