"""The ``model`` observation model: the robot scores every tracked step with the pedestrian model.

The robot knows the pedestrian model (the planners roll it out), so it can say how likely each
tracked step is under each hypothesis, step by step, instead of summarising windows:

- (g, uncertain): a searcher. Its hidden state is its heading sector k. Each step it first
  labels g with the labelling rule from its cell and heading (then it knows the route); otherwise
  it keeps k with probability ``exp(-lambda)`` where k is free, else it looks: a new sector within
  the field of view with probability proportional to ``r^2`` of that sector in the cell's
  visibility table (the full circle if none in view is free), and walks one step along it.
- (g, certain): a walker on its shortest path to g; its step is the route's next step length.
- Either way, a pedestrian still in the map after a step has not arrived: one that is tracked
  within the arrival radius of g is not walking to g.

A tracked step is the difference of two tracked positions, so its error is Gaussian with twice
the tracked position's variance per axis. The row's belief over (g, c) and one distribution over
the searcher's heading sector (shared by the destinations: it is fixed by the track far more than
by the labelling, which is the only place g enters) are updated exactly by Bayes' rule on each
step, with three approximations that keep them cheap: the searcher's cell is the tracked
position's cell; after labelling, the heading distributions of the destinations are merged
into their mixture; and the heading distribution is updated with the Gaussian part of the step's
likelihood only (sectors beyond the emission cutoff get none), unless no heading explains the
step, when it keeps its prediction. Labelling is averaged over the tracked position's error (a
four-point Gaussian cubature of the cell), and every likelihood is mixed with a small outlier
density, so no step's evidence makes a hypothesis exactly zero (a mass already below 1e-250 can
still underflow over a long track).

The prior is the model's own entry state: every entrant is searching, for a destination drawn by
the map's weights, and enters with its entrance's inward heading; its first tracked position is
one step in.
"""

from __future__ import annotations

import math

import numpy as np

from guide_env.geometry.tables import KernelGeometry, labels
from guide_env.jit import hot
from guide_env.perception.belief import BeliefParams, nearest_row
from guide_env.perception.heading import gauss, search_step

SCRATCH_ROWS = 2  # work arrays of n_directions each that a step needs (see filter_step)


@hot
def enter_row(
    T: KernelGeometry,
    P: BeliefParams,
    belief: np.ndarray,
    heading: np.ndarray,
    i: int,
    x1: float,
    y1: float,
    scratch: np.ndarray,
) -> bool:
    """A track's first position (x1, y1) is one step past an entrance: the pedestrian entered
    there with the entrance's inward heading, so its first step is scored like any other, from
    the entrance. A first position far from every entrance (a visitor first seen on its way,
    by a sensor that sees only what is in sight) keeps the prior and any heading. Returns
    whether it was one step past an entrance."""
    best = -1
    best_d = 2.0 * P.step
    for e in range(T.entry_xy.shape[0]):
        d = np.hypot(x1 - T.entry_xy[e, 0], y1 - T.entry_xy[e, 1])
        if d < best_d:
            best_d = d
            best = e
    if best < 0:
        return False
    for k in range(heading.shape[1]):
        heading[i, k] = 0.0
    heading[i, T.entry_sector[best]] = 1.0
    filter_step(T, P, belief, heading, i, T.entry_xy[best, 0], T.entry_xy[best, 1], x1, y1, scratch)
    return True


@hot
def guided_row(belief: np.ndarray, i: int) -> None:
    """The robot has begun explaining the route: the pedestrian will know it, whatever g is."""
    n_g = belief.shape[1] // 2
    for g in range(n_g):
        belief[i, g] += belief[i, n_g + g]
        belief[i, n_g + g] = 0.0


@hot
def route_step(
    T: KernelGeometry, P: BeliefParams, row: int, x: float, y: float, g: int
) -> tuple[bool, float, float]:
    """Where a walker on its shortest path to g from (x, y) in cell ``row`` is one step later:
    ``(defined, x', y')``; it turns at the path's corners as the crowd kernel does."""
    if row < 0:
        return False, x, y
    w = T.cell_wp[g, row]
    if w < 0:
        return False, x, y
    dist = P.step
    px = x
    py = y
    while dist > 0.0:
        dx = T.verts[w, 0] - px
        dy = T.verts[w, 1] - py
        d = np.hypot(dx, dy)
        if d <= dist:
            px = T.verts[w, 0]
            py = T.verts[w, 1]
            dist -= d
            w = T.vert_next[g, w]
            if w < 0:
                break
        else:
            px += dx / d * dist
            py += dy / d * dist
            break
    return True, px, py


@hot
def _label_fraction(
    T: KernelGeometry, P: BeliefParams, r0: int, r1: int, r2: int, r3: int, g: int, k: int
) -> float:
    """Share of the four cubature cells (-1: off the grid) from which g is labelled with
    heading sector k."""
    hx = T.dir_cos[k]
    hy = T.dir_sin[k]
    hits = 0.0
    n = 0.0
    for r in (r0, r1, r2, r3):
        if r >= 0:
            n += 1.0
            if labels(T, r, hx, hy, g, P.cos_half_fov):
                hits += 1.0
    return hits / n if n > 0.0 else 0.0


