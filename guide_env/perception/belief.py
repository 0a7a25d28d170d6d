"""The robot's belief b^R over each pedestrian's (destination g, certainty c): the parameters
both observation models share, and the ``paper`` observation model.

A belief row has ``2G`` columns: ``[0:G]`` are (g, certain), ``[G:2G]`` are (g, uncertain).
``Config.observation_model`` chooses how tracks update it: ``"model"`` (the default,
:mod:`guide_env.perception.model_filter`) scores every tracked step with the pedestrian model;
``"paper"`` is the literal reading of the paper's detector-based update, below; ``"oracle"`` is
a diagnostic, not a perception: the model's filter runs, and at every decision each tracked
row's belief is set to its true destination and certainty (an upper bound on what a better
belief could give a planner). The ``paper`` model keeps the
paper's even prior ``1 / (2G)`` and updates once per detector window (``h + 1`` tracked
positions), at decisions:

1. Transition. Mass at (g, uncertain) moves to (g, certain) when g would be labelled from the
   latest tracked position with the heading of the latest velocity: the label table of that
   position's cell and the field of view around the heading, exactly the pedestrian model's
   labelling from the cell centre. Passing by a destination without turning to it rules it out.
2. Observation ``o = (straight?, u)`` from the detector. Under (g, certain): P(straight) =
   1 - eps and u ~ von Mises(mu_g, beta); under (g, uncertain): P(straight) = exp(-lambda h) and
   u uniform, density 1 / (2 pi). ``mu_g`` is the shortest-path direction towards g, from the
   tracked position where the window *starts* (to the first vertex ``cell_wp[g, row]``; past it if
   that vertex is nearer than ``WAYPOINT_REACHED``): the window's motion is what the route from
   there prescribes, whereas from its end a walker at a path corner would be judged against the
   next leg. Where no direction exists (no route, at g itself, no walkable cell nearby) the
   direction density is uniform for that hypothesis.
3. Normalisation in log space (the largest weighted likelihood is scaled to 1), so the row sums
   to one and stays finite however unlikely the observations; exact zeros stay zero.

A tracked position outside the walkable grid (noise near a wall) uses the nearest walkable cell
within ``SNAP_RADIUS``; farther away, the transition is skipped and every direction is uniform.
STANDING windows (see the detector) leave the belief unchanged.

Measured against the simulator's hidden truth (``python -m harness.belief_quality``), this
model is overconfident: searchers walking straight down a corridor look like walkers on their
route, and the hard transition rules out truths the pedestrian never labelled, so the belief
knows less than the even prior. It is kept as the paper's own reading, for comparison.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from scipy.special import i0e

from guide_env.config import Config
from guide_env.geometry.tables import Geometry, KernelGeometry, labels
from guide_env.jit import hot
from guide_env.perception.detector import (
    STANDING,
    STRAIGHT,
    detect_window,
    still_speed,
    straight_resultant,
)
from guide_env.perception.motion import motion_tables

SNAP_RADIUS = 1.0  # [m] farthest walkable cell centre an off-grid tracked position snaps to
WAYPOINT_REACHED = 0.3  # [m] a route vertex this close is passed: aim at the next one
# The "model" observation model's numerical constants (not fitted to any outcome):
MIN_STEP_SD = 0.01  # [m] a tracked step is never trusted below this error (noise-free tracking)
EMISSION_CUTOFF_SD = 6.0  # [-] a step's density beyond 6 sd is below the outlier floor
OUTLIER = 1e-3  # [-] share of each step's likelihood for what the tables cannot explain: a
# searcher's exact position differs from its tracked cell's centre (other free sectors near walls)


class BeliefParams(NamedTuple):
    """Detector and observation-model constants, precomputed from a :class:`Config` and the
    map's geometry."""

    dt: float  # [s] between tracked positions
    v_still: float  # [m/s] slower velocity estimates have no direction
    r_straight: float  # [-] mean resultant length above which a window is straight
    log_straight_certain: float  # log(1 - eps)
    log_turn_certain: float  # log(eps)
    log_straight_uncertain: float  # -lambda * h
    log_turn_uncertain: float  # log(1 - exp(-lambda * h))
    beta: float  # [-] von Mises concentration
    log_vm_norm: float  # -log(2 pi I0(beta))
    log_uniform: float  # -log(2 pi)
    cos_half_fov: float  # [-]
    snap_cells: int  # [-] cells searched around an off-grid position
    snap_radius: float  # [m]
    waypoint_reached: float  # [m]
    # --- the "model" observation model (guide_env.perception.model_filter) ---
    model: bool  # score tracks with the pedestrian model (else the paper's detector windows)
    oracle: bool  # a diagnostic: at decisions the belief is set to the hidden truth
    look_p: float  # [-] chance of a voluntary look per step
    step: float  # [m] walked per step
    margin: float  # [m] free distance a step needs beyond its length
    half_sectors: int  # [-] heading sectors either side of the heading within view
    arrival_r: float  # [m]
    pos_sd: float  # [m] tracked position error per axis
    cubature_offset: float  # [m] the four labelling points' distance from the tracked position
    var_step: float  # [m^2] variance per axis of a tracked step's error
    emission_cutoff2: float  # [m^2] farther from a predicted step, its density is left out
    outlier: float  # [-] share of every likelihood given to steps the tables cannot explain
    outlier_density: float  # [1/m^2] their density: uniform on a disc of two steps' radius
    free_r2: np.ndarray  # (n, D) see guide_env.perception.motion
    view_r2: np.ndarray  # (n, D)
    width_r2: np.ndarray  # (n,)
    label_any: np.ndarray  # (n,)
    find_hazard: float  # [-] chance per step that a searcher out of sight finds its route (0:
    # the paper's tracker sees everyone)
    arrive_hazard: float  # [-] chance per step that a visitor who found its route arrives
    limited_sight: bool  # the robot sees only what is in sight: visitors are met on their way


