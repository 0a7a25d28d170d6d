"""Visitors who decline an offer (``acceptance`` below 1): who declines, what a refusal costs
the robot and the visitor, and that nobody is offered twice."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scenarios import summary_records

import baselines
from guide_env.build import build_world
from guide_env.config import Config, ConfigError
from guide_env.crowd.kernels import (
    EXPLORE,
    PAUSE,
    ROUTE,
    advance,
    empty_state,
    kernel_params,
    start_pause,
)
from guide_env.crowd.population import arrival_state, declines, sample_arrivals
from guide_env.geometry.tables import kernel_geometry
from guide_env.robot import RobotMode
from guide_env.world import Action, GuidanceWorld
from harness.report import markdown
from harness.stats import summarise

OCCUPANCIES = ("switch", "switch_and_guide")


def _offer_to_first(world: GuidanceWorld) -> int:
    """Keep course until someone is in the map, then initiate to the first of them."""
    while not world.view(0).pedestrians.ids.size:
        world.decide([Action.keep()])
    target = int(world.view(0).pedestrians.ids[0])
    world.decide([Action.initiate(target)])
    return target


def test_the_fields_are_checked_and_off_by_default():
    assert Config().acceptance == 1.0 and Config().refusal_stop == 3.0
    assert Config().refusal_steps == 6
    for bad in (-0.1, 1.5, float("nan")):
        with pytest.raises(ConfigError, match="acceptance"):
            Config(acceptance=bad)
    with pytest.raises(ConfigError, match=r"refusal_stop.*whole number"):
        Config(refusal_stop=0.7)
    assert Config(refusal_stop=0.0).refusal_steps == 0  # a refusal without a stop


@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 2**40), n=st.integers(0, 300), acceptance=st.floats(0.0, 1.0))
def test_each_visitor_answers_from_its_own_draw(seed, n, acceptance):
    answers = declines(seed, n, acceptance)
    assert answers.shape == (n,) and answers.dtype == bool
    # one draw per visitor: more arrivals do not change the answers of the first ones
    np.testing.assert_array_equal(answers, declines(seed, n + 7, acceptance)[:n])
    if acceptance == 1.0:
        assert not answers.any()
    if acceptance == 0.0:
        assert answers.all()
    # a less willing crowd holds every visitor who declined in a more willing one
    assert not (declines(seed, n, min(1.0, acceptance + 0.2)) & ~answers).any()


def test_about_the_share_declines():
    answers = declines(11, 20_000, 0.35)
    assert abs(answers.mean() - 0.65) < 0.02


def test_a_visitor_who_declines_walks_on_as_it_would_have_later(two_rooms_geometry, config):
    """The stop delays the visitor's walk by exactly its length: the search's draws are
    counted by its own steps, not by the stop's."""
    geometry, stop = two_rooms_geometry, 6
    arrivals = sample_arrivals(geometry, config, 5, count=8)
    G, P = kernel_geometry(geometry), kernel_params(config)
    twin, paused = (arrival_state(geometry, arrivals, waiting=False) for _ in range(2))
    twin_xy, paused_xy = [], []
    for t in range(140):
        if t == 10:
            for i in range(len(arrivals)):
                if paused.mode[i] in (EXPLORE, ROUTE):
                    start_pause(paused, i, stop)
            stopped = paused.mode == PAUSE
            assert stopped.sum() >= 4
        for state, out in ((twin, twin_xy), (paused, paused_xy)):
            advance(G, P, state, t, 1)
            out.append(np.stack([state.x.copy(), state.y.copy()], axis=1))
    twin_xy, paused_xy = np.array(twin_xy), np.array(paused_xy)
    np.testing.assert_array_equal(paused_xy[10 : 10 + stop], np.repeat(twin_xy[9:10], stop, 0))
    # after the stop, every step is the twin's, that much later (NaN-free: all still walking
    # or arrived, whose position stays)
    np.testing.assert_array_equal(paused_xy[10 + stop :], twin_xy[10 : 140 - stop])
    gone = stopped & (paused.exit_age >= 0)  # stopped, then arrived within the run
    assert gone.any()
    np.testing.assert_array_equal(paused.exit_age[gone], twin.exit_age[gone] + stop)
    before = ~stopped & (twin.exit_age >= 0)  # arrived before the stop: nothing changed
    np.testing.assert_array_equal(paused.exit_age[before], twin.exit_age[before])


