"""Per-cell tables of a searcher's next step, for the ``model`` observation model.

From a cell centre, a heading sector is *free* when a step along it clears the walls by the body
margin and ends in a walkable cell (the crowd kernel's test). A look picks a free sector in view
with probability proportional to its ``r^2``, so the robot needs, per cell: ``r^2`` of each free
sector (0 where blocked), the sum over the sectors in view of each heading, and the sum over all;
and whether any destination can be labelled from the cell at all.
Computed once per (map, step, margin, field of view) and kept in memory.
"""

from __future__ import annotations

from typing import NamedTuple

import numba as nb
import numpy as np

from guide_env.config import Config
from guide_env.geometry.tables import Geometry, KernelGeometry, kernel_geometry, row_at

_CACHE: dict[tuple, MotionTables] = {}
_CACHE_SIZE = 64  # maps kept at once (as many as geometries: a pool's, in training)


class MotionTables(NamedTuple):
    free_r2: np.ndarray  # (n, D) float32 [m^2] r^2 of each free sector, 0 where a step is blocked
    view_r2: np.ndarray  # (n, D) float32 [m^2] sum of free_r2 over the sectors in view of each
    width_r2: np.ndarray  # (n,) float32 [m^2] sum of free_r2 over every sector
    label_any: np.ndarray  # (n,) bool: some destination is labellable from the cell (one read
    # instead of one per destination, each far apart in the (G, n) label table)


@nb.njit(cache=True)
def _tables(
    T: KernelGeometry, step: float, margin: float, half: int
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    n, n_dir = T.vis.shape
    free = np.zeros((n, n_dir), np.float32)
    view = np.zeros((n, n_dir), np.float32)
    width = np.zeros(n, np.float32)
    everything = 2 * half + 1 >= n_dir
    for row in range(n):
        x = T.centres[row, 0]
        y = T.centres[row, 1]
        total = 0.0
        for j in range(n_dir):
            r = T.vis[row, j]
            if r < step + margin:
                continue
            if row_at(T, x + step * T.dir_cos[j], y + step * T.dir_sin[j]) >= 0:
                free[row, j] = r * r
                total += r * r
        width[row] = total
        if everything:
            view[row, :] = total
            continue
        # a window sliding round the sectors; float32 values summed in float64 are exact (their
        # range spans far fewer than 53 bits), so this equals summing each window afresh
        s = 0.0
        for d in range(-half, half + 1):
            s += free[row, d % n_dir]
        view[row, 0] = s
        for k in range(1, n_dir):
            s += free[row, (k + half) % n_dir]
            s -= free[row, (k - 1 - half) % n_dir]
            view[row, k] = s
    return free, view, width


def motion_tables(geometry: Geometry, config: Config) -> MotionTables:
    """The tables of ``geometry`` for ``config``'s step, margin and field of view (cached)."""
    args = (config.step_length, config.body_margin, config.half_fov_sectors)
    key = (geometry.key, *args)
    tables = _CACHE.get(key) if geometry.key else None
    if tables is None:
        tables = MotionTables(
            *_tables(kernel_geometry(geometry), *args), geometry.label.any(axis=0)
        )
        if geometry.key:  # a geometry without a content key is not cached
            if len(_CACHE) >= _CACHE_SIZE:
                _CACHE.pop(next(iter(_CACHE)))
            _CACHE[key] = tables
    return tables
