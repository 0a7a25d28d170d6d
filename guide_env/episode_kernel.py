"""One compiled call per robot decision: the crowd's steps, each followed by the tracker and
(``model`` observations) the belief's step, then (``paper``) the window's belief update. Fusing
them keeps the environment's per-decision cost near numba's call overhead, which a call per model
step and per stage would multiply (see benchmarks/bench_env.py).
"""

from __future__ import annotations

import numba as nb
import numpy as np

from guide_env.crowd.kernels import (
    ARRIVED,
    EXPLORE,
    GAVE_UP,
    ROUTE,
    STAND,
    WAITING,
    KernelParams,
    PedState,
    walk,
)
from guide_env.geometry.tables import KernelGeometry
from guide_env.perception.belief import BeliefParams
from guide_env.perception.model_filter import guided_row
from guide_env.perception.perception import perceive_row, update_if_due


@nb.njit(cache=True)
def advance_observed(
    g: tuple,
    p: tuple,
    s_: tuple,
    t0: int,
    n_steps: int,
    stand_at: np.ndarray,
    stand_steps: int,
    tracker: tuple,
    bp: tuple,
    update: bool,
    present: np.ndarray,
) -> None:
    """Advance every pedestrian through model steps ``t0 .. t0 + n_steps - 1``; a pedestrian
    whose guidance begins at step ``stand_at[i]`` stands from then on for ``stand_steps``. After
    each step the tracker observes those in the map; with ``update``, beliefs are then updated.
    ``present`` receives who is in the map at the end.

    The geometry, parameters, state and belief parameters come as plain tuples of the named tuples'
    fields (``tuple(kernel_geometry(...))`` etc.): numba types a plain tuple three times faster
    than a named one, and this call is made at every decision."""
    G = KernelGeometry(*g)
    P = KernelParams(*p)
    S = PedState(*s_)
    BP = BeliefParams(*bp)
    (was_present, keys, window, count, used, velocity, belief, heading, prior, scratch, sigma,
     n_scans, dt) = tracker  # fmt: skip
    no_record = np.zeros((0, 0, 2))
    for i in range(S.x.shape[0]):
        mode = S.mode[i]
        if (mode == WAITING and S.entry_step[i] >= t0 + n_steps) or (
            (mode == ARRIVED or mode == GAVE_UP) and not was_present[i]
        ):
            present[i] = False
            continue
        for k in range(n_steps):
            step = t0 + k
            if stand_at[i] == step and (S.mode[i] == EXPLORE or S.mode[i] == ROUTE):
                S.mode[i] = STAND
                S.stand[i] = stand_steps
                if BP.model:
                    guided_row(belief, i)  # the robot knows it is explaining the route
            walk(G, P, S, i, step, 1, no_record)
            m = S.mode[i]
            here = m == EXPLORE or m == ROUTE or m == STAND
            perceive_row(
                G, BP, i, step + 1, S.x[i], S.y[i], here, was_present, keys, window, count,
                used, velocity, belief, heading, prior, scratch, sigma, n_scans, dt,
            )  # fmt: skip
        m = S.mode[i]
        present[i] = m == EXPLORE or m == ROUTE or m == STAND
        if update and present[i]:
            update_if_due(G, BP, i, window, count, used, belief)
