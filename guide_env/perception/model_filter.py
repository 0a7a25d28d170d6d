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
) -> None:
    """A track's first position (x1, y1) is one step past an entrance: the pedestrian entered
    there with the entrance's inward heading, so its first step is scored like any other, from
    the entrance. A first position far from every entrance keeps the prior and any heading."""
    best = -1
    best_d = 2.0 * P.step
    for e in range(T.entry_xy.shape[0]):
        d = np.hypot(x1 - T.entry_xy[e, 0], y1 - T.entry_xy[e, 1])
        if d < best_d:
            best_d = d
            best = e
    if best < 0:
        return
    for k in range(heading.shape[1]):
        heading[i, k] = 0.0
    heading[i, T.entry_sector[best]] = 1.0
    filter_step(T, P, belief, heading, i, T.entry_xy[best, 0], T.entry_xy[best, 1], x1, y1, scratch)


@hot
def guided_row(belief: np.ndarray, i: int) -> None:
    """The robot has begun explaining the route: the pedestrian will know it, whatever g is."""
    n_g = belief.shape[1] // 2
    for g in range(n_g):
        belief[i, g] += belief[i, n_g + g]
        belief[i, n_g + g] = 0.0


@hot
def _gauss(dx: float, dy: float, var: float) -> float:
    """Isotropic 2-D normal density of the error (dx, dy) with variance ``var`` per axis."""
    return np.exp(-(dx * dx + dy * dy) * (0.5 / var)) * (0.5 / (np.pi * var))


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
    n_g = T.dest_xy.shape[0]
    n_dir = T.dir_cos.shape[0]
    row = nearest_row(T, P, x0, y0)
    if row < 0 or not (np.isfinite(x1) and np.isfinite(y1)):
        return  # off the grid (tracker noise at a wall): this step tells nothing
    q = heading[i]
    new = scratch[0]  # the heading belief being formed
    look_mass = scratch[1]  # each heading's look mass per unit r^2 in its view

    # 1. Labelling, averaged over the tracked position's error (four cubature cells).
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

    # 2. The searcher's next heading and 3. the step's likelihood under it. Only sectors whose
    # step lands within the emission cutoff of the tracked step are scored: elsewhere the
    # density is below the outlier floor.
    dx = x1 - x0
    dy = y1 - y0
    floor = P.outlier * P.outlier_density
    width = P.width_r2[row]
    some = 0.5 * (P.step + P.margin) ** 2  # a free sector has r^2 of at least twice this
    if width < some:  # nothing free at all: the searcher stays where it is
        e_search = (1.0 - P.outlier) * _gauss(dx, dy, P.var_step) + floor
    else:
        around = 0.0  # look mass of headings with nothing free in view: they look all round
        for k in range(n_dir):
            look_mass[k] = 0.0
            if q[k] > 0.0:
                look = P.look_p if P.free_r2[row, k] > 0.0 else 1.0
                view = P.view_r2[row, k]
                if view > some:
                    look_mass[k] = q[k] * look / view
                else:
                    around += q[k] * look
        lo, hi = _sector_range(P, n_dir, dx, dy)
        half = P.half_sectors
        everything = 2 * half + 1 >= n_dir
        carry = 0.0  # look mass landing on sector lo: the headings that have it in view
        holding = 0  # how many of those hold mass: none means exactly none lands, whatever
        # rounding the sliding sum has left
        for d in range(n_dir) if everything else range(-half, half + 1):
            m = look_mass[d] if everything else look_mass[(lo + d) % n_dir]
            carry += m
            holding += m > 0.0
        e_gauss = 0.0
        for jj in range(lo, hi + 1):
            j = jj % n_dir
            new[j] = 0.0
            f = P.free_r2[row, j]
            if f > 0.0:
                ex = dx - P.step * T.dir_cos[j]
                ey = dy - P.step * T.dir_sin[j]
                if ex * ex + ey * ey < P.emission_cutoff2:
                    pred = f * (carry + around / width) + (1.0 - P.look_p) * q[j]
                    new[j] = pred * _gauss(ex, ey, P.var_step)
                    e_gauss += new[j]
            if not everything:  # slide the window on to sector jj + 1
                enter = look_mass[(jj + half + 1) % n_dir]
                leave = look_mass[(jj - half) % n_dir]
                holding += (enter > 0.0) - (leave > 0.0)
                carry = max(carry + enter - leave, 0.0) if holding > 0 else 0.0
        if e_gauss > 0.0:
            for k in range(n_dir):
                q[k] = 0.0
            for jj in range(lo, hi + 1):
                j = jj % n_dir
                q[j] = new[j] / e_gauss
        else:  # no free heading explains the step: keep the prediction
            _predict(P, row, n_dir, q, look_mass, around, width, new)
        e_search = (1.0 - P.outlier) * e_gauss + floor

    # 4. Bayes' rule on (g, c), arrival included, normalised by the largest term.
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
                    e_route += (1.0 - P.outlier) * _gauss(ex, ey, P.var_step)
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


@hot
def _sector_range(P: BeliefParams, n_dir: int, dx: float, dy: float) -> tuple[int, int]:
    """Sectors (as an unwrapped range ``lo..hi``, at most ``n_dir`` long) whose step can land
    within the emission cutoff of the tracked step (dx, dy)."""
    d = np.hypot(dx, dy)
    if d <= 0.0:
        return 0, n_dir - 1
    c = (d * d + P.step * P.step - P.emission_cutoff2) / (2.0 * d * P.step)
    if c <= -1.0:
        return 0, n_dir - 1
    if c >= 1.0:
        return 0, -1  # none
    spread = math.acos(c)
    width = 2.0 * math.pi / n_dir
    theta = math.atan2(dy, dx)
    lo = int(np.floor((theta - spread) / width - 0.5))
    hi = int(np.ceil((theta + spread) / width - 0.5))
    if hi - lo + 1 >= n_dir:
        return 0, n_dir - 1
    return lo, hi


@hot
def _predict(
    P: BeliefParams,
    row: int,
    n_dir: int,
    q: np.ndarray,
    look_mass: np.ndarray,
    around: float,
    width: float,
    new: np.ndarray,
) -> None:
    """Replace the heading belief ``q`` by its one-step prediction (all sectors)."""
    half = P.half_sectors
    total = 0.0
    for j in range(n_dir):
        f = P.free_r2[row, j]
        new[j] = 0.0
        if f <= 0.0:
            continue
        carry = around / width
        for d in range(-half, half + 1) if 2 * half + 1 < n_dir else range(n_dir):
            carry += look_mass[(j + d) % n_dir] if 2 * half + 1 < n_dir else look_mass[d]
        new[j] = f * carry + (1.0 - P.look_p) * q[j]
        total += new[j]
    if total > 0.0:
        for j in range(n_dir):
            q[j] = new[j] / total
