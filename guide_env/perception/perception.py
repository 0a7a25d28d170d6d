"""The robot's perception of one episode's crowd: tracks, detector windows and beliefs per row.

Rows are aligned with a :class:`~guide_env.crowd.population.Crowd`'s state rows (row ``i`` is the
``i``-th arrival). Perception sees positions and presence only, never destinations, modes or
random streams: :meth:`Perception.observe` takes the true positions of the pedestrians in the map
and adds the tracker's noise (and, under ``model`` observations, scores the step), and
:meth:`Perception.update` runs the ``paper`` model's detector and belief update at decisions.
"""

from __future__ import annotations

import numba as nb
import numpy as np

from guide_env.config import Config
from guide_env.geometry.tables import Geometry, KernelGeometry, kernel_geometry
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


@hot
def observe_row(
    i: int,
    step: int,
    x: float,
    y: float,
    present: bool,
    was_present: np.ndarray,
    keys: np.ndarray,
    window: np.ndarray,
    count: np.ndarray,
    used: np.ndarray,
    velocity: np.ndarray,
    belief: np.ndarray,
    heading: np.ndarray,
    prior: np.ndarray,
    sigma: float,
    n_scans: int,
    dt: float,
) -> None:
    """Track row i at model step ``step`` from its true position (if it is in the map)."""
    if not present:
        was_present[i] = False
        return
    h = window.shape[1] - 1
    px, py = tracked_position(keys[i], step, x, y, sigma, n_scans)
    if not was_present[i]:  # a new entrant: fresh track, the prior, any heading
        count[i] = 0
        used[i] = 0
        velocity[i, 0] = 0.0
        velocity[i, 1] = 0.0
        for j in range(belief.shape[1]):
            belief[i, j] = prior[j]
        for k in range(heading.shape[1]):
            heading[i, k] = 1.0 / heading.shape[1]
    else:
        velocity[i, 0] = (px - window[i, h, 0]) / dt
        velocity[i, 1] = (py - window[i, h, 1]) / dt
    for k in range(h):
        window[i, k, 0] = window[i, k + 1, 0]
        window[i, k, 1] = window[i, k + 1, 1]
    window[i, h, 0] = px
    window[i, h, 1] = py
    count[i] += 1
    was_present[i] = True


@hot
def perceive_row(
    T: KernelGeometry,
    P: BeliefParams,
    i: int,
    step: int,
    x: float,
    y: float,
    present: bool,
    was_present: np.ndarray,
    keys: np.ndarray,
    window: np.ndarray,
    count: np.ndarray,
    used: np.ndarray,
    velocity: np.ndarray,
    belief: np.ndarray,
    heading: np.ndarray,
    prior: np.ndarray,
    scratch: np.ndarray,
    sigma: float,
    n_scans: int,
    dt: float,
) -> None:
    """One model step of the robot's perception of row i: track it and, under the ``model``
    observation model, score the tracked step (the ``paper`` model waits for the decision)."""
    observe_row(
        i, step, x, y, present, was_present, keys, window, count, used, velocity, belief,
        heading, prior, sigma, n_scans, dt,
    )  # fmt: skip
    if not (P.model and present):
        return
    h = window.shape[1] - 1
    if count[i] >= 2:
        filter_step(
            T, P, belief, heading, i, window[i, h - 1, 0], window[i, h - 1, 1],
            window[i, h, 0], window[i, h, 1], scratch,
        )  # fmt: skip
    elif count[i] == 1:
        enter_row(T, P, belief, heading, i, window[i, h, 0], window[i, h, 1], scratch)


@hot
def update_if_due(
    T: KernelGeometry,
    P: BeliefParams,
    i: int,
    window: np.ndarray,
    count: np.ndarray,
    used: np.ndarray,
    belief: np.ndarray,
) -> None:
    """At a decision, the ``paper`` model updates row i's belief on its window if the window is
    full and not used yet (the ``model`` model is up to date after every step)."""
    if P.model:
        return
    if count[i] > window.shape[1] - 1 and used[i] != count[i]:
        update_row(T, P, belief, i, window)
        used[i] = count[i]


@nb.njit(cache=True)
def _observe(
    T: KernelGeometry,
    P: BeliefParams,
    step: int,
    x: np.ndarray,
    y: np.ndarray,
    present: np.ndarray,
    tracker: tuple,
) -> None:
    (was_present, keys, window, count, used, velocity, belief, heading, prior, scratch, sigma,
     n_scans, dt) = tracker  # fmt: skip
    for i in range(x.shape[0]):
        perceive_row(
            T, P, i, step, x[i], y[i], present[i], was_present, keys, window, count, used,
            velocity, belief, heading, prior, scratch, sigma, n_scans, dt,
        )  # fmt: skip


@nb.njit(cache=True)
def _update(
    T: KernelGeometry,
    P: BeliefParams,
    present: np.ndarray,
    window: np.ndarray,
    count: np.ndarray,
    used: np.ndarray,
    belief: np.ndarray,
) -> None:
    for i in range(belief.shape[0]):
        if present[i]:
            update_if_due(T, P, i, window, count, used, belief)


