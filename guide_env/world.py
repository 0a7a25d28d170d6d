"""One episode of the guidance world: the crowd, the robots' task switching and perception.

Kept apart from the Gymnasium and PettingZoo classes (which only encode and decode), so both run
exactly the same world. Time advances one *decision* at a time (``decision_period``, three model
steps); every robot acts at each decision, in index order.
"""

from __future__ import annotations

import itertools
from collections.abc import Callable

import numpy as np

from guide_env.actions import ABORT, INITIATE, KEEP, MOVE, Action, Outcome
from guide_env.bodies import Bodies
from guide_env.config import Config
from guide_env.course import KeepingCourse
from guide_env.crowd.kernels import empty_state, in_map_rows, kernel_params
from guide_env.crowd.population import (
    Crowd,
    declines,
    find_hazard,
    unguided_travel_times,
    walk_on,
)
from guide_env.episode_kernel import (
    EpisodeKernel,
    RunArgs,
    RunPlan,
    SharedArgs,
    kernel_args,
    nameable,
)
from guide_env.episode_report import episode_report
from guide_env.geometry import Geometry
from guide_env.geometry.tables import kernel_geometry
from guide_env.maps.model import MapSpec
from guide_env.perception import Perception
from guide_env.perception.belief import belief_params
from guide_env.robot import RobotMode
from guide_env.view import RobotView, ViewArgs, assign_slots, offerable, snapshot

DEFAULT_SLOTS = 24  # observation slots of the environments
MAX_ROBOTS = 8  # robots of a fleet at most, for the benchmark and training