@hot
def _not_arrived(T: KernelGeometry, P: BeliefParams, g: int, x: float, y: float) -> float:
    """P(the pedestrian tracked at (x, y) is beyond the arrival radius of g): it is still in the
    map, so if it were within the radius it would have left. Never below the outlier share."""
    dx = x - T.dest_xy[g, 0]
    dy = y - T.dest_xy[g, 1]
    far = P.arrival_r + 8.0 * P.pos_sd  # erfc(-8 / sqrt 2) / 2 = 1 - 6.7e-16
    if dx * dx + dy * dy > far * far:
        return 1.0  # within 1e-15 of it
    z = (np.hypot(dx, dy) - P.arrival_r) / P.pos_sd
    return max(0.5 * math.erfc(-z / math.sqrt(2.0)), P.outlier)


@hot
def filter_step(
    T: KernelGeometry,
    P: BeliefParams,
    belief: np.ndarray,
    heading: np.ndarray,
    i: int,
    x0: float,
    y0: float,
    x1: float,
    y1: float,
    scratch: np.ndarray,
) -> None:
    """Bayes' rule on row ``i`` of ``belief`` (n, 2G) and ``heading`` (n, D) for one tracked step
    from (x0, y0) to (x1, y1); ``scratch`` is (SCRATCH_ROWS, D) work space."""
    row = nearest_row(T, P, x0, y0)
    if row < 0 or not (np.isfinite(x1) and np.isfinite(y1)):
        return  # off the grid (tracker noise at a wall): this step tells nothing
    q = heading[i]
    new = scratch[0]  # the heading belief being formed
    look_mass = scratch[1]  # each heading's look mass per unit r^2 in its view
    _label_step(T, P, belief, i, q, new, x0, y0)
    e_search = search_step(T, P, row, q, new, look_mass, x1 - x0, y1 - y0)
    _bayes_step(T, P, belief, i, row, x0, y0, x1, y1, e_search)


@hot
def _label_step(
    T: KernelGeometry,
    P: BeliefParams,
    belief: np.ndarray,
    i: int,
    q: np.ndarray,
    new: np.ndarray,
    x0: float,
    y0: float,
) -> None:
    """Step 1 of :func:`filter_step`: labelling, averaged over the tracked position's error
    (four cubature cells). The labelled share of each (g, uncertain) moves to (g, certain), and
    the heading belief ``q`` becomes the mixture of the unlabelled searchers' (``new`` is work
    space)."""
    n_g = T.dest_xy.shape[0]
    n_dir = T.dir_cos.shape[0]
    o = P.cubature_offset
    r0 = nearest_row(T, P, x0 + o, y0)
    r1 = nearest_row(T, P, x0 - o, y0)
    r2 = nearest_row(T, P, x0, y0 + o)
    r3 = nearest_row(T, P, x0, y0 - o)
    touched = False
    kept = 0.0  # search mass of the destinations nobody could label from here
    near = False  # some destination is labellable from a cubature cell (rarely so)
    for r in (r0, r1, r2, r3):
        if r >= 0 and P.label_any[r]:
            near = True
    for g in range(n_g if near else 0):
        m = belief[i, n_g + g]
        if m <= 0.0:
            continue
        reachable = False
        for r in (r0, r1, r2, r3):
            if r >= 0 and T.label[g, r]:
                reachable = True
        if not reachable:
            kept += m
            continue
        if not touched:
            touched = True
            for k in range(n_dir):
                new[k] = 0.0
        p_lab = 0.0
        for k in range(n_dir):
            if q[k] > 0.0:
                lab = _label_fraction(T, P, r0, r1, r2, r3, g, k)
                p_lab += q[k] * lab
                new[k] += m * q[k] * (1.0 - lab)
        p_lab = min(p_lab, 1.0)  # q sums to one up to rounding
        belief[i, g] += m * p_lab
        belief[i, n_g + g] = m * (1.0 - p_lab)
    if touched:  # the destinations' heading beliefs, merged into their mixture
        total = 0.0
        for k in range(n_dir):
            new[k] += kept * q[k]
            total += new[k]
        if total > 0.0:
            for k in range(n_dir):
                q[k] = new[k] / total


@hot
def _bayes_step(
    T: KernelGeometry,
    P: BeliefParams,
    belief: np.ndarray,
    i: int,
    row: int,
    x0: float,
    y0: float,
    x1: float,
    y1: float,
    e_search: float,
) -> None:
    """Step 4 of :func:`filter_step`: Bayes' rule on (g, c) for the step from (x0, y0) to
    (x1, y1), arrival included, with the searcher's likelihood ``e_search``; normalised by the
    largest term."""
    n_g = T.dest_xy.shape[0]
    dx = x1 - x0
    dy = y1 - y0
    floor = P.outlier * P.outlier_density
    top = 0.0
    for g in range(n_g):
        stay = _not_arrived(T, P, g, x1, y1)
        if belief[i, g] > 0.0:  # (g, certain) holds mass only once g could have been labelled
            ok, px, py = route_step(T, P, row, x0, y0, g)
            e_route = floor
            if ok:
                ex = dx - (px - x0)
                ey = dy - (py - y0)
                if ex * ex + ey * ey < P.emission_cutoff2:
                    e_route += (1.0 - P.outlier) * gauss(ex, ey, P.var_step)
            belief[i, g] *= e_route * stay
        belief[i, n_g + g] *= e_search * stay
        top = max(top, belief[i, g], belief[i, n_g + g])
    if not (np.isfinite(top) and top > 0.0):
        return
    total = 0.0
    for j in range(2 * n_g):
        belief[i, j] /= top
        total += belief[i, j]
    for j in range(2 * n_g):
        belief[i, j] /= total
