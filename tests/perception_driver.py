"""The robot's perception driven by chosen true positions through the per-row steps the episode
kernel runs (``guide_env.perception.state``): :func:`perceive_row` on every row after each model
step, :func:`update_if_due` on the rows in the map at each decision. For tests that choose the
positions rather than walk a crowd."""

from __future__ import annotations

import numba as nb
import numpy as np

from guide_env.config import Config
from guide_env.geometry import Geometry
from guide_env.geometry.tables import KernelGeometry, kernel_geometry
from guide_env.perception import BeliefParams, Perception, PerceptionState
from guide_env.perception.state import perceive_row, update_if_due


@nb.njit(cache=True)
def perceive_rows(
    T: KernelGeometry,
    P: BeliefParams,
    R: PerceptionState,
    step: int,
    x: np.ndarray,
    y: np.ndarray,
    present: np.ndarray,
) -> None:
    """Model step ``step`` of every row, as the episode kernel runs it after the crowd's step."""
    for i in range(x.shape[0]):
        perceive_row(T, P, R, i, step, x[i], y[i], present[i], True, R.scratch)


@nb.njit(cache=True)
def decide_rows(
    T: KernelGeometry, P: BeliefParams, R: PerceptionState, present: np.ndarray
) -> None:
    """A decision's update of the rows in the map, as the episode kernel runs it."""
    for i in range(present.shape[0]):
        if present[i]:
            update_if_due(T, P, R, i)


class Driver:
    """A :class:`Perception` of ``n`` rows and the episode kernel's two loops over its rows."""

    def __init__(self, geometry: Geometry, config: Config, seed: int, n: int) -> None:
        self.perception = Perception(geometry, config, seed, n)
        self.tables = kernel_geometry(geometry)

    def step(self, step: int, x: np.ndarray, y: np.ndarray, present: np.ndarray) -> None:
        """Track the rows at model step ``step`` from their true positions ``x, y`` [m]."""
        p = self.perception
        perceive_rows(
            self.tables,
            p.params,
            p.state,
            int(step),
            np.ascontiguousarray(x, np.float64),
            np.ascontiguousarray(y, np.float64),
            np.ascontiguousarray(present, np.bool_),
        )

    def decide(self, present: np.ndarray) -> None:
        """A decision: the ``paper`` model's update of the rows in the map."""
        p = self.perception
        decide_rows(self.tables, p.params, p.state, np.ascontiguousarray(present, np.bool_))
