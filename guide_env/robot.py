"""The robot's task switching (docs/MODEL.md section 3): available, switching, guiding.

The robot's own background task runs while it is AVAILABLE. Initiating guidance costs a switch
(``switch_cost``: preparing and approaching, the target keeps walking); the target then stands
for the joint grounding and route explanation (``guide_cost``). With ``robot_occupancy`` at
``"switch"`` (the paper's accounting) the robot is back at its task when the switch ends; with
``"switch_and_guide"`` it is GUIDING beside the target until the explanation ends. A switch
fails if the target leaves (arrives or gives up) before it completes; the robot may also abort
it. A target may decline the offer when the switch completes (``acceptance`` below 1): the robot
is then back at its task at once, in either accounting.

A robot that drives (``robot_motion="drive"``) has a position; its switch lasts until it reaches
the target (the world computes the approach when the switch starts) and fails if it never does.
While available it may be sent to a waiting point: it drives there, available all the way.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from enum import IntEnum

import numpy as np

from guide_env.config import Config


class RobotMode(IntEnum):
    AVAILABLE = 0
    SWITCHING = 1
    GUIDING = 2


@dataclass
class Service:
    """One attempted task switch and how it ended."""

    target: int  # pedestrian (arrival index)
    start_step: int  # model step the switch began
    outcome: str = "switching"  # switching | guiding | completed | failed | aborted | refused
    guide_step: int = -1  # model step the guidance began (or the offer was declined)
    declines: bool = False  # the target will decline the offer (the world knows, not the robot)
    reaches: bool = True  # the switch reaches its target unless it leaves (a drive may not)


@dataclass
class Robot:
    """The task-switch state machine, advanced a stretch of model steps at a time."""

    config: Config
    mode: RobotMode = RobotMode.AVAILABLE
    target: int = -1
    remaining_steps: int = 0  # left in the current mode
    undeployed_steps: int = 0
    deployed_steps: int = 0
    services: list[Service] = field(default_factory=list)
    position: np.ndarray | None = None  # (2,) [m] where a driving robot is; None: no body
    heading: float = 0.0  # [rad] where it faces: the direction of its last move
    approach: np.ndarray | None = None  # (n, 3) its poses (x, y, heading) along the switch
    driven: float = 0.0  # [m] distance driven so far
    way: np.ndarray | None = None  # (n, 3) its poses on the way to a waiting point, from way_start
    way_start: int = 0  # the model step it was sent there
    goal: int = -1  # the waiting point it was last sent to and has not left for a visitor

    def __post_init__(self) -> None:
        if self.position is not None:
            self.position = np.array(self.position, dtype=np.float64)  # its own
        self.switch_steps = self.config.switch_steps
        self.guide_steps = self.config.guide_steps  # the target's stand
        self.guides = self.config.robot_guides  # the robot stays through the stand

    @property
    def attempted_switches(self) -> int:
        return len(self.services)

    @property
    def failed_switches(self) -> int:
        """Switches that ended because the target left first."""
        return sum(s.outcome == "failed" for s in self.services)

    @property
    def refused_offers(self) -> int:
        """Switches that ended with the target declining the offer."""
        return sum(s.outcome == "refused" for s in self.services)

    def can_initiate(self) -> bool:
        return self.mode == RobotMode.AVAILABLE

    def initiate(
        self,
        target: int,
        step: int,
        declines: bool = False,
        approach: np.ndarray | None = None,
        reaches: bool = True,
    ) -> int:
        """Begin switching to ``target`` at model step ``step`` (the caller has checked the
        target is eligible; ``declines``: the target will turn the offer down); returns the
        model step guidance will begin, the one place that decides it. A driving robot gives
        its ``approach`` (its pose at each step of the switch) and whether it ``reaches`` the
        target at the approach's end."""
        if not self.can_initiate():
            raise RuntimeError(f"robot is {self.mode.name}, it cannot initiate guidance")
        self.settle(step)
        self.goal = -1  # it leaves its waiting point for the visitor
        steps = self.switch_steps if approach is None else len(approach) - 1
        self.mode = RobotMode.SWITCHING
        self.target = target
        self.remaining_steps = steps
        self.approach = approach
        service = Service(target=target, start_step=step, declines=declines, reaches=reaches)
        self.services.append(service)
        return step + steps

    def where(self, step: int) -> np.ndarray | None:
        """[m] a driving robot's position at model step ``step``, a copy (None: it has no
        body)."""
        if self.position is None:
            return None
        return self.poses(step, step + 1)[0, :2]

    def poses(self, first: int, stop: int) -> np.ndarray:
        """A driving robot's poses (x, y, heading) at model steps ``first .. stop - 1``."""
        if self.approach is not None and self.mode == RobotMode.SWITCHING:
            path, start = self.approach, self.services[-1].start_step
        elif self.way is not None:
            path, start = self.way, self.way_start
        else:
            return np.tile([*self.position, self.heading], (stop - first, 1))
        return path[np.clip(np.arange(first, stop) - start, 0, len(path) - 1)]

    def move(self, step: int, way: np.ndarray, goal: int) -> None:
        """Drive to waiting point ``goal`` from model step ``step``, its poses on the ``way``
        (row 0: where it is now), staying available."""
        if not self.can_initiate():
            raise RuntimeError(f"robot is {self.mode.name}, it cannot move to wait")
        self.settle(step)
        self.way, self.way_start, self.goal = way, step, goal

    def settle(self, step: int) -> None:
        """A driving robot on its way to a waiting point stops where it is at model step
        ``step``, the way so far counted (before a switch or a new way, and at the end)."""
        if self.way is not None:
            self._walk(self.way, step - self.way_start)
            self.way = None

    def _stop(self, step: int) -> None:
        """A driving robot's switch ends at ``step``: it stays where it has got to."""
        if self.approach is None:
            return
        self._walk(self.approach, step - self.services[-1].start_step)
        self.approach = None

    def _walk(self, path: np.ndarray, k: int) -> None:
        """The robot went the first ``k`` steps of ``path`` (its poses): it stands at the last,
        the distance counted."""
        driven = path[: min(max(k, 0), len(path) - 1) + 1]
        self.position = driven[-1, :2].copy()
        self.heading = float(driven[-1, 2])
        self.driven += float(np.hypot(*np.diff(driven[:, :2], axis=0).T).sum())

    def steps_to_release(self) -> int:
        """Model steps until the service under way completes (0 if available), unless the
        target leaves during the switch."""
        if self.mode == RobotMode.SWITCHING and self.guides and not self.services[-1].declines:
            return self.remaining_steps + self.guide_steps
        return self.remaining_steps

    def abort(self, step: int) -> None:
        """Abort the switch under way at model step ``step``."""
        if self.mode != RobotMode.SWITCHING:
            raise RuntimeError(f"robot is {self.mode.name}: only a switch can be aborted")
        self.services[-1].outcome = "aborted"
        self._stop(step)
        self._release()

    def advance(self, step: int, n_steps: int, leave_step: int) -> tuple[int, str | None, int]:
        """Account model steps ``step + 1 .. step + n_steps``; the target is gone from model
        step ``leave_step`` on (any larger number: it stays). Returns the deployed steps (the
        first ones of the stretch: a robot is deployed until it is released), the service's end
        in the stretch (``"completed"``, ``"failed"``, ``"refused"`` or None) and the step it
        ended at.

        A switch fails at the first step the target is gone, also the step it would complete;
        else the target's stand begins there. A robot that guides is GUIDING through the stand
        (``guide_steps``) and the service completes at its last step; otherwise the service
        completes as the switch does, the stand still ahead of the target."""
        if self.mode == RobotMode.AVAILABLE:
            self.idle(n_steps)
            return 0, None, -1
        last = step + n_steps
        if self.mode == RobotMode.SWITCHING:
            switched = step + self.remaining_steps  # the step the switch completes
            if not self.services[-1].reaches:  # a drive that never gets there
                leave_step = min(leave_step, switched)
            gone = max(step + 1, leave_step)
            if gone <= min(switched, last):
                self.services[-1].outcome = "failed"
                self._stop(gone)
                return self._end(step, gone, last, "failed")
            if switched > last:
                return self._busy(n_steps)
            self._stop(switched)
            self.services[-1].guide_step = switched
            if self.services[-1].declines:  # the offer is made and turned down
                self.services[-1].outcome = "refused"
                return self._end(step, switched, last, "refused")
            if not self.guides:
                self.services[-1].outcome = "completed"
                return self._end(step, switched, last, "completed")
            self.deployed_steps += switched - step
            self.mode = RobotMode.GUIDING
            self.remaining_steps = self.guide_steps
            self.services[-1].outcome = "guiding"
            deployed, event, at = self.advance(switched, last - switched, leave_step)
            return switched - step + deployed, event, at
        done = step + self.remaining_steps  # the step the guidance completes
        if done > last:
            return self._busy(n_steps)
        self.services[-1].outcome = "completed"
        return self._end(step, done, last, "completed")

    def _busy(self, n_steps: int) -> tuple[int, None, int]:
        self.deployed_steps += n_steps
        self.remaining_steps -= n_steps
        return n_steps, None, -1

    def _end(self, step: int, at: int, last: int, event: str) -> tuple[int, str, int]:
        """The service ends at step ``at``; the robot is available for the rest up to ``last``."""
        self.deployed_steps += at - step
        self._release()
        self.idle(last - at)
        return at - step, event, at

    def idle(self, n_steps: int) -> None:
        """Account ``n_steps`` during which the robot stays available (its own task runs)."""
        self.undeployed_steps += n_steps

    def _release(self) -> None:
        self.mode = RobotMode.AVAILABLE
        self.target = -1
        self.remaining_steps = 0
        self.approach = None
