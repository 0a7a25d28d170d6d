"""One compiled call per robot decision: the crowd's steps, each followed by the tracker and
(``model`` observations) the belief's step, then (``paper``) the window's belief update. Fusing
them keeps the environment's per-decision cost near numba's call overhead, which a call per model
step and per stage would multiply (see benchmarks/bench_env.py).
"""

from __future__ import annotations

from typing import NamedTuple

import numba as nb
import numpy as np

from guide_env.crowd.kernels import (
    ARRIVED,
    EXPLORE,
    GAVE_UP,
    ROUTE,
    WAITING,
    KernelParams,
    PedState,
    in_map,
    searching,
    start_guidance,
    start_pause,
    walk,
)
from guide_env.geometry.tables import KernelGeometry
from guide_env.jit import compiled_for
from guide_env.perception.belief import BeliefParams, true_row
from guide_env.perception.model_filter import guided_row
from guide_env.perception.sight import seen
from guide_env.perception.state import Perception, PerceptionState, perceive_row, update_if_due
from guide_env.view import assign_slots, offerable

# The kernels take each named tuple as a plain tuple of its fields and name it again inside:
# numba types a plain tuple about twice as fast as a named one, and the calls are made at every
# decision.


class KernelArgs(NamedTuple):
    """A world's kernel arguments, each a plain tuple of its fields (:func:`kernel_args`)."""

    geometry: tuple  # KernelGeometry's fields: the map's tables
    params: tuple  # KernelParams': the crowd model's
    crowd: tuple  # PedState's: every pedestrian's state, written in place
    perception: tuple  # PerceptionState's: the tracker's and the belief's, written in place
    belief: tuple  # BeliefParams': the observation model's


class SharedArgs(NamedTuple):
    """The first three arguments of :func:`advance_decisions`: what every kernel call of a
    world's episodes shares (plain tuples, as in :class:`KernelArgs`)."""

    geometry: tuple  # KernelGeometry's fields
    params: tuple  # KernelParams'
    belief: tuple  # BeliefParams'


class RunArgs(NamedTuple):
    """An episode's state as :func:`advance_decisions` reads and writes it (its ``world``, as a
    plain tuple of these fields); the arrays are the world's own, renewed at every reset."""

    crowd: tuple  # KernelArgs.crowd
    perception: tuple  # KernelArgs.perception
    stand_at: np.ndarray  # (n,) int64 model step a pedestrian's guidance begins, or -1
    present: np.ndarray  # (n,) bool in the map after the run (written)
    slots: np.ndarray  # (n_slots,) int64 pedestrian id per observation slot, or -1 (written)
    closed: np.ndarray  # (n,) bool offered nothing more: guided, or declined an offer
    targets: np.ndarray  # (n_robots,) int64 every robot's target, or -1
    declines: np.ndarray  # (n,) bool would decline an offer: stops instead of being guided
    poses: np.ndarray  # (n_robots, n_steps, 3) each robot's pose (x, y, heading) per model step
    sensor: np.ndarray  # (3,) what the robots see (guide_env.perception.sight.sensor_params)


class RunPlan(NamedTuple):
    """One planned run of :func:`advance_decisions`: its arguments after the shared ones
    (:class:`EpisodeKernel` passes ``world`` as a plain tuple)."""

    world: RunArgs
    t0: int  # the model step the run starts at
    n_steps: int  # model steps per decision
    max_decisions: int  # decisions at most
    stand_steps: int  # model steps a guided target stands
    pause_steps: int  # model steps a target that declines stands
    seek: bool  # a robot is available: stop where it could offer guidance
    final: bool  # the run's last decision ends the episode


def kernel_args(
    G: KernelGeometry, P: KernelParams, S: PedState, perception: Perception
) -> KernelArgs:
    """The geometry, the crowd's parameters and state, the perception's state and belief
    parameters, each as a plain tuple of its fields."""
    return KernelArgs(
        tuple(G), tuple(P), tuple(S), tuple(perception.state), tuple(perception.params)
    )


@nb.njit(cache=True)
def _advance(G, P, S, R, BP, t0, n_steps, w, stand_steps, pause_steps, update):
    """Advance every pedestrian through model steps ``t0 .. t0 + n_steps - 1``; a pedestrian
    whose guidance begins at step ``w.stand_at[i]`` stands from then on for ``stand_steps``, or
    for ``pause_steps`` if it declines (``w.declines[i]``). After each step the tracker observes
    those in the map that a robot sees (``w.sensor`` from ``w.poses``); with ``update``, beliefs
    are then updated. ``w.present`` receives who is in the map and known (seen once) at the
    end."""
    stand_at, present = w.stand_at, w.present
    no_record = np.zeros((0, 0, 2))
    for i in range(S.x.shape[0]):
        mode = S.mode[i]
        if (mode == WAITING and S.entry_step[i] >= t0 + n_steps) or (
            (mode == ARRIVED or mode == GAVE_UP) and not R.known[i]
        ):
            present[i] = False
            continue
        for k in range(n_steps):
            step = t0 + k
            if stand_at[i] == step and (S.mode[i] == EXPLORE or S.mode[i] == ROUTE):
                if w.declines[i]:
                    start_pause(S, i, pause_steps)
                else:
                    start_guidance(S, i, stand_steps)
                    if BP.model:
                        guided_row(R.belief, i)  # the robot knows it is explaining the route
            walk(G, P, S, i, step, np.int64(1), no_record)  # not a literal: one compile
            here = in_map(S.mode[i])
            sees = here and seen(G.walls, w.sensor, w.poses, step + 1, S.x[i], S.y[i])
            perceive_row(G, BP, R, i, step + 1, S.x[i], S.y[i], here, sees, R.scratch)
        present[i] = in_map(S.mode[i]) and R.known[i]  # in the map, and seen once
        if update and present[i]:
            update_if_due(G, BP, R, i)
            if BP.oracle:  # the diagnostic reads the truth the robot never sees otherwise
                true_row(R.belief, i, S.dest[i], searching(S, i))


