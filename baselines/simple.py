"""The paper's two heuristic baselines (docs/MODEL.md section 5.2) and the do-nothing reference.

- ``keep`` (:class:`KeepAgent`): never initiates; the unguided crowd, for comparison.
- ``now`` (:class:`NowAgent`, pi-Now): whenever the robot is available, initiate to the unserved
  pedestrian who entered first ("the earlier the better").
- ``uncertainty`` (:class:`UncertaintyAgent`, pi-UncertaintyDetect): whenever available, initiate
  to the unserved pedestrian with the highest P(uncertain), once that exceeds a threshold (0.9).

Neither heuristic ever aborts a switch. Who counts as a candidate: every pedestrian the view
offers (``RobotView.candidates``: not yet served and no robot's target), *including* ones
already attempted (a switch that was aborted leaves them unserved and still lost; a failed switch
means they left, so they are no longer in view).
"""

from __future__ import annotations

import abc

import numpy as np

from baselines.agent import Agent
from guide_env.robot import RobotMode
from guide_env.view import RobotView
from guide_env.world import Action, GuidanceWorld


class KeepAgent(Agent):
    """Never initiates guidance: the robot only does its background task."""

    name = "keep"

    def act(self, view: RobotView) -> Action:
        return Action.keep()


class _ServingAgent(Agent):
    """A heuristic that, when available, picks one candidate (or none) and initiates to it."""

    def act(self, view: RobotView) -> Action:
        if view.mode != RobotMode.AVAILABLE:
            return Action.keep()
        row = self.choose(view, self.candidates(view))
        if row < 0:
            return self.idle(view)
        return Action.initiate(int(view.pedestrians.ids[row]))

    @abc.abstractmethod
    def choose(self, view: RobotView, candidates: np.ndarray) -> int:
        """The view row to initiate to among the ``candidates`` mask, or -1 to keep course."""

    def candidates(self, view: RobotView) -> np.ndarray:
        """Mask of view rows that may be offered guidance (the view's)."""
        return view.candidates


class NowAgent(_ServingAgent):
    """pi-Now: serve the unserved pedestrian who entered first, at the first opportunity."""

    name = "now"

    def choose(self, view: RobotView, candidates: np.ndarray) -> int:
        if not candidates.any():
            return -1
        # Entered first = longest in the map. Rows are in id (arrival) order, and argmax takes
        # the first maximum, so pedestrians who entered in the same step go by arrival order.
        age = np.where(candidates, view.pedestrians.time_in_map, -np.inf)
        return int(np.argmax(age))


TIE = 1e-6  # [-] P(uncertain) this close to the highest counts as equally high


class UncertaintyAgent(_ServingAgent):
    """pi-UncertaintyDetect: serve the most likely lost pedestrian once P(uncertain) > threshold."""

    name = "uncertainty"

    def __init__(
        self, world: GuidanceWorld, seed: int = 0, robot: int = 0, threshold: float = 0.9
    ) -> None:
        if not 0.0 <= threshold < 1.0:
            raise ValueError(f"threshold is a probability in [0, 1), got {threshold!r}")
        super().__init__(world, seed=seed, robot=robot)
        self.threshold = float(threshold)

    def choose(self, view: RobotView, candidates: np.ndarray) -> int:
        if not candidates.any():
            return -1
        # Ties go to the lower row, i.e. the earlier arrival. A tie is within TIE: a belief sure
        # of several searchers gives them P(uncertain) that differ only by rounding.
        p = np.where(candidates, view.pedestrians.p_uncertain, -np.inf)
        best = p.max()
        return int(np.argmax(p >= best - TIE)) if best > self.threshold else -1
