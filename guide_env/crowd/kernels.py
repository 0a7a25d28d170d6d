"""Compiled kernels of the pedestrian model (docs/MODEL.md section 2) over flat state arrays.

Each row of the state is one pedestrian (an episode's visitor, or one sampled future of a planner's
rollout); rows never interact, so a call advances any mix of them in parallel. The readable
statement of the same step is ``guide_env.crowd.reference``; the two agree draw for draw.

Numbers handed to the per-row steps are ``np.int64(...)``, never literal constants, and rows of
a parallel loop are made int64: numba compiles a function again for every literal value and for
uint64 rows (a parallel loop's own), which would compile the walk and all it calls several times.
"""

from __future__ import annotations

from typing import NamedTuple

import numba as nb
import numpy as np

from guide_env.config import MAX_DIRECTIONS, Config
from guide_env.crowd.rng import uniform
from guide_env.geometry.raycast import ray_distance
from guide_env.geometry.tables import KernelGeometry, labels, row_at
from guide_env.jit import hot, stack_floats

_sector_weights = stack_floats(MAX_DIRECTIONS)  # a look's r^2 per scanned sector

# Pedestrian modes.
EXPLORE = 0  # searching: isovist-driven exploration
ROUTE = 1  # knows the route: walks the shortest path
STAND = 2  # being guided: stands still while the robot explains the route
ARRIVED = 3  # reached the destination and left
GAVE_UP = 4  # still searching at the time limit: censored
WAITING = 5  # not yet entered
PAUSE = 6  # declined an offer: stands a moment, then walks on as before (route known or not)


SLOT_LOOK = 0  # draw deciding whether a voluntary look happens
SLOT_HEADING = 1  # draw choosing the new heading of a look


class KernelParams(NamedTuple):
    step: float  # [m] walked per step
    margin: float  # [m] free distance needed beyond a step
    look_p: float  # [-] chance of a voluntary look per step
    cos_half_fov: float  # [-] cosine of half the field of view
    half_sectors: int  # [-] sectors either side of the heading within view
    arrival_r: float  # [m]
    max_steps: int  # [-] give-up age of a searcher


class PedState(NamedTuple):
    """Struct of arrays, one row per pedestrian; every field is modified in place."""

    x: np.ndarray  # float64 [m]
    y: np.ndarray  # float64 [m]
    sector: np.ndarray  # int32 heading sector
    dest: np.ndarray  # int32 destination index
    mode: np.ndarray  # int8, one of the modes above
    wp: np.ndarray  # int32 route vertex being walked to
    age: np.ndarray  # int32 [steps] since entry
    stand: np.ndarray  # int32 [steps] still to stand while guided
    key: np.ndarray  # uint64 own random stream
    exit_age: np.ndarray  # int32 [steps] travel time once ARRIVED or GAVE_UP, else -1
    entry_step: np.ndarray  # int64 model step at which a WAITING pedestrian starts searching
    paused: np.ndarray  # int32 [steps] stood after declining offers: the search's draws skip
    # them, so a visitor who declines walks on exactly as it would have, that much later


def kernel_params(c: Config) -> KernelParams:
    return KernelParams(
        c.step_length,
        c.body_margin,
        c.look_probability,
        float(np.cos(c.fov / 2)),
        c.half_fov_sectors,
        c.arrival_radius,
        c.max_steps,
    )


def empty_state(n: int) -> PedState:
    return PedState(
        np.zeros(n),
        np.zeros(n),
        np.zeros(n, np.int32),
        np.zeros(n, np.int32),
        np.full(n, WAITING, np.int8),
        np.full(n, -1, np.int32),
        np.zeros(n, np.int32),
        np.zeros(n, np.int32),
        np.zeros(n, np.uint64),
        np.full(n, -1, np.int32),
        np.zeros(n, np.int64),
        np.zeros(n, np.int32),
    )


@hot
def isovist_radius(G: KernelGeometry, row: int, k: int, x: float, y: float) -> float:
    """Free distance along sector k seen from (x, y): tabled at the cell centre, cast exactly
    where it varies across the cell (a ray grazing a wall corner)."""
    if G.vis_exact[row, k]:
        return ray_distance(x, y, G.dir_cos[k], G.dir_sin[k], G.walls, G.rmax)
    return G.vis[row, k]


@hot
def step_ok(G: KernelGeometry, P: KernelParams, r: float, k: int, x: float, y: float) -> bool:
    """A step along sector k (free distance r) clears the walls and ends in a walkable cell."""
    if r < P.step + P.margin:
        return False
    return row_at(G, x + P.step * G.dir_cos[k], y + P.step * G.dir_sin[k]) >= 0


@hot
def feasible(G: KernelGeometry, P: KernelParams, row: int, k: int, x: float, y: float) -> bool:
    return step_ok(G, P, isovist_radius(G, row, k, x, y), k, x, y)


