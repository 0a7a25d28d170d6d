"""How long a planned switch takes in each sampled future, and what it leaves the visitor: the
forward model's per-sample arithmetic (:mod:`baselines.forward`)."""

from __future__ import annotations

import numba as nb
import numpy as np

from guide_env.config import Config
from guide_env.geometry.tables import KernelGeometry, via_waypoint
from guide_env.perception.belief import BeliefParams, nearest_row


def robot_time(config: Config, approach: np.ndarray) -> np.ndarray:
    """[s] the robot's time of each planned switch (``approach``: its steps to reaching the
    visitor, -1 never): until it reaches (or gives up on) the visitor, and the explanation too
    if it stays for it and the offer is accepted; the lump sum's ``Config.offer_cost``."""
    if not config.drives:
        return np.full(approach.shape, config.offer_cost)
    reached = approach >= 0
    steps = np.where(reached, approach, config.approach_steps)
    stays = config.acceptance * config.guide_cost if config.robot_guides else 0.0
    return steps * config.dt + np.where(reached, stays, 0.0)


@nb.njit(cache=True)
def guided_times(
    G: KernelGeometry,
    BP: BeliefParams,
    path: np.ndarray,
    dest: np.ndarray,
    gone_at: np.ndarray,
    unguided: np.ndarray,
    deferrals: np.ndarray,
    approach: np.ndarray,
    guide_steps: int,
    acceptance: float,
    refusal_stop: float,
    dt: float,
    speed: float,
    arrival_r: float,
) -> np.ndarray:
    """Remaining time if a switch starts after each deferral: walk on through the switch
    (``approach[i, j]`` steps; -1: it never reaches the sample), stand through the explanation,
    then the shortest path. If the sample leaves before the switch is done, the guidance fails
    and it keeps its unguided time. With ``acceptance`` below 1 it is the expectation over the
    visitor's answer: declining, it keeps its unguided time and ``refusal_stop`` [s] more (the
    model's visitor walks on exactly so, that much later)."""
    n = path.shape[0]
    out = np.empty((n, deferrals.shape[0]))
    for i in range(n):
        for j in range(deferrals.shape[0]):
            start = deferrals[j] + approach[i, j]
            if approach[i, j] < 0 or gone_at[i] <= start:
                out[i, j] = unguided[i]
                continue
            x = path[i, start, 0]
            y = path[i, start, 1]
            row = nearest_row(G, BP, x, y)
            dist = via_waypoint(G.cell_wp, G.verts, G.vert_dist, row, x, y, dest[i])
            guided = (start + guide_steps) * dt + max(0.0, dist - arrival_r) / speed
            if acceptance < 1.0:
                declined = unguided[i] + refusal_stop
                guided = acceptance * guided + (1.0 - acceptance) * declined
            out[i, j] = guided
    return out


@nb.njit(cache=True)
def drive_times(
    G: KernelGeometry,
    BP: BeliefParams,
    path: np.ndarray,
    deferrals: np.ndarray,
    field: np.ndarray,
    prep: int,
    step: float,
    reach: float,
    limit: int,
    out: np.ndarray,
) -> None:
    """``out[i, j]``: the steps from deferral j until a robot driving ``step`` metres a step
    after ``prep`` steps, ``field[row]`` metres from each cell, could be within ``reach`` of
    sample i on its ``path`` (an intercept: the planner's prediction of the drive); -1 if not
    within ``limit`` steps or before the sample leaves."""
    for i in range(path.shape[0]):
        for j in range(deferrals.shape[0]):
            out[i, j] = -1
            for s in range(max(prep, 1), limit + 1):
                t = deferrals[j] + s
                x, y = path[i, t, 0], path[i, t, 1]
                if np.isnan(x):
                    break
                row = nearest_row(G, BP, x, y)
                if row >= 0 and field[row] - reach <= step * (s - prep):
                    out[i, j] = s
                    break
