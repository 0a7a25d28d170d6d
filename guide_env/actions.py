"""What a robot does at a decision, and how the decision went for it."""

from __future__ import annotations

from dataclasses import dataclass

KEEP, INITIATE, ABORT, MOVE = "keep", "initiate", "abort", "move"


@dataclass(frozen=True)
class Action:
    """What a robot does at a decision: keep course, initiate guidance to a pedestrian, abort,
    or move to a waiting point."""

    kind: str = KEEP
    target: int = -1  # pedestrian id (arrival index) for INITIATE, waiting point for MOVE

    @staticmethod
    def keep() -> Action:
        return _KEEP

    @staticmethod
    def initiate(pedestrian: int) -> Action:
        return Action(INITIATE, int(pedestrian))

    @staticmethod
    def abort() -> Action:
        return Action(ABORT)

    @staticmethod
    def move(point: int) -> Action:
        return Action(MOVE, int(point))


_KEEP = Action(KEEP)


def deployment_cost(kappa: float, deployed: float) -> float:
    """The net value's term for ``deployed`` seconds of robot time, minus ``kappa`` times them:
    a reward's ``deployment_cost``, and the episode report's net value less its saved time."""
    return -kappa * deployed


@dataclass
class Outcome:
    """How a decision went for one robot."""

    invalid: bool = False  # the action was not possible here and was ignored
    reason: str = ""
    saved: float = 0.0  # [s] pedestrian time saved by services ended in this decision (a
    # declined offer's visitor loses its stop: negative as a rule)
    deployed: float = 0.0  # [s] robot time spent switching or guiding in this decision
    completed: int = 0
    failed: int = 0
    refused: int = 0  # offers declined

    def reward_terms(self, kappa: float) -> dict[str, float]:
        """The decision's reward in its two terms: saved pedestrian time, minus ``kappa`` times
        the robot's deployed time."""
        return {"saved_time": self.saved, "deployment_cost": deployment_cost(kappa, self.deployed)}

    def reward(self, kappa: float) -> float:
        """The decision's reward: the sum of its :meth:`reward_terms`."""
        return float(self.saved + deployment_cost(kappa, self.deployed))

    def step_info(self, kappa: float) -> tuple[float, dict]:
        """The reward of the decision and the info both environments report with it."""
        return self.reward(kappa), {
            "invalid_action": self.invalid,
            "invalid_reason": self.reason,
            "reward_terms": self.reward_terms(kappa),
        }