@hot
def choose_heading(
    G: KernelGeometry, P: KernelParams, row: int, k: int, x: float, y: float, u: float
) -> int:
    """A look: a feasible sector in view, chosen with probability proportional to r^2 (the
    sector's visible area); the full circle if none in view is feasible; -1 if none at all.
    Each sector is scored once (its ray cast is the costly part): the pick reads the scores."""
    n_dir = G.dir_cos.shape[0]
    weight = _sector_weights()  # r^2 of the s-th sector scanned, 0 where its step is blocked
    for half in (P.half_sectors, n_dir // 2):
        lo = k - half
        hi = k + half if 2 * half + 1 <= n_dir else k - half + n_dir - 1
        total = 0.0
        j = lo % n_dir
        for s in range(hi - lo + 1):
            r = isovist_radius(G, row, j, x, y)
            weight[s] = r * r if step_ok(G, P, r, j, x, y) else 0.0  # free: r^2 > 0
            total += weight[s]
            j = j + 1 if j + 1 < n_dir else 0  # round the circle, cheaper than a modulo
        if total > 0.0:
            target = u * total
            acc = 0.0
            last = -1
            j = lo % n_dir
            for s in range(hi - lo + 1):
                if weight[s] > 0.0:
                    acc += weight[s]
                    last = j
                    if acc > target:
                        return j
                j = j + 1 if j + 1 < n_dir else 0
            return last
    return -1


@hot
def sees_destination(G: KernelGeometry, P: KernelParams, row: int, k: int, g: int) -> bool:
    """Labelling from cell ``row`` with heading sector k."""
    return labels(G, row, G.dir_cos[k], G.dir_sin[k], g, P.cos_half_fov)


@hot
def walk_route(G: KernelGeometry, S: PedState, i: int, dist: float) -> None:
    """Walk ``dist`` metres along the shortest path, turning at its corners."""
    g = S.dest[i]
    while dist > 0.0:
        w = S.wp[i]
        dx = G.verts[w, 0] - S.x[i]
        dy = G.verts[w, 1] - S.y[i]
        d = np.hypot(dx, dy)
        if d <= dist:
            S.x[i] = G.verts[w, 0]
            S.y[i] = G.verts[w, 1]
            dist -= d
            nxt = G.vert_next[g, w]
            if nxt < 0:
                return
            S.wp[i] = nxt
        else:
            S.x[i] += dx / d * dist
            S.y[i] += dy / d * dist
            return


@hot
def learn_route(G: KernelGeometry, S: PedState, i: int, row: int) -> bool:
    """Switch to route following from the cell at ``row``; False if there is no route."""
    if row < 0:
        return False
    w = G.cell_wp[S.dest[i], row]
    if w < 0:
        return False
    S.wp[i] = w
    S.mode[i] = ROUTE
    return True


@hot
def walk(
    G: KernelGeometry,
    P: KernelParams,
    S: PedState,
    i: int,
    t0: int,
    n_steps: int,
    out: np.ndarray,
) -> None:
    """Advance pedestrian i through model steps ``t0 .. t0 + n_steps - 1`` (``n_steps = -1``:
    until it leaves), each in the order of docs/MODEL.md section 2.3: label, follow the route or
    explore, move, arrive or give up. A WAITING pedestrian starts at its ``entry_step``. If ``out``
    has rows, ``out[i, s]`` receives the position after step ``t0 + s`` (NaN while absent)."""
    record = out.shape[0] > 0
    s = 0
    while s != n_steps:
        mode = S.mode[i]
        if mode == WAITING and t0 + s >= S.entry_step[i]:
            mode = EXPLORE
            S.mode[i] = EXPLORE
        if mode == ARRIVED or mode == GAVE_UP or mode == WAITING:
            if not record and mode != WAITING:
                return
            if record:
                out[i, s, 0] = np.nan
                out[i, s, 1] = np.nan
            s += 1
            continue
        if mode == STAND or mode == PAUSE:
            S.stand[i] -= 1
            if mode == PAUSE:
                S.paused[i] += 1
            if S.stand[i] <= 0:
                if S.wp[i] >= 0:
                    S.mode[i] = ROUTE  # was already walking its route: resume it
                elif mode == PAUSE or not learn_route(G, S, i, row_at(G, S.x[i], S.y[i])):
                    S.mode[i] = EXPLORE  # declined (or no route from here: cannot happen on a
                    # validated map): searches on
        else:
            # Searchers only ever stand in walkable cells, so their row is valid.
            row = row_at(G, S.x[i], S.y[i]) if mode == EXPLORE else -1
            if mode == EXPLORE and sees_destination(G, P, row, S.sector[i], S.dest[i]):
                learn_route(G, S, i, row)
            if S.mode[i] == ROUTE:
                walk_route(G, S, i, P.step)
            else:
                k = S.sector[i]
                age = S.age[i] - S.paused[i]  # the search's own steps count the draws
                look = uniform(S.key[i], age, SLOT_LOOK) < P.look_p
                if not look and not feasible(G, P, row, k, S.x[i], S.y[i]):
                    look = True  # forced: the next step would hit a wall
                if look:
                    k = choose_heading(
                        G, P, row, k, S.x[i], S.y[i], uniform(S.key[i], age, SLOT_HEADING)
                    )
                if k >= 0:
                    S.sector[i] = k
                    S.x[i] += P.step * G.dir_cos[k]
                    S.y[i] += P.step * G.dir_sin[k]
        S.age[i] += 1
        g = S.dest[i]
        if np.hypot(S.x[i] - G.dest_xy[g, 0], S.y[i] - G.dest_xy[g, 1]) <= P.arrival_r:
            S.mode[i] = ARRIVED
            S.exit_age[i] = S.age[i]
        elif S.mode[i] == EXPLORE and S.age[i] >= P.max_steps:
            S.mode[i] = GAVE_UP
            S.exit_age[i] = S.age[i]
        if record:
            out[i, s, 0] = S.x[i]
            out[i, s, 1] = S.y[i]
        s += 1


@nb.njit(cache=True)
def start_guidance(S: PedState, i: int, stand_steps: int) -> None:
    """The robot explains the route: the pedestrian stands, then walks its shortest path."""
    S.mode[i] = STAND
    S.stand[i] = stand_steps


@nb.njit(cache=True)
def start_pause(S: PedState, i: int, stand_steps: int) -> None:
    """The pedestrian declines the robot's offer: it stands, then walks on as it did."""
    if stand_steps > 0:
        S.mode[i] = PAUSE
        S.stand[i] = stand_steps


@nb.njit(cache=True)
def in_map(mode: int) -> bool:
    """Whether a pedestrian in ``mode`` is in the map (entered and not yet gone)."""
    return mode == EXPLORE or mode == ROUTE or mode == STAND or mode == PAUSE


def in_map_rows(mode: np.ndarray) -> np.ndarray:
    """(n,) bool: :func:`in_map` of every row's ``mode``."""
    return np.isin(mode, (EXPLORE, ROUTE, STAND, PAUSE))


@nb.njit(cache=True)
def searching(S: PedState, i: int) -> bool:
    """Whether pedestrian i is still looking for its destination (the hidden truth the
    belief estimates): exploring, or standing after declining an offer without the route."""
    return S.mode[i] == EXPLORE or (S.mode[i] == PAUSE and S.wp[i] < 0)


@nb.njit(cache=True, parallel=True)
def advance(G: KernelGeometry, P: KernelParams, S: PedState, t0: int, n_steps: int) -> None:
    """Advance every pedestrian through model steps ``t0 .. t0 + n_steps - 1``."""
    no_record = np.zeros((0, 0, 2))
    for k in nb.prange(S.x.shape[0]):
        walk(G, P, S, np.int64(k), t0, n_steps, no_record)


@nb.njit(cache=True, parallel=True)
def advance_recording(
    G: KernelGeometry, P: KernelParams, S: PedState, t0: int, out: np.ndarray
) -> None:
    """Like :func:`advance` for ``out.shape[1]`` steps, writing each pedestrian's position after
    every step into ``out[i, s]`` (NaN while it is not in the map)."""
    for k in nb.prange(S.x.shape[0]):
        walk(G, P, S, np.int64(k), t0, out.shape[1], out)


def recorded_walk(G: KernelGeometry, P: KernelParams, S: PedState, n_steps: int) -> np.ndarray:
    """Every row's position now (index 0) and after each of model steps ``0 .. n_steps - 1``
    (:func:`advance_recording`, which advances ``S``): ``(n, n_steps + 1, 2)``, NaN while a
    row is not in the map. The kernel writes a contiguous buffer of its own: faster, and one
    compiled layout for every caller."""
    out = np.empty((S.x.shape[0], n_steps + 1, 2))
    out[:, 0, 0] = S.x
    out[:, 0, 1] = S.y
    walked = np.empty((S.x.shape[0], n_steps, 2))
    advance_recording(G, P, S, 0, walked)
    out[:, 1:] = walked
    return out


@nb.njit(cache=True)
def walk_to_exit(G: KernelGeometry, P: KernelParams, S: PedState, i: int) -> None:
    """:func:`run_to_exit` for row ``i`` alone, in the calling thread (cheaper for one row)."""
    if S.mode[i] != WAITING:
        walk(G, P, S, i, np.int64(0), np.int64(-1), np.zeros((0, 0, 2)))


@nb.njit(cache=True, parallel=True)
def run_to_exit(G: KernelGeometry, P: KernelParams, S: PedState) -> None:
    """Advance every searching, guided or route-following pedestrian until it leaves."""
    no_record = np.zeros((0, 0, 2))
    for k in nb.prange(S.x.shape[0]):
        i = np.int64(k)  # prange counts in uint64: the steps are compiled for int64 rows
        if S.mode[i] != WAITING:
            walk(G, P, S, i, np.int64(0), np.int64(-1), no_record)
