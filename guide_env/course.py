"""Keeping course to the next choice: the loops behind the environments' ``choices_only``
mode, where decisions without a choice are run through (for one robot in one call)."""

from __future__ import annotations

from guide_env.actions import Action, Outcome
from guide_env.robot import RobotMode


class KeepingCourse:
    """What a world adds for keeping course (:meth:`choose` and :meth:`advance_to_choice`
    for one robot, :meth:`keep_course` for a fleet): a base of
    :class:`~guide_env.world.GuidanceWorld`, built on its ``begin``, ``run``, ``finish`` and
    ``has_choice``."""

    def choose(self, action: Action) -> tuple[Outcome, int, list[Outcome]]:
        """Take ``action`` (the world's only robot's), then keep course until it has a choice
        again (:meth:`has_choice`) or the episode ends. Returns the action's outcome, the number of
        decisions kept course through after it and, in order, the outcomes of those in which
        the robot was deployed or a service ended."""
        self._one_robot()
        before = self.decision
        plan = self.begin([action], self.n_decisions - self.decision)  # may run on, keeping course
        first, later = self.finish(*self.run(plan))
        _, more = self.advance_to_choice()
        return first[0], self.decision - before - 1, later + more

    def advance_to_choice(self, until: int | None = None) -> tuple[int, list[Outcome]]:
        """Keep course until the robot (the world's only one) has a choice, or until
        decision ``until`` (default: the episode's end). Returns the decisions run and, in
        order, the outcomes of those in which the robot was deployed or a service ended (in the
        others nothing happened: their reward is zero)."""
        self._one_robot()
        until = self.n_decisions if until is None else until
        ran, out = 0, []
        while self.decision < until and not self.has_choice():
            before = self.decision
            plan = self.begin([Action.keep()], until - self.decision)
            first, later = self.finish(*self.run(plan))
            ran += self.decision - before
            out += [first[0], *later]
        return ran, out

    def keep_course(self, until: int | None = None) -> tuple[int, list[list[Outcome]]]:
        """Keep course, every robot, until some robot has a choice (:meth:`has_choice`) or
        until decision ``until`` (default: the episode's end): a fleet's ``choices_only``
        loop. Returns the decisions run and, in order, the first decision's outcomes (one per
        robot) of each run of the kernel. While every robot is available nobody is deployed, so
        a run goes on to where one could offer guidance; while one is busy, a run is one
        decision, whose outcomes are every robot's own."""
        until = self.n_decisions if until is None else until
        keep = [Action.keep()] * self.n_robots
        ran, out = 0, []
        while self.decision < until and not any(map(self.has_choice, range(self.n_robots))):
            before = self.decision
            idle = all(r.mode == RobotMode.AVAILABLE for r in self.robots)
            first, _ = self.finish(*self.run(self.begin(keep, until - before if idle else 1)))
            ran += self.decision - before
            out.append(first)
        return ran, out

    def _one_robot(self) -> None:
        if self.n_robots != 1:
            raise ValueError(f"keeping course to a choice needs one robot, not {self.n_robots}")
