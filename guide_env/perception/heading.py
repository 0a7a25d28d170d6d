"""The searcher's heading sector in the ``model`` observation model
(:mod:`guide_env.perception.model_filter`): its one-step prediction from the cell's tables
(:mod:`guide_env.perception.motion`) and the likelihood of a tracked step under it."""

from __future__ import annotations

import math

import numpy as np

from guide_env.geometry.tables import KernelGeometry
from guide_env.jit import hot
from guide_env.perception.belief import BeliefParams


@hot
def gauss(dx: float, dy: float, var: float) -> float:
    """Isotropic 2-D normal density of the error (dx, dy) with variance ``var`` per axis."""
    return np.exp(-(dx * dx + dy * dy) * (0.5 / var)) * (0.5 / (np.pi * var))


@hot
def search_step(
    T: KernelGeometry,
    P: BeliefParams,
    row: int,
    q: np.ndarray,
    new: np.ndarray,
    look_mass: np.ndarray,
    dx: float,
    dy: float,
) -> float:
    """Steps 2 and 3 of :func:`~guide_env.perception.model_filter.filter_step`: the searcher's
    next heading and the likelihood of the tracked step (dx, dy) under it, which is returned.
    ``q`` becomes the heading's posterior (``new`` and ``look_mass`` are work space). Only
    sectors whose step lands within the emission cutoff of the tracked step are scored:
    elsewhere the density is below the outlier floor."""
    n_dir = T.dir_cos.shape[0]
    floor = P.outlier * P.outlier_density
    width = P.width_r2[row]
    some = 0.5 * (P.step + P.margin) ** 2  # a free sector has r^2 of at least twice this
    if width < some:  # nothing free at all: the searcher stays where it is
        return (1.0 - P.outlier) * gauss(dx, dy, P.var_step) + floor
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
    e_gauss = _scored_sectors(T, P, row, q, new, look_mass, around, width, dx, dy, lo, hi)
    if e_gauss > 0.0:
        for k in range(n_dir):
            q[k] = 0.0
        j = lo % n_dir
        for _ in range(hi - lo + 1):
            q[j] = new[j] / e_gauss
            j = j + 1 if j + 1 < n_dir else 0
    else:  # no free heading explains the step: keep the prediction
        _predict(P, row, n_dir, q, look_mass, around, width, new)
    return (1.0 - P.outlier) * e_gauss + floor


@hot
def _scored_sectors(
    T: KernelGeometry,
    P: BeliefParams,
    row: int,
    q: np.ndarray,
    new: np.ndarray,
    look_mass: np.ndarray,
    around: float,
    width: float,
    dx: float,
    dy: float,
    lo: int,
    hi: int,
) -> float:
    """Predicted mass times the Gaussian density of the tracked step (dx, dy), into ``new[j]``
    for the sectors ``lo..hi`` (unwrapped); returns their sum. Each sector's look mass is a sum
    over the headings that have it in view, slid round the circle."""
    n_dir = T.dir_cos.shape[0]
    half = P.half_sectors
    everything = 2 * half + 1 >= n_dir
    carry = 0.0  # look mass landing on sector lo: the headings that have it in view
    holding = 0  # how many of those hold mass: none means exactly none lands, whatever
    # rounding the sliding sum has left
    if everything:
        for d in range(n_dir):
            carry += look_mass[d]
            holding += look_mass[d] > 0.0
    else:
        d = (lo - half) % n_dir
        for _ in range(2 * half + 1):
            carry += look_mass[d]
            holding += look_mass[d] > 0.0
            d = d + 1 if d + 1 < n_dir else 0
    e_gauss = 0.0
    j = lo % n_dir
    enter = (lo + half + 1) % n_dir  # the sectors the window takes in and lets go next
    leave = (lo - half) % n_dir
    for _ in range(hi - lo + 1):
        new[j] = 0.0
        f = P.free_r2[row, j]
        if f > 0.0:
            ex = dx - P.step * T.dir_cos[j]
            ey = dy - P.step * T.dir_sin[j]
            if ex * ex + ey * ey < P.emission_cutoff2:
                pred = f * (carry + around / width) + (1.0 - P.look_p) * q[j]
                new[j] = pred * gauss(ex, ey, P.var_step)
                e_gauss += new[j]
        if not everything:  # slide the window on to the next sector
            m_in = look_mass[enter]
            m_out = look_mass[leave]
            holding += (m_in > 0.0) - (m_out > 0.0)
            carry = max(carry + m_in - m_out, 0.0) if holding > 0 else 0.0
        j = j + 1 if j + 1 < n_dir else 0
        enter = enter + 1 if enter + 1 < n_dir else 0
        leave = leave + 1 if leave + 1 < n_dir else 0
    return e_gauss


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
    everything = 2 * half + 1 >= n_dir
    total = 0.0
    for j in range(n_dir):
        f = P.free_r2[row, j]
        new[j] = 0.0
        if f <= 0.0:
            continue
        carry = around / width
        if everything:
            for d in range(n_dir):
                carry += look_mass[d]
        else:
            d = (j - half) % n_dir
            for _ in range(2 * half + 1):
                carry += look_mass[d]
                d = d + 1 if d + 1 < n_dir else 0
        new[j] = f * carry + (1.0 - P.look_p) * q[j]
        total += new[j]
    if total > 0.0:
        for j in range(n_dir):
            q[j] = new[j] / total
