"""The robot's perception state of one episode's crowd (tracks, detector windows and beliefs per
row) and the per-row steps the compiled loops run on it.

Rows are aligned with a :class:`~guide_env.crowd.population.Crowd`'s state rows (row ``i`` is the
``i``-th arrival). Perception sees positions and presence only, never destinations, modes or
random streams: after every model step :func:`perceive_row` takes a row's true position if it is
in the map and adds the tracker's noise (and, under ``model`` observations, scores the step), and
at decisions :func:`update_if_due` runs the ``paper`` model's detector and belief update. The
episode kernel (``guide_env.episode_kernel``) runs them, and so can a planner that simulates
what the robot would perceive of sampled futures.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from guide_env.config import Config
from guide_env.geometry.tables import Geometry, KernelGeometry
from guide_env.jit import hot
from guide_env.perception.belief import (
    BeliefParams,
    belief_params,
    p_uncertain,
    prior_belief,
    uniform_belief,
    update_row,
)
from guide_env.perception.model_filter import SCRATCH_ROWS, enter_row, filter_step
from guide_env.perception.tracking import tracked_position, tracker_keys


class PerceptionState(NamedTuple):
    """The perception of ``n`` pedestrian rows as the compiled steps read and write it: the
    arrays are updated in place; the last three fields are the tracker's constants."""

    present: np.ndarray  # (n,) bool: tracked at the latest step
    known: np.ndarray  # (n,) bool: tracked once and still in the map (seen, or out of sight)
    last_seen: np.ndarray  # (n,) int64 the model step it was last tracked at
    sight_steps: np.ndarray  # (n, 2) int64 model steps in the map, and of them in sight
    keys: np.ndarray  # (n,) uint64 tracker noise streams
    window: np.ndarray  # (n, h + 1, 2) [m] the last h + 1 tracked positions, oldest first
    count: np.ndarray  # (n,) int64 tracked positions since the track started
    used: np.ndarray  # (n,) int64 ``count`` when the ``paper`` model last used the window
    velocity: np.ndarray  # (n, 2) [m/s] latest velocity estimate
    belief: np.ndarray  # (n, 2G) P(g, certain) for g < G, then P(g, uncertain)
    heading: np.ndarray  # (n, D) P(heading sector k) if searching (``model`` observations)
    prior: np.ndarray  # (2G,) a new track's belief
    scratch: np.ndarray  # (SCRATCH_ROWS, D) work space of the model filter
    sigma: float  # [m] scan noise per axis
    n_scans: int  # scans averaged into a tracked position
    dt: float  # [s] between tracked positions


def new_state(
    config: Config, keys: np.ndarray, belief: np.ndarray, heading: np.ndarray, prior: np.ndarray
) -> PerceptionState:
    """Rows with tracker ``keys`` never tracked yet (no position, velocity zero), holding
    ``belief`` (n, 2G) and ``heading`` (n, D); a track that starts gets ``prior``."""
    n = keys.shape[0]
    return PerceptionState(
        present=np.zeros(n, np.bool_),
        known=np.zeros(n, np.bool_),
        last_seen=np.zeros(n, np.int64),
        sight_steps=np.zeros((n, 2), np.int64),
        keys=keys,
        window=np.zeros((n, config.detector_window + 1, 2)),
        count=np.zeros(n, np.int64),
        used=np.zeros(n, np.int64),
        velocity=np.zeros((n, 2)),
        belief=belief,
        heading=heading,
        prior=prior,
        scratch=np.zeros((SCRATCH_ROWS, heading.shape[1])),
        sigma=float(config.sigma_pos),
        n_scans=int(config.scans_per_step),
        dt=float(config.dt),
    )


NEW_TRACK = 2  # track_row's answer: the row's first position (else 1 tracked, 0 not)