def _readonly(a: np.ndarray) -> np.ndarray:
    v = a.view()
    v.flags.writeable = False
    return v


class Perception:
    """Tracker, detector windows and belief ``b^R`` of ``n`` pedestrian rows.

    Call :meth:`observe` after every model step and :meth:`update` at every decision (every
    ``steps_per_decision`` steps). A row that is not present keeps its last values; a row that
    becomes present starts a fresh track and the prior (:func:`prior_belief`). Under ``model``
    observations the belief is updated on every tracked step from the second on; under
    ``paper``, at a decision once the track holds ``h`` velocity estimates (``h + 1`` tracked
    positions). Until its second position a row's velocity reads zero; rows never present read
    position and velocity zero.
    """

    def __init__(self, geometry: Geometry, config: Config, seed: int, n: int) -> None:
        self.geometry = geometry
        self.config = config
        self.n = n
        self.n_destinations = geometry.n_destinations
        h = config.detector_window
        self._tables = kernel_geometry(geometry)
        self._params = belief_params(config, geometry)
        self._keys = tracker_keys(seed, n)
        self._window = np.zeros((n, h + 1, 2))
        self._count = np.zeros(n, np.int64)
        self._used = np.zeros(n, np.int64)
        self._velocity = np.zeros((n, 2))
        self._present = np.zeros(n, np.bool_)
        self._belief = uniform_belief(n, self.n_destinations)
        n_dir = geometry.dir_cos.shape[0]
        self._heading = np.full((n, n_dir), 1.0 / n_dir)
        self._prior = prior_belief(geometry, config)
        self._scratch = np.zeros((SCRATCH_ROWS, n_dir))
        self._last_step: int | None = None

    def observe(
        self, step_index: int, x: np.ndarray, y: np.ndarray, present_mask: np.ndarray
    ) -> None:
        """Track the present rows at model step ``step_index`` from their true positions [m]
        (under the ``model`` observation model, each tracked step also updates the belief)."""
        if self._last_step is not None and step_index <= self._last_step:
            raise ValueError(
                f"observe() steps must increase: got {step_index} after {self._last_step}"
            )
        self._last_step = int(step_index)
        _observe(
            self._tables,
            self._params,
            int(step_index),
            np.ascontiguousarray(x, dtype=np.float64),
            np.ascontiguousarray(y, dtype=np.float64),
            self._mask(present_mask),
            self.kernel_args()[0],
        )

    def update(self, present_mask: np.ndarray) -> None:
        """At a decision: under ``paper`` observations, run the detector on each present row's
        last window and update its belief (under ``model`` every step already did)."""
        _update(
            self._tables,
            self._params,
            self._mask(present_mask),
            self._window,
            self._count,
            self._used,
            self._belief,
        )

    def kernel_args(self) -> tuple[tuple, BeliefParams]:
        """The arrays a fused kernel needs to observe and update in place (see episode_kernel)."""
        cfg = self.config
        tracker = (
            self._present, self._keys, self._window, self._count, self._used, self._velocity,
            self._belief, self._heading, self._prior, self._scratch, float(cfg.sigma_pos),
            int(cfg.scans_per_step), float(cfg.dt),
        )  # fmt: skip
        return tracker, self._params

    def _mask(self, present_mask: np.ndarray) -> np.ndarray:
        mask = np.ascontiguousarray(present_mask, dtype=np.bool_)
        if mask.shape != (self.n,):
            raise ValueError(f"present_mask must have shape ({self.n},), got {mask.shape}")
        return mask

    @property
    def tracked_positions(self) -> np.ndarray:
        """(n, 2) [m] latest tracked position of each row (read-only)."""
        return _readonly(self._window[:, -1, :])

    @property
    def velocities(self) -> np.ndarray:
        """(n, 2) [m/s] latest velocity estimate of each row (read-only)."""
        return _readonly(self._velocity)

    @property
    def beliefs(self) -> np.ndarray:
        """(n, 2G) belief rows: ``[:, :G]`` (g, certain), ``[:, G:]`` (g, uncertain) (read-only)."""
        return _readonly(self._belief)

    @property
    def headings(self) -> np.ndarray:
        """(n, D) P(heading sector k) of each row if it is searching (``model`` observations;
        uniform under ``paper``) (read-only)."""
        return _readonly(self._heading)

    @property
    def window(self) -> np.ndarray:
        """(n, h + 1, 2) [m] each row's last h + 1 tracked positions, oldest first (read-only)."""
        return _readonly(self._window)

    @property
    def track_length(self) -> np.ndarray:
        """(n,) tracked positions since each row's track started (read-only)."""
        return _readonly(self._count)

    def p_uncertain(self) -> np.ndarray:
        """(n,) P(uncertain) of each row."""
        return p_uncertain(self._belief)