class GuidanceWorld(KeepingCourse):
    """The simulation behind both environments. Call :meth:`reset` before :meth:`decide`."""

    def __init__(
        self,
        spec: MapSpec,
        geometry: Geometry,
        config: Config,
        n_robots: int = 1,
        n_slots: int = DEFAULT_SLOTS,
    ) -> None:
        if n_robots < 1:
            raise ValueError(f"n_robots must be at least 1, got {n_robots}")
        if n_slots < 1:
            raise ValueError(f"n_slots must be at least 1, got {n_slots}")
        self.spec = spec
        self.geometry = geometry
        self.config = config
        self.n_robots = n_robots
        self.n_slots = n_slots
        self.n_decisions = config.n_decisions
        self._g = kernel_geometry(geometry)
        self._p = kernel_params(config)
        self._bp = belief_params(config, geometry, find_hazard(geometry, config))
        self.shared_args = SharedArgs(tuple(self._g), tuple(self._p), tuple(self._bp))
        self._steps_per_decision = config.steps_per_decision
        longest = (config.approach_steps if config.drives else config.switch_steps) + 1
        # the last model step of an episode: its decisions, then a service carried through
        self._last_step = config.n_decisions * config.steps_per_decision + longest
        self._last_step += config.guide_steps + config.refusal_steps
        self.bodies = Bodies(spec, geometry, config, n_robots, self._last_step)
        self._walker = empty_state(1)  # a served or refused target's remaining walk, at the end
        # watcher(world, actions, outcomes) after every decision; runs then go one at a time
        self.watchers: list[Callable[[GuidanceWorld, list[Action], list[Outcome]], None]] = []
        # [s] deployed time of k steps in a decision, added step by step as the robot deploys
        self._dt_sums = list(
            itertools.accumulate([config.dt] * self._steps_per_decision, initial=0.0)
        )

    # --- episode lifecycle ---
    def reset(self, seed: int) -> None:
        self.seed = int(seed)
        self.inflow = self.config.episode_inflow(self.seed)
        cfg = self.config
        if self.inflow != cfg.inflow:  # a mix of densities: this episode's crowd
            cfg = cfg.replace(inflow=self.inflow, inflow_max=0.0)
        self.crowd = Crowd(self.geometry, cfg, self.seed)
        n = len(self.crowd.arrivals)
        self.twin_time, self.twin_censored = unguided_travel_times(
            self.geometry, cfg, self.crowd.arrivals
        )
        self.actual_time = self.twin_time.copy()
        self.actual_censored = self.twin_censored.copy()
        self.perception = Perception(self.geometry, cfg, self.seed, n, self._bp)
        self.robots = self.bodies.robots()
        self.served = np.zeros(n, dtype=bool)
        self.attempted = np.zeros(n, dtype=bool)
        self.refused = np.zeros(n, dtype=bool)  # declined an offer
        self.closed = np.zeros(n, dtype=bool)  # offered nothing more: served or refused
        self.declines = declines(self.seed, n, cfg.acceptance)  # hidden from every view
        self.saved = np.zeros(n)  # [s] per pedestrian, nonzero only for the guided and refused
        self.stand_at = np.full(n, -1, dtype=np.int64)  # model step a guidance begins
        self._present = np.zeros(n, dtype=bool)
        k = kernel_args(self._g, self._p, self.crowd.state, self.perception)
        self.decision = 0
        self.slots = np.full(self.n_slots, -1, dtype=np.int64)  # pedestrian id per slot
        self.overflow = 0  # decisions at which some pedestrian in the map had no slot
        self.overflow += bool(assign_slots(self._present, self.slots))
        self._views: dict[int, RobotView] = {}
        self._targets = np.full(self.n_robots, -1, dtype=np.int64)  # each robot's, for kernels
        p = self.perception.state  # read by views, never written there
        # what every view is built from, by batched observation too
        self.view_args = ViewArgs(
            self._present,
            p.window,
            p.velocity,
            p.belief,
            p.heading,
            self.crowd.state.age,
            self.served,
            self.attempted,
            self._targets,
            self.slots,
            self.closed,
            p.last_seen,
        )
        self.run_args = RunArgs(
            k.crowd,
            k.perception,
            self.stand_at,
            self._present,
            self.slots,
            self.closed,
            self._targets,
            self.declines,
            self.bodies.poses,
            self.bodies.sensor,
        )
        self.view_tuple = tuple(self.view_args)  # as compiled calls take them
        self.kernel = EpisodeKernel(self.shared_args, self.run_args)

    def run(self, plan: RunPlan) -> tuple[int, int]:
        """Run ``plan`` (:meth:`begin`'s) in the episode kernel: the decisions run and at how
        many some pedestrian found no slot, for :meth:`finish`."""
        return self.kernel.run(plan)

    @property
    def time(self) -> float:
        return self.crowd.time

    @property
    def done(self) -> bool:
        return self.decision >= self.n_decisions

    def present(self) -> np.ndarray:
        """Mask of pedestrians in the map now (read-only)."""
        v = self._present.view()
        v.flags.writeable = False
        return v

    def eligible(self, pedestrian: int) -> str:
        """Why ``pedestrian`` cannot be a target now, or "" if it can (the rule: offerable)."""
        self._sync_targets()  # robots that acted before in this decision
        inside = 0 <= pedestrian < len(self.served)
        if inside and offerable(pedestrian, self._present, self.closed, self._targets):
            return ""
        if not inside or not self._present[pedestrian]:
            modes = self.crowd.state.mode[pedestrian : pedestrian + 1] if inside else []
            unseen = bool(in_map_rows(np.asarray(modes)).any())  # in the map, not yet seen
            return f"pedestrian {pedestrian} is {'not yet seen' if unseen else 'not in the map'}"
        if self.served[pedestrian]:
            return f"pedestrian {pedestrian} was already guided"
        if self.refused[pedestrian]:
            return f"pedestrian {pedestrian} has declined an offer"
        return f"pedestrian {pedestrian} is already another robot's target"

    def decide(self, actions: list[Action]) -> list[Outcome]:
        """Apply one action per robot (in index order), then advance one decision period."""
        return self.finish(*self.run(self.begin(actions, 1)))[0]

    def has_choice(self, robot: int = 0) -> bool:
        """Whether ``robot`` has a choice now: it is available and its action mask allows some
        pedestrian or, where it may be sent to wait, some waiting point."""
        if self.robots[robot].mode != RobotMode.AVAILABLE:
            return False
        return self.n_waits > 0 or nameable(self.slots, self._present, self.closed, self._targets)

    @property
    def n_waits(self) -> int:
        """The waiting points a robot may be sent to (0: it waits in place)."""
        return self.bodies.n_waits

    def begin(self, actions: list[Action], max_decisions: int) -> RunPlan:
        """Apply one action per robot (in index order) and plan up to ``max_decisions``
        decisions (keeping course after the first), for
        :meth:`run`. The run stops
        early where a service ends or, if a robot is available, where it could offer guidance;
        :meth:`finish` accounts for it."""
        if self.done:
            raise RuntimeError("the episode is over: call reset()")
        if len(actions) != self.n_robots:
            raise ValueError(f"expected {self.n_robots} actions, got {len(actions)}")
        self._actions, self._first = actions, [self._apply(r, a) for r, a in enumerate(actions)]
        t0, spd = self.crowd.step_index, self._steps_per_decision
        limit = min(1 if self.watchers else max_decisions, self.n_decisions - self.decision)
        seek = False
        for robot in self.robots:
            if robot.mode == RobotMode.AVAILABLE:
                seek = True
                if self.n_waits:  # it has a choice at every decision
                    limit = 1
            else:  # the decision in which the service completes, unless the target leaves first
                limit = min(limit, -(-robot.steps_to_release() // spd))
        self._t0 = t0
        self.bodies.look(self.robots, t0, limit * spd)
        final = self.decision + limit == self.n_decisions
        guide, pause = self.config.guide_steps, self.config.refusal_steps
        return RunPlan(self.run_args, t0, spd, limit, guide, pause, seek, final)

    def finish(self, ran: int, overflow: int) -> tuple[list[Outcome], list[Outcome]]:
        """Account for the ``ran`` decisions the kernel ran since :meth:`begin`: the first
        decision's outcomes (one per robot), then the outcomes of the later decisions in which
        the robot (a run of several has one) was deployed or a service ended."""
        t0, spd = self._t0, self._steps_per_decision
        self.crowd.step_index = t0 + ran * spd
        first, later = self._first, []
        changed = False  # some robot's target changed: the kernels' copy follows
        for robot, out in zip(self.robots, first, strict=True):
            target = robot.target
            deployed, event, at = robot.advance(t0, ran * spd, self._leave_step(target))
            out.deployed = self._dt_sums[min(deployed, spd)]
            for d in range(1, -(-deployed // spd)):  # later decisions with deployment
                later.append(Outcome(deployed=self._dt_sums[min(deployed - d * spd, spd)]))
            if event is not None:
                changed = True
                ended = out if at <= t0 + spd else later[-1]  # the run's last decision
                self._end_service(event, target, ended)
        self.decision += ran
        self.overflow += overflow
        if self.done:
            self._drain([later[-1]] if later else first)
            for robot in self.robots:
                robot.settle(self.crowd.step_index)  # the way driven to wait is counted
            changed = True
        if changed:
            self._sync_targets()
        if self._views:
            self._views = {}  # views of earlier decisions expire
        for watcher in self.watchers:
            watcher(self, self._actions, first)
        return first, later

    def _sync_targets(self) -> None:
        """The kernels' copy of every robot's target, after an action that sets or clears one
        and after services end (nothing else changes a target)."""
        for k, robot in enumerate(self.robots):
            self._targets[k] = robot.target

    def _leave_step(self, pedestrian: int) -> int:
        """The model step from which ``pedestrian`` is gone from the map (read off its exit
        age; a number past any episode while it is still walking or not a target)."""
        s = self.crowd.state
        if pedestrian < 0 or s.exit_age[pedestrian] < 0:
            return 2**62
        return int(s.entry_step[pedestrian] + s.exit_age[pedestrian])

    def _apply(self, r: int, action: Action) -> Outcome:
        robot = self.robots[r]
        if action.kind == KEEP:
            return Outcome()
        if action.kind == ABORT:
            if robot.mode != RobotMode.SWITCHING:
                return Outcome(invalid=True, reason=f"robot {r} has no switch to abort")
            self.stand_at[robot.target] = -1
            robot.abort(self.crowd.step_index)
            self._sync_targets()
            return Outcome()
        if action.kind == MOVE:
            return self._move(r, action.target)
        if action.kind != INITIATE:
            return Outcome(invalid=True, reason=f"unknown action kind {action.kind!r}")
        if not robot.can_initiate():
            return Outcome(invalid=True, reason=f"robot {r} is {robot.mode.name}")
        why = self.eligible(action.target)
        if why:
            return Outcome(invalid=True, reason=why)
        # The target stands for the explanation once the switch is done, if it is still there.
        declines = bool(self.declines[action.target])
        args = (self._g, self._p, self.crowd.state, self.perception.state, robot, action.target)
        approach, reaches = self.bodies.approach(*args, self.crowd.step_index, self._walker)
        self.stand_at[action.target] = robot.initiate(
            action.target, self.crowd.step_index, declines, approach, reaches
        )
        self.attempted[action.target] = True
        self._sync_targets()
        return Outcome()

    def _move(self, r: int, point: int) -> Outcome:
        """Send robot ``r`` to waiting point ``point`` (if it is going there, it goes on)."""
        robot = self.robots[r]
        if not self.n_waits:
            why = "the robot waits in place: waiting points need config waiting='points'"
            return Outcome(invalid=True, reason=why)
        if not robot.can_initiate():
            return Outcome(invalid=True, reason=f"robot {r} is {robot.mode.name}")
        if not 0 <= point < self.n_waits:
            why = f"waiting point {point} is not one of the map's 0 .. {self.n_waits - 1}"
            return Outcome(invalid=True, reason=why)
        if robot.goal != point:
            self.bodies.send(robot, point, self.crowd.step_index)
        return Outcome()

    def _end_service(self, event: str, pedestrian: int, out: Outcome) -> None:
        """Account a service that ended with ``event`` (its robot's) into ``out``: a guided
        or refused visitor's travel time is that of its remaining walk, a failed switch counts."""
        if event == "failed":
            out.failed += 1
            return
        guided = event == "completed"
        cfg = self.config
        ahead = self.stand_at[pedestrian] >= self.crowd.step_index  # its stand is still ahead
        stand = (cfg.guide_steps if guided else cfg.refusal_steps) if ahead else 0
        steps, self.actual_censored[pedestrian] = walk_on(
            self._g, self._p, self.crowd.state, pedestrian, self._walker, stand, guided
        )
        self.actual_time[pedestrian] = steps * cfg.dt
        saved = self.twin_time[pedestrian] - self.actual_time[pedestrian]
        self.saved[pedestrian] = saved
        self.closed[pedestrian] = True
        if guided:
            self.served[pedestrian] = True
            out.completed += 1
        else:
            self.refused[pedestrian] = True
            out.refused += 1
        out.saved += saved

    def _drain(self, outcomes: list[Outcome]) -> None:
        """Services under way when the episode ends are carried through and accounted in full;
        the slots then follow who is left."""
        while busy := [r for r in self.robots if r.mode != RobotMode.AVAILABLE]:
            before = [r.undeployed_steps for r in self.robots]
            t0 = self.crowd.step_index
            # a guided target stands until its guidance ends; a switch's target may leave at
            # any step, which ends the switch (and, with the last, the drain) there
            n = min(r.remaining_steps if r.mode == RobotMode.GUIDING else 1 for r in busy)
            self.bodies.look(self.robots, t0, n)
            self.kernel.carry_on(t0, n, self.config.guide_steps, self.config.refusal_steps)
            self.crowd.step_index += n
            for robot, out in zip(self.robots, outcomes, strict=True):
                target = robot.target
                deployed, event, _ = robot.advance(t0, n, self._leave_step(target))
                for _ in range(deployed):  # step by step, as a decision adds them
                    out.deployed += self.config.dt
                if event is not None:
                    self._end_service(event, target, out)
            for r, b in zip(self.robots, before, strict=True):
                r.undeployed_steps = b  # the robot's own time after the episode is not counted
        self.overflow += bool(assign_slots(self._present, self.slots))

    # --- what agents and reports see ---
    def view(self, robot: int = 0) -> RobotView:
        """What ``robot`` may know now (the same object for every call within a decision)."""
        if not 0 <= robot < self.n_robots:
            raise ValueError(f"robot must be in [0, {self.n_robots}), got {robot}")
        view = self._views.get(robot)
        if view is None:
            view = self._views[robot] = self._build_view(robot)
        return view

    def _build_view(self, robot: int) -> RobotView:
        args = (self.view_args, robot, self.robots[robot], self.time, self.decision)
        return snapshot(*args, self.config.dt, self.crowd.step_index, self.bodies.waiting)

    def remaining_time(self, robot: int) -> float:
        """[s] left in ``robot``'s current switch or guidance (its view's ``remaining_time``)."""
        return self.robots[robot].remaining_steps * self.config.dt

    def metrics(self) -> dict[str, float]:
        """The episode's report (docs/MODEL.md section 6), for robots together; final once
        done."""
        return episode_report(self)