def belief_params(config: Config, geometry: Geometry, find_hazard: float = 0.0) -> BeliefParams:
    """The constants of ``config``'s observation model on ``geometry``; ``find_hazard``: the
    chance per step that a searcher out of sight finds its route (a sensor that sees only what
    is in sight: :func:`guide_env.crowd.population.find_hazard`)."""
    eps = config.turn_probability_certain
    beta = config.direction_concentration
    p_straight_u = math.exp(-config.look_rate * config.detector_window)
    pos_sd = config.sigma_pos / math.sqrt(config.scans_per_step)
    var_step = 2.0 * pos_sd**2 + MIN_STEP_SD**2
    return BeliefParams(
        config.dt,
        still_speed(config),
        straight_resultant(config.straight_threshold),
        math.log1p(-eps),
        math.log(eps),
        math.log(p_straight_u),
        math.log1p(-p_straight_u) if p_straight_u < 1.0 else -math.inf,
        beta,
        -(math.log(2.0 * math.pi) + math.log(float(i0e(beta))) + beta),
        -math.log(2.0 * math.pi),
        math.cos(config.fov / 2.0),
        math.ceil(SNAP_RADIUS / config.cell_size),
        SNAP_RADIUS,
        WAYPOINT_REACHED,
        config.observation_model != "paper",
        config.observation_model == "oracle",
        config.look_probability,
        config.step_length,
        config.body_margin,
        config.half_fov_sectors,
        config.arrival_radius,
        max(pos_sd, MIN_STEP_SD),
        math.sqrt(2.0) * pos_sd,
        var_step,
        (EMISSION_CUTOFF_SD**2) * var_step,
        OUTLIER,
        1.0 / (math.pi * (2.0 * config.step_length) ** 2),
        *motion_tables(geometry, config),
        find_hazard,
        # a visitor who has found its route is within the label radius of its destination:
        # half of it on average, walked at its speed
        -math.expm1(-config.dt * config.speed / (0.5 * config.label_radius)),
        config.sensing == "line_of_sight",
    )