@nb.njit(cache=True)
def advance_decisions(
    g: tuple,
    p: tuple,
    bp: tuple,
    world: tuple,
    t0: int,
    n_steps: int,
    max_decisions: int,
    stand_steps: int,
    pause_steps: int,
    seek: bool,
    final: bool,
    update: bool,
) -> tuple[int, int]:
    """Run up to ``max_decisions`` decisions of ``n_steps`` model steps from step ``t0``, each
    ending with the slots assigned, and stop early after a decision in which some robot's target
    left the map or, with ``seek`` (a robot is available), after one that leaves a slot a robot
    could name. With ``final`` the last decision ends the episode and its slots are left to the
    caller (they follow the services carried through after it); without ``update`` the last
    decision leaves the beliefs as they were (the services carried through after the episode).
    ``world`` holds the fields of a :class:`RunArgs`; ``g, p, bp`` those of a
    :class:`SharedArgs`. Returns the decisions run and at how many of them some pedestrian found
    no slot."""
    w = RunArgs(*world)
    G, P, BP = KernelGeometry(*g), KernelParams(*p), BeliefParams(*bp)
    S, R = PedState(*w.crowd), PerceptionState(*w.perception)
    overflow = 0
    for d in range(max_decisions):
        t = t0 + d * n_steps
        last = d == max_decisions - 1
        _advance(G, P, S, R, BP, t, n_steps, w, stand_steps, pause_steps, update or not last)
        if final and last:
            break
        overflow += assign_slots(w.present, w.slots)
        for target in w.targets:
            if target >= 0 and not w.present[target]:
                return d + 1, overflow
        if seek and nameable(w.slots, w.present, w.closed, w.targets):
            return d + 1, overflow
    return max_decisions, overflow


class EpisodeKernel:
    """:func:`advance_decisions` bound to one episode's arrays: its machine code for their
    types, resolved once (:func:`~guide_env.jit.compiled_for`) and called without numba's
    dispatch, which would type the tuples of arrays again at every decision."""

    def __init__(self, shared: SharedArgs, world: RunArgs) -> None:
        self.shared = shared
        self.world = tuple(world)
        self._resolve()

    def _resolve(self) -> None:
        self._call = compiled_for(
            advance_decisions, *self.shared, self.world, 0, 1, 1, 1, 1, False, False, True
        )

    def __getstate__(self) -> dict:
        return {"shared": self.shared, "world": self.world}  # machine code is not pickled

    def __setstate__(self, state: dict) -> None:
        self.__dict__.update(state)
        self._resolve()

    def run(self, plan: RunPlan) -> tuple[int, int]:
        """Run ``plan``: the decisions run and at how many some pedestrian found no slot."""
        return self._call(
            *self.shared,
            self.world,
            plan.t0,
            plan.n_steps,
            plan.max_decisions,
            plan.stand_steps,
            plan.pause_steps,
            plan.seek,
            plan.final,
            True,
        )

    def carry_on(self, t0: int, n_steps: int, stand_steps: int, pause_steps: int) -> None:
        """Model steps ``t0 .. t0 + n_steps - 1`` after the episode's last decision (the
        services under way carried through): nobody decides after them, so the beliefs stay as
        they were and the slots are left alone."""
        self._call(
            *self.shared, self.world, t0, n_steps, 1, stand_steps, pause_steps, False, True, False
        )


@nb.njit(cache=True)
def nameable(
    slots: np.ndarray, present: np.ndarray, closed: np.ndarray, targets: np.ndarray
) -> bool:
    """Whether some slot holds a pedestrian a robot may offer guidance (the action mask's rule)."""
    for k in range(slots.shape[0]):
        if offerable(slots[k], present, closed, targets):
            return True
    return False


@nb.njit(cache=True, parallel=True)
def advance_worlds(
    gs: list,
    p: tuple,
    bps: list,
    worlds: list,
    t0: np.ndarray,
    n_steps: int,
    max_decisions: np.ndarray,
    stand_steps: int,
    pause_steps: int,
    seek: np.ndarray,
    final: np.ndarray,
    ran: np.ndarray,
    overflow: np.ndarray,
) -> None:
    """:func:`advance_decisions` for every world of a typed list (``gs[w]`` and ``bps[w]``:
    world ``w``'s map and belief tables, so worlds may be of different maps; one
    configuration), in parallel threads: worlds share nothing, so each runs exactly as it would
    alone. Call it with numba's parallel chunk size 1 (threads then take a world at a time: a
    world's decisions to its next choice vary widely, and even equal ones finish sooner so than
    in fixed blocks); a chunk size set in here would keep it from numba's cache."""
    for k in nb.prange(len(worlds)):
        w = np.int64(k)  # the typed list's index type
        if max_decisions[w] > 0:
            ran[w], overflow[w] = advance_decisions(
                gs[w],
                p,
                bps[w],
                worlds[w],
                t0[w],
                n_steps,
                max_decisions[w],
                stand_steps,
                pause_steps,
                seek[w],
                final[w],
                True,
            )
