"""Episodes recorded decision by decision, for replays (:mod:`guide_env.viz.replay_page`) and
episode plots.

An :class:`EpisodeRecorder` is a world watcher: attached to a world (``recorder.attach(env)``,
or passed as ``run_episode``'s ``after_decision``), it is called after every decision, whoever
drives the world (the Gymnasium or PettingZoo env, choices-only steps included, or the scripted
runner), and keeps one :class:`Recording` per episode. A recording holds what the robot saw (its
belief) beside what it could not (true positions, hidden modes, each pedestrian's unguided twin):
it is for people watching an episode, never an agent's input.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from guide_env.actions import ABORT, INITIATE, Action, Outcome
from guide_env.crowd.kernels import PAUSE, ROUTE, STAND, in_map_rows
from guide_env.crowd.population import unguided_trajectories
from guide_env.perception.belief import destination_marginal, p_uncertain
from guide_env.world import GuidanceWorld
from guide_env.world_of import world_of

SEARCHING, KNOWS_ROUTE, GUIDED = 0, 1, 2  # hidden modes as recorded
HIDDEN_MODES = ("searching", "knows the route", "guided")
EVENTS = ("initiate", "abort", "failed", "completed", "refused", "invalid")


@dataclass
class Recording:
    """One episode, one frame per decision (frame 0: the start, nobody in the map yet). Per
    frame: ``steps`` and ``counts``, each robot's (mode, target, seconds left) in ``robots`` and
    its pose in ``poses``, (saved, undeployed seconds, guided so far) in ``totals``;
    ``events`` as they happened.

    Frame ``k``'s pedestrians are rows ``offsets[k]:offsets[k + 1]`` of ``ids``, ``xy`` (true
    position), ``mode`` (:data:`HIDDEN_MODES`), ``p_uncertain`` and ``p_destination`` (the robot's
    belief: P(uncertain), and per destination P(goal), summed over certainty)."""

    world: GuidanceWorld = field(repr=False)  # the world it ran in, now maybe in a later episode
    label: str
    seed: int
    inflow: float
    parts: dict[str, Any] = field(repr=False)  # the episode's objects, replaced at a reset
    steps: list[int] = field(default_factory=list, repr=False)  # model step of each frame
    counts: list[int] = field(default_factory=list, repr=False)  # pedestrians in the map
    rows: dict[str, list[np.ndarray]] = field(default_factory=dict, repr=False)
    robots: list[np.ndarray] = field(default_factory=list, repr=False)  # (n_robots, 3) a frame
    # (n_robots, 3) a frame: each robot's pose, x, y [m] and heading [rad] (NaN: the lump-sum
    # robot has no body)
    poses: list[np.ndarray] = field(default_factory=list, repr=False)
    totals: list[tuple[float, float, int]] = field(default_factory=list, repr=False)
    events: list[dict[str, Any]] = field(default_factory=list, repr=False)
    last_decision: int = -1

    @classmethod
    def start(cls, world: GuidanceWorld, label: str) -> Recording:
        """A recording of the episode ``world`` runs, from its first decision on (frame 0 then
        is the empty start) or, attached later, from the one that just ran."""
        parts = {
            "crowd": world.crowd,
            "robots": world.robots,
            "served": world.served,
            "twin_time": world.twin_time,
            "actual_time": world.actual_time,
        }
        rec = cls(world, label, world.seed, world.inflow, parts)
        rec.rows = {"ids": [], "xy": [], "mode": [], "p_uncertain": [], "p_destination": []}
        if world.decision == 1:
            rec._frame(world, empty=True)
        return rec

    def add(self, world: GuidanceWorld, actions: list[Action], outcomes: list[Outcome]) -> None:
        """Frame the decision that just ran, and mark what the robots did (at its start: the last
        frame's time) and what ended (at its end, the last one's after the services carried
        through)."""
        t = world.time
        began = self.steps[-1] * world.config.dt if self.steps else t - world.config.decision_period
        for r, (action, out) in enumerate(zip(actions, outcomes, strict=True)):
            services = world.robots[r].services
            last = services[-1].target if services else -1
            if out.invalid:
                self._event(began, "invalid", r, action.target, reason=out.reason)
            elif action.kind == INITIATE:
                self._event(began, "initiate", r, action.target)
            elif action.kind == ABORT:
                self._event(began, "abort", r, last)
            if out.failed:
                self._event(t, "failed", r, last)
            if out.completed:
                self._event(t, "completed", r, last, saved=round(float(out.saved), 2))
            if out.refused:  # the offer declined: the visitor's stop is its loss
                self._event(t, "refused", r, last, saved=round(float(out.saved), 2))
        self._frame(world)
        self.last_decision = world.decision

    def _event(self, t: float, kind: str, robot: int, target: int, **extra: Any) -> None:
        self.events.append(
            {"t": round(t, 3), "kind": kind, "robot": robot, "target": int(target), **extra}
        )

    def _frame(self, w: GuidanceWorld, empty: bool = False) -> None:
        # everyone in the map, in id order, also those the robot's sensor has not seen yet
        s = w.crowd.state
        ids = np.zeros(0, dtype=np.int64) if empty else np.flatnonzero(in_map_rows(s.mode))
        belief = w.perception.state.belief[ids]
        knows = (s.mode[ids] == ROUTE) | ((s.mode[ids] == PAUSE) & (s.wp[ids] >= 0))
        mode = np.where(knows, KNOWS_ROUTE, SEARCHING)
        mode[(s.mode[ids] == STAND) | w.served[ids]] = GUIDED
        self.steps.append(0 if empty else int(w.crowd.step_index))
        self.counts.append(int(ids.size))
        for key, value in (
            ("ids", ids),
            ("xy", np.stack([s.x[ids], s.y[ids]], axis=1)),
            ("mode", mode),
            ("p_uncertain", p_uncertain(belief)),
            ("p_destination", destination_marginal(belief)),
        ):
            self.rows[key].append(value)
        self.robots.append(
            np.array(
                [[int(r.mode), r.target, r.remaining_steps * w.config.dt] for r in w.robots],
                dtype=float,
            )
        )
        step = w.crowd.step_index
        poses = [
            np.full(3, np.nan) if r.position is None else r.poses(step, step + 1)[0]
            for r in w.robots
        ]
        self.poses.append(np.array(poses))
        saved = 0.0 if empty else float(w.saved[w.served | w.refused].sum())  # as the report
        undeployed = 0.0 if empty else sum(r.undeployed_steps for r in w.robots) * w.config.dt
        self.totals.append((saved, undeployed, 0 if empty else int(w.served.sum())))

    # --- what replays and plots read ---
    def frame_rows(self, key: str) -> np.ndarray:
        """All frames' rows of ``key`` (``ids``, ``xy``, ``mode``, ...), concatenated."""
        return np.concatenate(self.rows[key]) if self.rows[key] else np.zeros(0)

    @property
    def offsets(self) -> np.ndarray:
        return np.concatenate([[0], np.cumsum(self.counts)]).astype(np.int64)

    def tracks(self) -> np.ndarray:
        """``(n_pedestrians, n_frames, 2)`` true positions, NaN where not in the map."""
        out = np.full((len(self.parts["served"]), len(self.steps), 2), np.nan)
        frame = np.repeat(np.arange(len(self.steps)), self.counts)
        out[self.frame_rows("ids").astype(np.int64), frame] = self.frame_rows("xy")
        return out

    def twins(self) -> tuple[np.ndarray, np.ndarray]:
        """Each pedestrian's unguided twin sampled on the frames' model steps: ``(n, n_frames,
        2)`` positions (NaN before entry and once gone) and its entry step."""
        w, arrivals = self.world, self.parts["crowd"].arrivals
        walks = unguided_trajectories(w.geometry, w.config, arrivals)  # index: age in steps
        steps = np.asarray(self.steps)
        age = steps[None, :] - arrivals.entry_step[:, None]
        # in the map from its first step until the step it arrives or gives up, as the tracks
        exit_age = np.round(self.parts["twin_time"] / w.config.dt)[:, None]
        ok = (age >= 1) & (age < walks.shape[1]) & (age < exit_age)
        out = np.full((len(arrivals), steps.size, 2), np.nan)
        rows, cols = np.nonzero(ok)
        out[rows, cols] = walks[rows, age[rows, cols]]
        return out, arrivals.entry_step.copy()

    def services(self, robot: int = 0) -> list[dict[str, Any]]:
        """``robot``'s attempted switches: target, start and guidance step, outcome."""
        return [
            {
                "target": int(sv.target),
                "start_step": int(sv.start_step),
                "guide_step": int(sv.guide_step),
                "outcome": str(sv.outcome),
            }
            for sv in self.parts["robots"][robot].services
        ]