def uniform_belief(n: int, n_destinations: int) -> np.ndarray:
    """The even prior over the ``2G`` (destination, certainty) pairs, for ``n`` pedestrians."""
    return np.full((n, 2 * n_destinations), 1.0 / (2 * n_destinations))


def prior_belief(geometry: Geometry, config: Config) -> np.ndarray:
    """(2G,) a new track's belief: under ``model`` observations the model's entry state (every
    entrant searching, destinations by the map's weights); under ``paper``, the even prior."""
    n_g = geometry.n_destinations
    if config.observation_model == "paper":
        return uniform_belief(1, n_g)[0]
    return np.concatenate([np.zeros(n_g), geometry.dest_weight])


@hot
def true_row(belief: np.ndarray, i: int, g: int, uncertain: bool) -> None:
    """The ``oracle`` diagnostic's belief of row i: all mass on its true (g, certainty)."""
    n_g = belief.shape[1] // 2
    for j in range(belief.shape[1]):
        belief[i, j] = 0.0
    belief[i, g + n_g if uncertain else g] = 1.0


def p_uncertain(belief: np.ndarray) -> np.ndarray:
    """P(uncertain) of each belief row (..., 2G)."""
    g = belief.shape[-1] // 2
    return belief[..., g:].sum(axis=-1)


def destination_marginal(belief: np.ndarray) -> np.ndarray:
    """P(destination g) of each belief row: (..., 2G) -> (..., G)."""
    g = belief.shape[-1] // 2
    return belief[..., :g] + belief[..., g:]


@hot
def cell_row(T: KernelGeometry, i: int, j: int) -> int:
    if i < 0 or j < 0 or i >= T.nx or j >= T.ny:
        return -1
    return T.row_of_cell[j * T.nx + i]


@hot
def nearest_row(T: KernelGeometry, P: BeliefParams, x: float, y: float) -> int:
    """The walkable row of (x, y)'s cell, else of the nearest walkable cell centre within
    ``snap_radius``, else -1. Rings of cells are searched outwards until no farther ring can hold
    a nearer centre."""
    if not (np.isfinite(x) and np.isfinite(y)):
        return -1
    fi = (x - T.origin_x) / T.cell_size
    fj = (y - T.origin_y) / T.cell_size
    if abs(fi) > 1e9 or abs(fj) > 1e9:
        return -1
    ci = int(np.floor(fi))
    cj = int(np.floor(fj))
    row = cell_row(T, ci, cj)
    if row >= 0:
        return row
    best = -1
    best_d2 = P.snap_radius * P.snap_radius
    for r in range(1, P.snap_cells + 1):
        reach = (r - 1) * T.cell_size  # every centre of ring r is at least this far
        if best >= 0 and reach * reach > best_d2:
            break
        for di in range(-r, r + 1):
            for dj in range(-r, r + 1):
                if max(abs(di), abs(dj)) != r:
                    continue
                rw = cell_row(T, ci + di, cj + dj)
                if rw < 0:
                    continue
                dx = T.centres[rw, 0] - x
                dy = T.centres[rw, 1] - y
                d2 = dx * dx + dy * dy
                if d2 <= best_d2:
                    best_d2 = d2
                    best = rw
    return best


@hot
def sees(T: KernelGeometry, P: BeliefParams, row: int, hx: float, hy: float, g: int) -> bool:
    """Destination g would be labelled from the cell ``row`` with heading (hx, hy) (unit)."""
    return labels(T, row, hx, hy, g, P.cos_half_fov)


