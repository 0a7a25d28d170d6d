"""The robot's time per guidance in the world: the paper's accounting (the robot back at its task
when the switch ends) and the sequential one give the visitor the same walk; only the robot's
deployed time, and what depends on it, differ."""

from __future__ import annotations

import numpy as np
import pytest

import baselines
from guide_env.build import build_world
from guide_env.envs.codec import ObservationCodec
from guide_env.robot import RobotMode
from guide_env.world import Action, GuidanceWorld

OCCUPANCIES = ("switch", "switch_and_guide")


def _initiate_first(world: GuidanceWorld, seed: int) -> int:
    """Reset, keep course until someone is in the map and initiate to the first of them."""
    world.reset(seed)
    while not world.view(0).pedestrians.ids.size:
        world.decide([Action.keep()])
    target = int(world.view(0).pedestrians.ids[0])
    world.decide([Action.initiate(target)])
    return target


def _first_service(world: GuidanceWorld, seed: int) -> tuple[int, list[np.ndarray]]:
    """:func:`_initiate_first`, then keep course to the end; returns the target and its tracked
    position at every later decision."""
    target = _initiate_first(world, seed)
    positions = []
    while not world.done:
        positions.append(world.crowd.state.x[target].copy())
        world.decide([Action.keep()])
    return target, positions


@pytest.mark.parametrize("switch_cost", [20.0, 21.0])  # mid-decision, and on a decision's end
def test_the_visitor_walks_alike_under_both_accountings(switch_cost):
    runs = {}
    for occupancy in OCCUPANCIES:
        kwargs = {"switch_cost": switch_cost, "robot_occupancy": occupancy}
        world = build_world("III", inflow=0.05, duration=300.0, **kwargs)
        target, positions = _first_service(world, seed=3)
        runs[occupancy] = (world, target, positions)
    (w_paper, t, x_paper), (w_seq, t_seq, x_seq) = runs["switch"], runs["switch_and_guide"]
    assert t == t_seq and w_paper.served[t] and w_seq.served[t]
    np.testing.assert_array_equal(x_paper, x_seq)  # the same walk, decision by decision
    assert w_paper.actual_time[t] == w_seq.actual_time[t]
    assert w_paper.saved[t] == w_seq.saved[t]
    # the travel time the world accounted at the service's end is the walk the kernel then ran
    for world in (w_paper, w_seq):
        s = world.crowd.state
        assert s.exit_age[t] >= 0
        assert world.actual_time[t] == s.exit_age[t] * world.config.dt


def test_the_robot_is_back_at_its_task_while_the_visitor_stands():
    world = build_world("III", inflow=0.05, duration=300.0)
    target = _initiate_first(world, seed=3)
    modes = []
    while world.robots[0].mode != RobotMode.AVAILABLE:
        modes.append(world.view(0).mode)
        world.decide([Action.keep()])
    assert set(modes) == {RobotMode.SWITCHING}  # never GUIDING
    assert world.robots[0].deployed_steps == world.config.switch_steps
    assert world.served[target] and world.view(0).mode == RobotMode.AVAILABLE
    here = world.crowd.state.x[target], world.crowd.state.y[target]
    world.decide([Action.keep()])  # the visitor is still being told the way
    assert (world.crowd.state.x[target], world.crowd.state.y[target]) == here


@pytest.mark.parametrize("occupancy", OCCUPANCIES)
def test_robot_time_per_attempt_and_net_value_follow_the_occupancy(occupancy):
    world = build_world("II", inflow=0.1, kappa=0.5, robot_occupancy=occupancy)
    m = baselines.run_episode(world, [baselines.make("now", world)], seed=1)
    cfg = world.config
    completed = m["guided"]
    assert m["deployed_time"] <= m["attempted_switches"] * cfg.service_cost
    # every completed service took the whole service time, every failed switch less
    assert completed * cfg.service_cost <= m["deployed_time"]
    assert (
        m["deployed_time"] <= completed * cfg.service_cost + m["failed_switches"] * cfg.switch_cost
    )
    assert m["net_value"] == m["saved_time"] - cfg.kappa * m["deployed_time"]


def test_the_guiding_feature_is_never_set_when_the_robot_does_not_guide():
    world = build_world("II", inflow=0.1, duration=200.0)
    codec = ObservationCodec(world.geometry, world.config, world.n_slots)
    agent = baselines.make("now", world)
    world.reset(0)
    agent.reset(0)
    busy = 0
    while not world.done:
        view = world.view(0)
        obs = codec.encode(view)
        assert obs[2] == 0.0  # guiding
        busy += obs[1] == 1.0
        if obs[1]:
            assert 0.0 < obs[3] <= 1.0  # the share of the switch left
        world.decide([agent.act(view)])
    assert busy > 0


@pytest.mark.parametrize("occupancy, second", [("switch", 42), ("switch_and_guide", 81)])
def test_the_planners_price_a_service_by_the_robots_time(occupancy, second):
    world = build_world("II", robot_occupancy=occupancy)
    vt, v0 = baselines.make("vt", world), baselines.make("v0", world)
    # the second service: the first decision one service after the first (not deferred)
    assert vt.deferral_steps[vt.observed] == second
    assert v0.service_cost == vt.service_cost == world.config.service_cost
