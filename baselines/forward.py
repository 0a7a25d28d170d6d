"""The value agents' forward model: sampled futures of tracked pedestrians, rolled out with the
crowd kernels on the agent's own random stream.

For each candidate and each of K samples drawn from its belief (a destination and a certainty),
one rollout gives: the unguided remaining time, the positions at every step of the planning
horizon (where guidance would begin after a switch started at each deferral), the guided remaining
time for each deferral, and the belief the robot would hold at each later decision: the robot's
own perception (tracker, then the observation model) run on that future's path, with tracker
noise from the agent's stream.
All candidates and samples go through the kernels in one batch.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from dataclasses import dataclass

import numba as nb
import numpy as np

from baselines.switch_times import drive_times, guided_times, robot_time
from guide_env.config import Config
from guide_env.crowd.kernels import (
    EXPLORE,
    ROUTE,
    PedState,
    empty_state,
    kernel_params,
    recorded_walk,
    run_to_exit,
)
from guide_env.crowd.population import find_hazard
from guide_env.crowd.rng import TAG_AGENT, derive_keys, seed_to_u64, uniform
from guide_env.driving import distance_field
from guide_env.geometry.tables import Geometry, KernelGeometry, kernel_geometry
from guide_env.perception.belief import BeliefParams, belief_params, nearest_row
from guide_env.perception.sight import in_sight, sensor_params
from guide_env.perception.state import PerceptionState, new_state, perceive_row, update_if_due


@dataclass(frozen=True)
class Futures:
    """Sampled futures of C candidates, K samples each, for D deferrals."""

    hypothesis: np.ndarray  # (C, K) int: g for (g, certain), G + g for (g, uncertain)
    unguided: np.ndarray  # (C, K) [s] remaining travel time with no guidance
    guided: np.ndarray  # (C, K, D) [s] remaining travel time if a switch starts at deferral d
    posterior: np.ndarray  # (C, K, D', 2G) the robot's belief at the first D' deferrals
    prior: np.ndarray  # (C, 2G) the belief the samples were drawn from
    gone: np.ndarray  # (C, K, D) bool: sample k has left before deferral d
    robot_time: np.ndarray  # (C, K, D) [s] the robot's time if it switches at deferral d
    observed: np.ndarray | None = None  # (C,) bool: whose posteriors exist (None: everyone's;
    # the others' are NaN)


class ForwardModel:
    """Samples and rolls out futures; ``deferrals`` are in model steps (multiples of a decision)."""

    def __init__(
        self,
        geometry: Geometry,
        config: Config,
        deferrals: np.ndarray,
        seed: int,
        observed: int | None = None,
    ) -> None:
        """``observed``: how many of the first deferrals need the belief the robot would hold
        then (all by default); later ones only need travel times."""
        self.geometry = geometry
        self.config = config
        self.deferrals = np.asarray(deferrals, dtype=np.int64)
        if np.any(self.deferrals % config.steps_per_decision):
            raise ValueError("deferrals must be whole decision periods (in model steps)")
        self.switch_steps = config.switch_steps
        self.guide_steps = config.guide_steps
        self.acceptance = config.acceptance
        self.refusal_stop = config.refusal_stop
        # a switch's steps at most: the lump sum's, or a drive's limit
        longest = config.approach_steps if config.drives else self.switch_steps
        self.horizon = int(self.deferrals.max()) + longest  # steps recorded
        self._field_at: tuple[float, float] | None = None  # where the drive field is from
        self._field = np.zeros(0)
        self._sensor = sensor_params(config)
        self.observed = len(self.deferrals) if observed is None else int(observed)
        self.seed = seed_to_u64(seed)
        self._g = kernel_geometry(geometry)
        self._p = kernel_params(config)
        self._bp = belief_params(config, geometry, find_hazard(geometry, config))
        self._calls = 0

    def sample(
        self,
        position: np.ndarray,
        velocity: np.ndarray,
        time_in_map: np.ndarray,
        belief: np.ndarray,
        heading: np.ndarray,
        k: int,
        observe: Callable[[Futures], np.ndarray] | None = None,
        robot: np.ndarray | None = None,
    ) -> Futures:
        """Futures of C candidates: tracked ``position`` (C, 2), ``velocity`` (C, 2), time in
        map (C,) [s], ``belief`` (C, 2G) and heading belief (C, D), each with ``k`` samples.
        ``observe``, given the futures without posteriors, says whose posteriors are needed
        ((C,) bool): simulating the robot's perception is most of the cost, and a candidate
        whose later decisions cannot matter needs none. Each sample's posterior is the same
        whoever else is observed. ``robot``: the robot's position, if it drives (its view's)."""
        cfg = self.config
        c_n = position.shape[0]
        n_g = self.geometry.n_destinations
        n = c_n * k
        first = self._calls * (1 << 20)
        self._calls += 1
        keys = derive_keys(self.seed, TAG_AGENT, first, 2 * n)
        hyp, path, unguided, gone_at = self._roll_out(
            keys[:n], position, velocity, time_in_map, belief, heading, k
        )
        approach = self._approaches(path, robot)
        guided = guided_times(
            self._g,
            self._bp,
            path,
            hyp % n_g,
            gone_at,
            unguided,
            self.deferrals,
            approach,
            self.guide_steps,
            self.acceptance,
            self.refusal_stop,
            cfg.dt,
            cfg.speed,
            cfg.arrival_radius,
        )
        gone = gone_at[:, None] <= self.deferrals[None, :]
        futures = Futures(
            hypothesis=hyp.reshape(c_n, k),
            unguided=unguided.reshape(c_n, k),
            guided=guided.reshape(c_n, k, -1),
            posterior=np.full((c_n, k, self.observed, 2 * n_g), np.nan),
            prior=np.asarray(belief, dtype=np.float64),
            gone=gone.reshape(c_n, k, -1),
            robot_time=robot_time(cfg, approach).reshape(c_n, k, -1),
        )
        need = np.ones(c_n, dtype=bool) if observe is None else np.asarray(observe(futures))
        rows = np.repeat(need, k)  # sample i is candidate i // k's
        if need.any():
            beliefs = self._beliefs(
                keys[n:][rows], path[rows], position[need], belief[need], heading[need], k, robot
            )
            futures.posterior[need] = beliefs.reshape(-1, k, self.observed, 2 * n_g)
        return dataclasses.replace(futures, observed=None if need.all() else need)

    def _approaches(self, path: np.ndarray, robot: np.ndarray | None) -> np.ndarray:
        """(n, D) each sample's switch at each deferral, in steps to reaching it: the lump
        sum's, or the predicted drive's (-1: never reached, see :func:`drive_times`)."""
        n, d_n = path.shape[0], len(self.deferrals)
        if not self.config.drives:
            return np.full((n, d_n), self.switch_steps, dtype=np.int64)
        if robot is None:
            raise ValueError("a robot that drives needs its position to plan")
        at = (float(robot[0]), float(robot[1]))
        if at != self._field_at:  # the robot has moved since: distances from where it is now
            self._field, self._field_at = distance_field(self._g, *at), at
        cfg = self.config
        out = np.empty((n, d_n), dtype=np.int64)
        args = (cfg.prep_steps, cfg.drive_step, cfg.reach, cfg.approach_steps)
        drive_times(self._g, self._bp, path, self.deferrals, self._field, *args, out)
        return out

    def _beliefs(
        self,
        keys: np.ndarray,
        path: np.ndarray,
        position: np.ndarray,
        belief: np.ndarray,
        heading: np.ndarray,
        k: int,
        robot: np.ndarray | None,
    ) -> np.ndarray:
        """(n, D', 2G): the belief the robot would hold of each sampled future at the first D'
        deferrals, from its perception of the future's ``path`` with tracker noise from ``keys``
        (what its sensor sees of it from the pose ``robot``, where it waits); under the
        ``oracle`` diagnostic, today's (the truth: observing adds nothing)."""
        rows = np.repeat(np.ascontiguousarray(belief, np.float64), k, axis=0)
        if self._bp.oracle:
            return np.repeat(rows[:, None, :], self.observed, axis=1)
        tracks = future_tracks(
            self.config,
            keys,
            np.repeat(np.ascontiguousarray(position, np.float64), k, axis=0),
            rows,
            np.repeat(np.ascontiguousarray(heading, np.float64), k, axis=0),
        )
        deferrals = self.deferrals[: self.observed]
        per_decision = self.config.steps_per_decision
        pose = np.zeros(3) if robot is None else np.asarray(robot, dtype=np.float64)
        sight = (self._sensor, pose)
        return _posteriors(self._g, self._bp, path, tracks, deferrals, per_decision, *sight)

    def _roll_out(
        self,
        keys: np.ndarray,
        position: np.ndarray,
        velocity: np.ndarray,
        time_in_map: np.ndarray,
        belief: np.ndarray,
        heading: np.ndarray,
        k: int,
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Draw ``k`` samples per candidate on the walking streams ``keys`` and roll each out
        with no guidance: its hypothesis (n,), its path (n, horizon + 1, 2) (NaN once gone), its
        unguided remaining time (n,) [s] and the step it leaves at (n,) (int64 max: never)."""
        cfg = self.config
        n = keys.shape[0]
        state = empty_state(n)
        hyp = np.empty(n, dtype=np.int64)
        _init_samples(
            self._g,
            self._bp,
            state,
            hyp,
            keys,
            position,
            velocity,
            np.round(np.asarray(time_in_map) / cfg.dt).astype(np.int64),
            np.ascontiguousarray(belief, dtype=np.float64),
            np.ascontiguousarray(heading, dtype=np.float64),
            k,
        )
        age0 = state.age.copy()
        path = recorded_walk(self._g, self._p, state, self.horizon)
        run_to_exit(self._g, self._p, state)
        unguided = (state.exit_age - age0) * cfg.dt
        gone_at = np.where(state.exit_age >= 0, state.exit_age - age0, np.iinfo(np.int64).max)
        return hyp, path, unguided, gone_at


@nb.njit(cache=True)
def _init_samples(
    G: KernelGeometry,
    BP: BeliefParams,
    S: PedState,
    hyp: np.ndarray,
    keys: np.ndarray,
    position: np.ndarray,
    velocity: np.ndarray,
    age: np.ndarray,
    belief: np.ndarray,
    heading: np.ndarray,
    k: int,
) -> None:
    """Draw each sample's hypothesis from its candidate's belief and place it at the track; a
    searcher's heading is drawn from the heading belief (``model`` observations) or read off the
    velocity (``paper``)."""
    n_dir = G.dir_cos.shape[0]
    n_g = G.dest_xy.shape[0]
    for i in range(S.x.shape[0]):
        c = i // k
        u = uniform(keys[i], 0, 0)
        acc = 0.0
        h = belief.shape[1] - 1
        for j in range(belief.shape[1]):
            acc += belief[c, j]
            if u < acc:
                h = j
                break
        hyp[i] = h
        row = nearest_row(G, BP, position[c, 0], position[c, 1])
        S.x[i] = G.centres[row, 0]
        S.y[i] = G.centres[row, 1]
        vx = velocity[c, 0]
        vy = velocity[c, 1]
        if BP.model:
            v = uniform(keys[i], 0, 1)
            acc = 0.0
            S.sector[i] = n_dir - 1
            for j in range(n_dir):
                acc += heading[c, j]
                if v < acc:
                    S.sector[i] = j
                    break
        elif vx * vx + vy * vy > 1e-4:
            ang = np.arctan2(vy, vx) % (2.0 * np.pi)
            S.sector[i] = int(np.floor(ang / (2.0 * np.pi) * n_dir)) % n_dir
        else:
            S.sector[i] = int(uniform(keys[i], 0, 1) * n_dir) % n_dir
        g = h % n_g
        S.dest[i] = g
        S.key[i] = keys[i]
        S.age[i] = age[c]
        S.exit_age[i] = -1
        S.mode[i] = EXPLORE
        S.wp[i] = -1
        if h < n_g:  # certain: already walking its shortest path
            S.mode[i] = ROUTE
            S.wp[i] = G.cell_wp[g, row]


def future_tracks(
    config: Config,
    keys: np.ndarray,
    position: np.ndarray,
    belief: np.ndarray,
    heading: np.ndarray,
) -> PerceptionState:
    """The robot's perception of n sampled futures as they start: each tracked once, at the
    candidate's tracked ``position`` (n, 2), holding its ``belief`` and ``heading`` rows, with
    tracker noise from ``keys`` (n,) (a sample's track never restarts: its prior is unused)."""
    tracks = new_state(config, keys, belief.copy(), heading.copy(), np.zeros(belief.shape[1]))
    tracks.window[:, -1, :] = position
    tracks.count[:] = 1
    tracks.present[:] = True
    tracks.known[:] = True
    return tracks


@nb.njit(cache=True, parallel=True)
def _posteriors(
    G: KernelGeometry,
    BP: BeliefParams,
    path: np.ndarray,
    R: PerceptionState,
    deferrals: np.ndarray,
    per_decision: int,
    sensor: np.ndarray,
    pose: np.ndarray,
) -> np.ndarray:
    """The robot's belief at each deferral: the robot's own perception (tracker, then the
    observation model, step by step and at decisions) run on the sample's path from ``R``
    (:func:`future_tracks`), which it updates, on the steps its ``sensor`` at ``pose`` sees the
    sample. Samples are independent rows, filtered in parallel, each with its own work space."""
    n = path.shape[0]
    n_b = R.belief.shape[1]
    last = deferrals.max()
    out = np.empty((n, deferrals.shape[0], n_b))
    for k in nb.prange(n):
        i = np.int64(k)  # prange counts in uint64: the steps are compiled for int64 rows
        scratch = np.zeros_like(R.scratch)
        j = 0
        for step in range(last + 1):
            if step > 0:
                x = path[i, step, 0]
                y = path[i, step, 1]
                here = not np.isnan(x)
                sees = here and in_sight(G.walls, sensor, pose[0], pose[1], pose[2], x, y)
                perceive_row(G, BP, R, i, step, x, y, here, sees, scratch)
                if step % per_decision == 0 and R.present[i]:
                    update_if_due(G, BP, R, i)
            while j < deferrals.shape[0] and deferrals[j] == step:
                for b in range(n_b):
                    out[i, j, b] = R.belief[i, b]
                j += 1
    return out