@hot
def goal_direction(
    T: KernelGeometry, P: BeliefParams, row: int, x: float, y: float, g: int
) -> tuple[bool, float, float]:
    """Unit shortest-path direction from (x, y) in cell ``row`` towards destination g:
    ``(defined, dx, dy)``."""
    if row < 0:
        return False, 0.0, 0.0
    w = T.cell_wp[g, row]
    while w >= 0:
        dx = T.verts[w, 0] - x
        dy = T.verts[w, 1] - y
        d = np.hypot(dx, dy)
        if d >= P.waypoint_reached:
            return True, dx / d, dy / d
        w = T.vert_next[g, w]
    return False, 0.0, 0.0


@hot
def transition_row(
    T: KernelGeometry,
    P: BeliefParams,
    belief: np.ndarray,
    i: int,
    x: float,
    y: float,
    hx: float,
    hy: float,
) -> None:
    """The transition of ``belief[i]`` seen at (x, y) with unit heading (hx, hy): the mass of
    (g, uncertain) moves to (g, certain) for every g labelled from there."""
    row = nearest_row(T, P, x, y)
    if row < 0:
        return
    n_g = T.dest_xy.shape[0]
    for g in range(n_g):
        if sees(T, P, row, hx, hy, g):
            belief[i, g] += belief[i, n_g + g]
            belief[i, n_g + g] = 0.0


@hot
def condition_on_detection(
    T: KernelGeometry,
    P: BeliefParams,
    belief: np.ndarray,
    i: int,
    straight: bool,
    ux: float,
    uy: float,
    x: float,
    y: float,
) -> None:
    """Bayes' rule on ``belief[i]`` for the detector output (straight, unit mean direction
    (ux, uy)) of a window starting at (x, y); normalised in log space."""
    n_g = T.dest_xy.shape[0]
    row = nearest_row(T, P, x, y)
    ll_c = P.log_straight_certain if straight else P.log_turn_certain
    ll_u = (P.log_straight_uncertain if straight else P.log_turn_uncertain) + P.log_uniform
    top = -np.inf
    for g in range(n_g):
        ok, mx, my = goal_direction(T, P, row, x, y, g)
        ll_dir = P.beta * (ux * mx + uy * my) + P.log_vm_norm if ok else P.log_uniform
        a = np.log(belief[i, g]) + ll_c + ll_dir
        b = np.log(belief[i, n_g + g]) + ll_u
        belief[i, g] = a
        belief[i, n_g + g] = b
        top = max(top, a, b)
    total = 0.0
    if np.isfinite(top):
        for j in range(2 * n_g):
            belief[i, j] = np.exp(belief[i, j] - top)
            total += belief[i, j]
    if not (np.isfinite(total) and total > 0.0):
        for j in range(2 * n_g):
            belief[i, j] = 1.0 / (2 * n_g)  # a corrupt row (NaN input): back to the prior
        return
    for j in range(2 * n_g):
        belief[i, j] /= total


@hot
def update_row(
    T: KernelGeometry, P: BeliefParams, belief: np.ndarray, i: int, window: np.ndarray
) -> int:
    """Update ``belief[i]`` in place on ``window[i]`` (h + 1 tracked positions, oldest first):
    transition, then observation; returns the detector status (STANDING: belief unchanged)."""
    status, ux, uy = detect_window(window, i, P.dt, P.v_still, P.r_straight)
    if status == STANDING:
        return status
    h = window.shape[1] - 1
    ex = window[i, h, 0]
    ey = window[i, h, 1]
    hx = ex - window[i, h - 1, 0]
    hy = ey - window[i, h - 1, 1]
    hn = np.hypot(hx, hy)
    if hn >= P.v_still * P.dt:  # the latest velocity gives a heading
        transition_row(T, P, belief, i, ex, ey, hx / hn, hy / hn)
    x0 = window[i, 0, 0]
    y0 = window[i, 0, 1]
    condition_on_detection(T, P, belief, i, status == STRAIGHT, ux, uy, x0, y0)
    return status