class EpisodeRecorder:
    """Records every episode of the worlds it watches (see the module's docstring), each world's
    apart; ``recordings`` in the order their episodes began."""

    def __init__(self, label: str = "") -> None:
        self.label = label
        self.recordings: list[Recording] = []
        self._current: dict[int, Recording] = {}  # id(world): its episode's recording

    def attach(self, target: Any) -> EpisodeRecorder:
        """Watch a world, or the world of a (wrapped) Gymnasium env or a ParallelEnv (for a
        vector env: each of ``env.worlds``); the next decision of a new episode starts a
        recording."""
        world_of(target).watchers.append(self)
        return self

    def detach(self, target: Any) -> None:
        """Stop watching (the world then runs as many decisions per compiled call as it may)."""
        watchers = world_of(target).watchers
        while self in watchers:
            watchers.remove(self)

    def __call__(self, world: GuidanceWorld, actions: list[Action], outcomes: list[Outcome]):
        rec = self._current.get(id(world))
        if rec is not None and rec.world is world and world.decision == rec.last_decision:
            return  # attached twice: this decision is recorded
        if rec is None or rec.world is not world or rec.parts["crowd"] is not world.crowd:
            rec = self._current[id(world)] = Recording.start(world, self.label)
            self.recordings.append(rec)
        rec.add(world, actions, outcomes)
