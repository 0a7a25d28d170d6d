"""The analysis scripts behind docs/RESULTS.md: their agents do what their tables say."""

from __future__ import annotations

import importlib.util
from pathlib import Path
from types import ModuleType

import numpy as np
import pytest

import baselines
from guide_env.build import build_world
from guide_env.robot import RobotMode
from guide_env.view import RobotView
from guide_env.world import ABORT, INITIATE, KEEP, Action, GuidanceWorld

SCRIPTS = Path(__file__).resolve().parent.parent / "docs" / "scripts"


def _script(name: str) -> ModuleType:
    spec = importlib.util.spec_from_file_location(f"docs_scripts_{name}", SCRIPTS / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


rules = _script("simple_rules")
headroom = _script("headroom")


@pytest.fixture(scope="module")
def world() -> GuidanceWorld:
    return build_world("I", 1, inflow=0.1, duration=300.0)


def _crowded_view(world: GuidanceWorld, seed: int = 3) -> RobotView:
    """A view with the robot available and at least three unserved pedestrians of different
    ages (the robot has kept course until then)."""
    world.reset(seed)
    while not world.done:
        view = world.view(0)
        ages = view.pedestrians.time_in_map[~view.pedestrians.served]
        if len(np.unique(ages)) >= 3:
            return view
        world.decide([Action.keep()])
    raise AssertionError("no crowded view in this episode")


def test_youngest_first_picks_the_latest_entrant(world: GuidanceWorld) -> None:
    view = _crowded_view(world)
    action = rules.YoungestFirst(world).act(view)
    peds = view.pedestrians
    assert action.kind == INITIATE
    assert action.target == peds.ids[np.argmin(peds.time_in_map)]
    assert action.target != baselines.make("now", world).act(view).target


def test_waiting_now_lets_the_oldest_search_first(world: GuidanceWorld) -> None:
    view = _crowded_view(world)
    oldest = float(view.pedestrians.time_in_map.max())
    assert rules.WaitingNow(world, oldest + 1.0).act(view).kind == KEEP
    assert rules.WaitingNow(world, oldest).act(view) == baselines.make("now", world).act(view)
    never = baselines.run_episode(world, [rules.WaitingNow(world, 1e9)], 1)
    assert never["attempted_switches"] == 0 and never["saved_time"] == 0


def test_aborting_now_gives_up_switches_to_certain_targets(world: GuidanceWorld) -> None:
    now = baselines.run_episode(world, [baselines.make("now", world)], 1)
    assert baselines.run_episode(world, [rules.AbortingNow(world, 0.0)], 1) == now
    always = rules.AbortingNow(world, 1.1)  # every target counts as certain: abort every switch
    report = baselines.run_episode(world, [always], 1)
    assert report["attempted_switches"] > 0
    assert report["guided"] == 0 and report["saved_time"] == 0
    view = _crowded_view(world)
    world.decide([always.act(view)])
    switching = world.view(0)
    assert switching.mode == RobotMode.SWITCHING
    assert always.act(switching).kind == ABORT


def test_remaining_time_oracle_picks_the_longest_search(world: GuidanceWorld) -> None:
    view = _crowded_view(world)
    peds = view.pedestrians
    remaining = world.twin_time[peds.ids] - peds.time_in_map
    action = headroom.RemainingTimeOracle(world, 0.0).act(view)
    assert action.kind == INITIATE and action.target == peds.ids[np.argmax(remaining)]
    above = float(remaining.max())
    assert headroom.RemainingTimeOracle(world, above).act(view).kind == KEEP


vt_decisions = _script("vt_decisions")


def test_vt_decisions_classifies_each_way_of_parting() -> None:
    classify, Plan = vt_decisions.classify, vt_decisions.Plan
    later, now = Plan(3, 2, 10.0, 5.0), Plan(3, 0, 10.0, 5.0)
    assert classify(3, 3, now) == "agree" == classify(None, None, later)
    assert classify(3, None, later) == "defers the same"
    assert classify(4, None, later) == "defers another"
    assert classify(3, None, now) == "declines"
    assert classify(4, 3, now) == "reorders"
    assert classify(None, 3, now) == "initiates where pi-V0 keeps"


def test_vt_decisions_counts_every_free_decision() -> None:
    """pi-Vt planning one service with nothing but "now" on its grid is pi-V0 but for its
    cross-fitted value of guiding now, which ranks marginal candidates a little differently: it
    never waits and agrees on nearly every decision, and the counts cover a whole episode; the
    default parts ways somewhere."""
    same = vt_decisions.decisions("vt:horizon=1,max_deferral=1.5", "II", 0.05, 1)
    assert same["defers the same"] == same["defers another"] == 0
    assert same["agree"] >= 0.95 * sum(same.values()) and sum(same.values()) > 100
    default = vt_decisions.decisions("vt", "II", 0.05, 1)
    assert sum(default.values()) > default["agree"]
