"""Services under way when an episode ends are carried through to their end, and no further."""

from __future__ import annotations

import numpy as np
import pytest

from guide_env.build import build_world
from guide_env.crowd.kernels import ARRIVED, EXPLORE, GAVE_UP, ROUTE, STAND
from guide_env.robot import RobotMode
from guide_env.world import Action


def _last_decision_initiations(
    seed: int, n_robots: int, late: int, soonest: bool, occupancy: str = "switch"
):
    """A world whose robots keep course until ``late`` decisions before the end, then each
    initiates to a different present pedestrian: those who would leave soonest unguided
    (switches that may fail), or those who would stay longest."""
    world = build_world("II", n_robots, duration=240.0, inflow=0.1, robot_occupancy=occupancy)
    world.reset(seed)
    while world.n_decisions - world.decision > late:
        world.decide([Action.keep()] * n_robots)
    present = np.flatnonzero(world.present())
    s = world.crowd.state
    leaves = s.entry_step[present] + np.rint(world.twin_time[present] / world.config.dt)
    present = present[np.argsort(leaves if soonest else -leaves, kind="stable")]
    assert len(present) >= n_robots, "the scenario needs a pedestrian per robot"
    t0 = world.crowd.step_index
    outcomes = world.decide([Action.initiate(p) for p in present[:n_robots]])
    while not world.done:
        outcomes = world.decide([Action.keep()] * n_robots)
    return world, t0, outcomes


@pytest.mark.parametrize("occupancy", ["switch", "switch_and_guide"])
@pytest.mark.parametrize("soonest", [True, False])
@pytest.mark.parametrize("n_robots", [1, 2])
@pytest.mark.parametrize(("seed", "late"), [(0, 1), (1, 2), (2, 20), (3, 2)])
def test_world__services_at_the_end_run_to_their_end_and_stop_there(
    seed, late, n_robots, soonest, occupancy
):
    world, t0, last = _last_decision_initiations(seed, n_robots, late, soonest, occupancy)
    cfg = world.config
    spd = cfg.steps_per_decision
    service = cfg.service_steps  # the robot's steps of a completed service
    deployed = [r.deployed_steps for r in world.robots]
    for robot in world.robots:
        assert robot.mode == RobotMode.AVAILABLE
        outcome = robot.services[-1].outcome
        assert outcome in ("completed", "failed")
        assert (robot.deployed_steps == service) == (outcome == "completed")
    # the world ran on past the episode's end to the step the last service ended (a switch
    # fails at the step its target is gone), whatever the decision grid says, and no further
    end = world.n_decisions * spd
    assert world.crowd.step_index == max(end, t0 + max(deployed))
    for robot, d in zip(world.robots, deployed, strict=True):
        # the robot's own time ends with the episode
        assert robot.undeployed_steps == end - min(d, end - t0)
        # the last decision's outcome holds its own steps and all the carry-through's
    for d, out in zip(deployed, last, strict=True):
        assert out.deployed == pytest.approx(max(d - (end - spd - t0), 0) * cfg.dt)
    # the final presence is the crowd's at that step
    mode = world.crowd.state.mode
    walking = (mode == EXPLORE) | (mode == ROUTE) | (mode == STAND)
    np.testing.assert_array_equal(world.present(), walking)
    assert not (world.present() & ((mode == ARRIVED) | (mode == GAVE_UP))).any()
