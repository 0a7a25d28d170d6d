"""The compiled encoders of the observation (:mod:`guide_env.envs.codec`): the robot's features,
a slot's, a view's and a world's, written into a zeroed float32 array."""

from __future__ import annotations

import numba as nb
import numpy as np

from guide_env.robot import RobotMode
from guide_env.view import ViewArgs, write_action_mask

ROBOT_FEATURES = ("available", "switching", "guiding", "remaining", "time")
BODY_FEATURES = ("robot_x", "robot_y")  # after the robot's features, if it drives
SIGHT_FEATURES = ("unseen",)  # after a slot's features, if the robot sees only what is in sight
UNSEEN_SCALE = 60.0  # [s] time out of sight is divided by this and clipped at 1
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
AVAILABLE, SWITCHING = int(RobotMode.AVAILABLE), int(RobotMode.SWITCHING)


@nb.njit(cache=True)
def encode_robot(
    mode: int,
    remaining_time: float,
    x: float,
    y: float,
    decision: int,
    c: np.ndarray,
    obs: np.ndarray,
) -> None:
    """The robot's features into the zeroed ``obs``, with its position (x, y) if it drives."""
    obs[mode] = 1.0
    if mode != AVAILABLE:
        # the robot counts in whole model steps: the view's seconds are a multiple of dt
        busy = c[8] if mode == SWITCHING else c[9]
        obs[3] = min(1.0, np.rint(remaining_time / c[6]) / busy)
    obs[4] = min(1.0, decision / c[7])
    if c[10] > len(ROBOT_FEATURES):
        obs[5] = min(1.0, max(0.0, (x - c[0]) * c[2]))
        obs[6] = min(1.0, max(0.0, (y - c[1]) * c[3]))


@nb.njit(cache=True)
def encode_slot(
    obs: np.ndarray,
    o: int,
    position: np.ndarray,
    velocity: np.ndarray,
    time_in_map: float,
    unseen: float,
    served: bool,
    attempted: bool,
    is_target: bool,
    belief: np.ndarray,
    c: np.ndarray,
    slot_size: int,
) -> None:
    """One filled slot's features, from offset ``o`` of ``obs``: ``position`` and ``velocity``
    (2,), ``belief`` (2G,) the pedestrian's; ``unseen`` [s] since it was last seen, a feature
    if the robot sees only what is in sight."""
    n_feat = int(c[11])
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
    if n_feat > len(SLOT_FEATURES):
        obs[o + 9] = min(1.0, unseen / UNSEEN_SCALE)
    for g in range(n_g):
        obs[o + n_feat + g] = belief[g]
        obs[o + n_feat + padded + g] = belief[n_g + g]


@nb.njit(cache=True)
def encode_rows(
    mode: int,
    remaining_time: float,
    x: float,
    y: float,
    decision: int,
    target: int,
    slots: np.ndarray,
    ids: np.ndarray,
    position: np.ndarray,
    velocity: np.ndarray,
    time_in_map: np.ndarray,
    unseen: np.ndarray,
    served: np.ndarray,
    attempted: np.ndarray,
    belief: np.ndarray,
    c: np.ndarray,
    slot_size: int,
    obs: np.ndarray,
) -> None:
    """Write the robot's features (its position (x, y) if it drives), then those of each
    filled slot, into the zeroed ``obs`` (from a view's rows)."""
    encode_robot(mode, remaining_time, x, y, decision, c, obs)
    start = int(c[10])
    for k in range(slots.shape[0]):
        pid = slots[k]
        if pid < 0:
            continue
        r = np.searchsorted(ids, pid)  # rows are in id order
        encode_slot(
            obs,
            start + k * slot_size,
            position[r],
            velocity[r],
            time_in_map[r],
            unseen[r],
            served[r],
            attempted[r],
            pid == target,
            belief[r],
            c,
            slot_size,
        )


@nb.njit(cache=True)
def encode_world(
    args: tuple,
    robot: int,
    mode: int,
    remaining_time: float,
    x: float,
    y: float,
    decision: int,
    step: int,
    target: int,
    c: np.ndarray,
    slot_size: int,
    obs: np.ndarray,
    mask: np.ndarray,
) -> None:
    """:func:`encode_rows` of ``robot``'s view at model step ``step``, read straight from a
    world's arrays (``args``: the fields of its :class:`ViewArgs`) without building the view,
    and the view's action mask into ``mask``."""
    v = ViewArgs(*args)
    obs[:] = 0.0
    encode_robot(mode, remaining_time, x, y, decision, c, obs)
    start = int(c[10])
    last = v.window.shape[1] - 1
    for k in range(v.slots.shape[0]):
        pid = v.slots[k]
        if pid < 0:
            continue
        encode_slot(
            obs,
            start + k * slot_size,
            v.window[pid, last],
            v.velocity[pid],
            v.age[pid] * c[6],
            (step - v.last_seen[pid]) * c[6],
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
def encode_worlds(
    worlds: list,
    state: np.ndarray,
    c: np.ndarray,
    slot_size: int,
    obs: np.ndarray,
    masks: np.ndarray,
) -> None:
    """:func:`encode_world` for each world's robot 0 (``state``: its mode, remaining time,
    decision, target, position and model step; ``c[w]`` its codec's constants). In this
    thread: a few microseconds a world, less than waking others would cost."""
    for w in range(len(worlds)):
        encode_world(
            worlds[w],
            0,
            int(state[w, 0]),
            state[w, 1],
            state[w, 4],
            state[w, 5],
            int(state[w, 2]),
            int(state[w, 6]),
            int(state[w, 3]),
            c[w],
            slot_size,
            obs[w],
            masks[w],
        )