def test_a_pause_of_no_steps_changes_nothing():
    state = empty_state(1)
    start_pause(state, 0, 0)
    assert state.mode[0] != PAUSE


@pytest.mark.parametrize("occupancy", OCCUPANCIES)
def test_a_declined_offer_costs_the_robot_its_switch_and_the_visitor_its_stop(occupancy):
    world = build_world(
        "III", inflow=0.05, duration=400.0, acceptance=0.0, robot_occupancy=occupancy
    )
    world.reset(3)
    target = _offer_to_first(world)
    assert world.robots[0].mode == RobotMode.SWITCHING
    while world.robots[0].mode != RobotMode.AVAILABLE:
        world.decide([Action.keep()])
    robot = world.robots[0]
    assert robot.services[-1].outcome == "refused" and robot.refused_offers == 1
    assert world.refused[target] and world.closed[target] and not world.served[target]
    cfg = world.config
    # the robot's time is the switch alone, under either accounting
    assert robot.deployed_steps == cfg.switch_steps
    assert world.saved[target] == -cfg.refusal_stop
    assert world.actual_time[target] == world.twin_time[target] + cfg.refusal_stop
    # never offered again: not a candidate, masked, and an offer is refused as invalid
    view = world.view(0)
    row = np.flatnonzero(view.pedestrians.ids == target)
    if row.size:
        assert not view.pedestrians.offerable[row[0]]
        assert "declined" in world.eligible(target)
        outcome = world.decide([Action.initiate(target)])[0]
        assert outcome.invalid and "declined" in outcome.reason


def test_the_report_counts_refusals_and_their_cost():
    world = build_world("II", inflow=0.1, duration=500.0, acceptance=0.0)
    report = baselines.run_episode(world, [baselines.make("now", world)], 2)
    assert report["guided"] == 0
    assert report["refused_offers"] > 0
    assert report["refused_offers"] == report["attempted_switches"] - report["failed_switches"]
    assert report["saved_time"] == -world.config.refusal_stop * report["refused_offers"]


def test_everyone_accepting_is_the_setting_without_answers():
    runs = [
        baselines.run_episode(world, [baselines.make("now", world)], 4)
        for world in (
            build_world("II", inflow=0.1, duration=300.0),
            build_world("II", inflow=0.1, duration=300.0, acceptance=1.0, refusal_stop=10.0),
        )
    ]
    assert runs[0] == runs[1] and runs[0]["refused_offers"] == 0


def test_the_same_visitor_declines_whoever_asks():
    """Two policies approach different visitors at different times: each visitor's answer is
    its own, the same in both episodes."""
    answers = []
    for policy in ("now", "uncertainty"):
        world = build_world("II", inflow=0.1, duration=600.0, acceptance=0.5)
        baselines.run_episode(world, [baselines.make(policy, world)], 6)
        asked = world.served | world.refused
        answers.append(dict(zip(np.flatnonzero(asked), world.refused[asked], strict=True)))
    both = answers[0].keys() & answers[1].keys()
    assert both
    assert all(answers[0][p] == answers[1][p] for p in both)


def test_the_value_agents_price_the_answer():
    """pi-V0's expected saving scales with the chance of acceptance: where nobody accepts, an
    offer only costs the visitor its stop, and it offers nothing."""
    willing = {}
    for acceptance in (1.0, 0.0):
        world = build_world("II", inflow=0.1, duration=400.0, acceptance=acceptance)
        willing[acceptance] = baselines.run_episode(world, [baselines.make("v0", world)], 1)
    assert willing[1.0]["attempted_switches"] > 0
    assert willing[0.0]["attempted_switches"] == 0


def test_the_summary_adds_the_declined_offers_table_where_some_visitor_declined():
    def records(refused: int) -> list[dict]:
        return summary_records(0.1, lambda s: {"refused_offers": refused * s})

    without, declining = summarise(records(0)), summarise(records(1))
    assert "table_3" not in without and "Declined offers" not in markdown(without)
    table = declining["table_3"]
    assert (table["main"], table["bracket"]) == ("refused_offers", "attempted_switches")
    assert table["rows"][0]["policies"]["vt"]["refused_offers"]["mean"] == 1.0
    assert "Declined offers [attempted switches]" in markdown(declining)
