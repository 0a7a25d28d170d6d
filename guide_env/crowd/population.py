"""Arrivals and unguided crowds: who enters when, where, heading for what, with which stream.

Everything about pedestrian ``i`` of an episode is a function of (seed, i) alone (common random
numbers), so any policy sees the same visitors and any visitor's unguided twin can be re-run.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass

import numba as nb
import numpy as np

from guide_env.config import Config
from guide_env.crowd.kernels import (
    ARRIVED,
    EXPLORE,
    GAVE_UP,
    WAITING,
    KernelParams,
    PedState,
    advance,
    empty_state,
    kernel_params,
    recorded_walk,
    run_to_exit,
    start_guidance,
    start_pause,
    walk_to_exit,
)
from guide_env.crowd.rng import (
    TAG_ANSWER,
    TAG_ATTRIBUTES,
    TAG_PEDESTRIAN,
    derive_key,
    derive_keys,
    seed_to_u64,
    uniform,
    uniforms,
)
from guide_env.geometry.tables import Geometry, KernelGeometry, kernel_geometry


@dataclass(frozen=True)
class Arrivals:
    """The visitors of one episode, in arrival order."""

    time: np.ndarray  # float64 [s] Poisson arrival instant
    entry_step: np.ndarray  # int64 first model step taken (the step starting at or after `time`)
    entrance: np.ndarray  # int32
    dest: np.ndarray  # int32
    key: np.ndarray  # uint64 walking stream

    def __len__(self) -> int:
        return int(self.time.shape[0])


@nb.njit(cache=True)
def _attribute_draws(seed: np.uint64, start: int, count: int) -> np.ndarray:
    out = np.empty((count, 3))
    for n in range(count):
        k = derive_key(seed, TAG_ATTRIBUTES, start + n)
        for s in range(3):
            out[n, s] = uniform(k, 0, s)
    return out


@nb.njit(cache=True)
def _walk_keys(seed: np.uint64, count: int) -> np.ndarray:
    out = np.empty(count, dtype=np.uint64)
    for n in range(count):
        out[n] = derive_key(seed, TAG_PEDESTRIAN, n)
    return out


def _pick(u: np.ndarray, weights: np.ndarray) -> np.ndarray:
    edges = np.cumsum(weights) / np.sum(weights)
    return np.minimum(np.searchsorted(edges, u, side="right"), len(weights) - 1).astype(np.int32)


def sample_arrivals(
    geometry: Geometry, config: Config, seed: int, count: int | None = None
) -> Arrivals:
    """The episode's arrivals within ``config.duration`` (or exactly ``count`` of them, ignoring
    the duration, for statistics over many pedestrians)."""
    s = seed_to_u64(seed)
    rate = config.inflow if config.inflow > 0 else 1.0
    if count is not None:
        draws = _attribute_draws(s, 0, count)
    elif config.inflow == 0:
        draws = np.zeros((0, 3))
    else:
        # Draw in blocks until the Poisson process passes the end of the window.
        expected = config.inflow * config.duration
        block = int(expected + 6 * np.sqrt(expected) + 16)
        draws = _attribute_draws(s, 0, block)
        while np.sum(-np.log1p(-draws[:, 0])) / rate < config.duration:
            draws = np.vstack([draws, _attribute_draws(s, len(draws), block)])
        times = np.cumsum(-np.log1p(-draws[:, 0]) / rate)
        draws = draws[: int(np.searchsorted(times, config.duration, side="left"))]
    times = np.cumsum(-np.log1p(-draws[:, 0]) / rate)
    n_ent = geometry.entry_xy.shape[0]
    return Arrivals(
        time=times,
        entry_step=np.ceil(times / config.dt - 1e-9).astype(np.int64),
        entrance=np.minimum((draws[:, 1] * n_ent).astype(np.int32), n_ent - 1),
        dest=_pick(draws[:, 2], geometry.dest_weight),
        key=_walk_keys(s, len(draws)),
    )


def arrival_state(geometry: Geometry, arrivals: Arrivals, waiting: bool = True) -> PedState:
    """One state row per arrival, at its entrance, age 0: WAITING for its entry step, or (with
    ``waiting=False``) already searching, as for twins and statistics that count from entry."""
    n = len(arrivals)
    state = empty_state(n)
    ent = arrivals.entrance
    state.x[:] = geometry.entry_xy[ent, 0]
    state.y[:] = geometry.entry_xy[ent, 1]
    state.sector[:] = geometry.entry_sector[ent]
    state.dest[:] = arrivals.dest
    state.mode[:] = WAITING if waiting else EXPLORE
    state.key[:] = arrivals.key
    state.entry_step[:] = arrivals.entry_step
    return state


def unguided_travel_times(
    geometry: Geometry, config: Config, arrivals: Arrivals
) -> tuple[np.ndarray, np.ndarray]:
    """Each arrival's travel time [s] with no robot, and whether it gave up (censored)."""
    state = arrival_state(geometry, arrivals, waiting=False)
    run_to_exit(kernel_geometry(geometry), kernel_params(config), state)
    return state.exit_age * config.dt, state.mode == GAVE_UP