@hot
def track_row(
    R: PerceptionState, i: int, step: int, x: float, y: float, present: bool, seen: bool
) -> int:
    """The tracker's step of row i at model step ``step`` from its true position, if it is in
    the map and ``seen`` (in the robot's sight): the next tracked position in its window and the
    velocity estimate. A row seen for the first time starts a fresh track with the prior and any
    heading (:data:`NEW_TRACK`); one seen again after a while out of sight starts a new window
    and any heading, and keeps its belief. Returns whether it was tracked (1) or not (0)."""
    R.sight_steps[i, 0] += present
    R.sight_steps[i, 1] += present and seen
    if not (present and seen):
        R.present[i] = False
        R.known[i] = R.known[i] and present  # out of sight it stays known, gone it is not
        return 0
    h = R.window.shape[1] - 1
    px, py = tracked_position(R.keys[i], step, x, y, R.sigma, R.n_scans)
    new = not R.known[i]
    if not R.present[i]:  # a fresh track: the prior if new, the belief held if seen again
        R.count[i] = 0
        R.used[i] = 0
        R.velocity[i, 0] = 0.0
        R.velocity[i, 1] = 0.0
        if new:
            for j in range(R.belief.shape[1]):
                R.belief[i, j] = R.prior[j]
        for k in range(R.heading.shape[1]):
            R.heading[i, k] = 1.0 / R.heading.shape[1]
    else:
        R.velocity[i, 0] = (px - R.window[i, h, 0]) / R.dt
        R.velocity[i, 1] = (py - R.window[i, h, 1]) / R.dt
    for k in range(h):
        R.window[i, k, 0] = R.window[i, k + 1, 0]
        R.window[i, k, 1] = R.window[i, k + 1, 1]
    R.window[i, h, 0] = px
    R.window[i, h, 1] = py
    R.count[i] += 1
    R.present[i] = True
    R.known[i] = True
    R.last_seen[i] = step
    return NEW_TRACK if new else 1


@hot
def perceive_row(
    T: KernelGeometry,
    P: BeliefParams,
    R: PerceptionState,
    i: int,
    step: int,
    x: float,
    y: float,
    present: bool,
    seen: bool,
    scratch: np.ndarray,
) -> None:
    """One model step of the robot's perception of row i (in the map if ``present``, in the
    robot's sight if ``seen``): track it and, under the ``model`` observation model, score the
    tracked step (the ``paper`` model waits for the decision); ``scratch`` is the filter's work
    space (``R.scratch``, or a thread's own). Out of sight, the belief is held."""
    tracked = track_row(R, i, step, x, y, present, seen)
    if not tracked and R.known[i]:  # out of sight: predicted, with no observation
        out_of_sight(R.belief, i, P.find_hazard, P.arrive_hazard)
        return
    if not (P.model and tracked):
        return
    h = R.window.shape[1] - 1
    w = R.window
    if R.count[i] >= 2:
        x0, y0 = w[i, h - 1, 0], w[i, h - 1, 1]
        filter_step(T, P, R.belief, R.heading, i, x0, y0, w[i, h, 0], w[i, h, 1], scratch)
    elif tracked == NEW_TRACK:
        entered = enter_row(T, P, R.belief, R.heading, i, w[i, h, 0], w[i, h, 1], scratch)
        if P.limited_sight and not entered:  # met on its way: it may know its route
            on_its_way(R.belief, i)


@hot
def out_of_sight(belief: np.ndarray, i: int, find: float, arrive: float) -> None:
    """A step of row i out of sight, still in the building: a searcher may find its route
    meanwhile (``find`` per step, whatever its destination), and one who knows it arrives and
    leaves (``arrive`` per step); it is still there, so the belief is conditioned on that. Its
    position cannot be predicted without observations, nor anything that depends on it."""
    n_g = belief.shape[1] // 2
    total = 0.0
    for g in range(n_g):
        moved = find * belief[i, n_g + g]
        belief[i, n_g + g] -= moved
        belief[i, g] = (belief[i, g] + moved) * (1.0 - arrive)
        total += belief[i, g] + belief[i, n_g + g]
    for j in range(belief.shape[1]):
        belief[i, j] /= total