def declines(seed: int, n: int, acceptance: float) -> np.ndarray:
    """Which of an episode's ``n`` arrivals would decline a robot's offer, with probability
    ``1 - acceptance`` each: one draw per visitor from the episode seed (its own stream), so a
    visitor answers the same whichever robot asks, and whenever."""
    if acceptance >= 1.0:
        return np.zeros(n, dtype=bool)
    return uniforms(derive_keys(seed_to_u64(seed), TAG_ANSWER, 0, n), 0, 0) >= acceptance


def walk_on(
    G: KernelGeometry,
    P: KernelParams,
    state: PedState,
    pedestrian: int,
    walker: PedState,
    stand_steps: int = 0,
    learns: bool = True,
) -> tuple[int, bool]:
    """Pedestrian ``pedestrian``'s walk from its state now to its exit, alone in ``walker`` (a
    one-row state, overwritten), first standing ``stand_steps`` (if any) to be guided
    (``learns``) or after declining: its travel time [steps] and whether it gave up."""
    for src, dst in zip(state, walker, strict=True):
        dst[0] = src[pedestrian]
    if stand_steps > 0:
        (start_guidance if learns else start_pause)(walker, 0, stand_steps)
    walk_to_exit(G, P, walker, 0)
    return int(walker.exit_age[0]), bool(walker.mode[0] == GAVE_UP)


def unguided_trajectories(
    geometry: Geometry, config: Config, arrivals: Arrivals, n_steps: int | None = None
) -> np.ndarray:
    """Positions ``(n, n_steps + 1, 2)`` of each arrival from its entry (index 0) on, with no
    robot; NaN after it has left. ``n_steps`` defaults to the give-up age."""
    steps = config.max_steps if n_steps is None else n_steps
    state = arrival_state(geometry, arrivals, waiting=False)
    return recorded_walk(kernel_geometry(geometry), kernel_params(config), state, steps)


class Crowd:
    """An episode's pedestrians stepped through time: arrivals enter at their entry steps."""

    def __init__(self, geometry: Geometry, config: Config, seed: int) -> None:
        self.geometry = geometry
        self.config = config
        self.arrivals = sample_arrivals(geometry, config, seed)
        self.state = arrival_state(geometry, self.arrivals)
        self.step_index = 0  # model steps taken so far
        self._g = kernel_geometry(geometry)
        self._p = kernel_params(config)

    @property
    def time(self) -> float:
        """[s] simulated time."""
        return self.step_index * self.config.dt

    def advance(self, n_steps: int = 1) -> None:
        advance(self._g, self._p, self.state, self.step_index, n_steps)
        self.step_index += n_steps

    def counts(self) -> dict[str, int]:
        """How many have arrived in the window so far, and where they are now."""
        mode = self.state.mode
        entered = mode != WAITING
        return {
            "arrivals": int(np.count_nonzero(entered)),
            "present": int(np.count_nonzero(entered & (mode != ARRIVED) & (mode != GAVE_UP))),
            "arrived": int(np.count_nonzero(mode == ARRIVED)),
            "censored": int(np.count_nonzero(mode == GAVE_UP)),
        }


FIND_SAMPLE = 400  # [-] unguided visitors simulated for the hazard of finding one's route
FIND_SEED = 0x5EE  # their seed, apart from every episode's


def find_hazard(geometry: Geometry, config: Config) -> float:
    """[-] the chance per step that a visitor out of sight finds its route: the model's own,
    for a visitor met at a random moment of its walk. Of :data:`FIND_SAMPLE` simulated unguided
    visitors with travel times T, the mean time left of one met at a random moment is
    E[T^2] / (2 E[T]); the hazard is one step over it. Computed once per map and config; 0
    where the robot's tracker sees everyone."""
    if config.sensing != "line_of_sight":
        return 0.0  # the paper's tracker sees everyone: nobody is out of sight
    key = (geometry.key, json.dumps(config.to_dict(), sort_keys=True))
    if key not in _HAZARDS:
        arrivals = sample_arrivals(geometry, config, FIND_SEED, count=FIND_SAMPLE)
        t, _ = unguided_travel_times(geometry, config, arrivals)
        left = float(np.mean(t**2) / (2.0 * np.mean(t)))
        _HAZARDS[key] = -math.expm1(-config.dt / max(left, config.dt))
    return _HAZARDS[key]


_HAZARDS: dict[tuple[str, str], float] = {}