@hot
def on_its_way(belief: np.ndarray, i: int) -> None:
    """Row i is first seen away from every entrance: it may have found its route already, so
    its belief halves each destination's prior between certain and uncertain (the prior of
    an entrant, who is searching, would rule a route walker out)."""
    n_g = belief.shape[1] // 2
    for g in range(n_g):
        half = 0.5 * (belief[i, g] + belief[i, n_g + g])
        belief[i, g] = half
        belief[i, n_g + g] = half


@hot
def update_if_due(T: KernelGeometry, P: BeliefParams, R: PerceptionState, i: int) -> None:
    """At a decision, the ``paper`` model updates row i's belief on its window if the window is
    full and not used yet (the ``model`` model is up to date after every step)."""
    if P.model:
        return
    if R.count[i] > R.window.shape[1] - 1 and R.used[i] != R.count[i]:
        update_row(T, P, R.belief, i, R.window)
        R.used[i] = R.count[i]


def _readonly(a: np.ndarray) -> np.ndarray:
    v = a.view()
    v.flags.writeable = False
    return v


class Perception:
    """Tracker, detector windows and belief ``b^R`` of ``n`` pedestrian rows.

    The episode kernel runs :func:`perceive_row` on :attr:`state` after every model step and
    :func:`update_if_due` at every decision (every ``steps_per_decision`` steps). A row that is
    not present keeps its last values; a row that becomes present starts a fresh track and the
    prior (:func:`prior_belief`). Under ``model`` observations the belief is updated on every
    tracked step from the second on; under ``paper``, at a decision once the track holds ``h``
    velocity estimates (``h + 1`` tracked positions). Until its second position a row's velocity
    reads zero; rows never present read position and velocity zero. :attr:`state` holds the
    live arrays, for compiled code; the properties are read-only views of them.
    """

    def __init__(
        self,
        geometry: Geometry,
        config: Config,
        seed: int,
        n: int,
        params: BeliefParams | None = None,
    ) -> None:
        """``params``: the observation model's constants (default: ``belief_params`` of
        ``config``, with nobody ever out of sight)."""
        self.geometry = geometry
        self.config = config
        self.n = n
        self.n_destinations = geometry.n_destinations
        n_dir = geometry.dir_cos.shape[0]
        self.params: BeliefParams = params or belief_params(config, geometry)
        self.state: PerceptionState = new_state(
            config,
            tracker_keys(seed, n),
            uniform_belief(n, self.n_destinations),
            np.full((n, n_dir), 1.0 / n_dir),
            prior_belief(geometry, config),
        )

    @property
    def present(self) -> np.ndarray:
        """(n,) bool: tracked at the latest step (read-only)."""
        return _readonly(self.state.present)

    @property
    def tracked_positions(self) -> np.ndarray:
        """(n, 2) [m] latest tracked position of each row (read-only)."""
        return _readonly(self.state.window[:, -1, :])

    @property
    def velocities(self) -> np.ndarray:
        """(n, 2) [m/s] latest velocity estimate of each row (read-only)."""
        return _readonly(self.state.velocity)

    @property
    def beliefs(self) -> np.ndarray:
        """(n, 2G) belief rows: ``[:, :G]`` (g, certain), ``[:, G:]`` (g, uncertain) (read-only)."""
        return _readonly(self.state.belief)

    @property
    def headings(self) -> np.ndarray:
        """(n, D) P(heading sector k) of each row if it is searching (``model`` observations;
        uniform under ``paper``) (read-only)."""
        return _readonly(self.state.heading)

    @property
    def window(self) -> np.ndarray:
        """(n, h + 1, 2) [m] each row's last h + 1 tracked positions, oldest first (read-only)."""
        return _readonly(self.state.window)

    @property
    def track_length(self) -> np.ndarray:
        """(n,) tracked positions since each row's track started (read-only)."""
        return _readonly(self.state.count)

    def p_uncertain(self) -> np.ndarray:
        """(n,) P(uncertain) of each row."""
        return p_uncertain(self.state.belief)
