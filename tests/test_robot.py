"""The robot's task-switch state machine: every transition and its accounting, under both
accountings of its time (the robot away for the switch alone, or through the guidance too)."""

from __future__ import annotations

import dataclasses

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from guide_env.config import Config
from guide_env.robot import Robot, RobotMode

CFG = Config(robot_occupancy="switch_and_guide")  # the robot stays through the guidance
PAPER = Config()  # the default: the robot is back at its task when the switch ends
SWITCH = round(CFG.switch_cost / CFG.dt)
GUIDE = round(CFG.guide_cost / CFG.dt)


def _tick(robot: Robot, step: int, present: bool) -> str | None:
    """Model step ``step`` alone; ``"guide"`` when guidance began at it."""
    guiding = robot.mode == RobotMode.GUIDING
    _, event, _ = robot.advance(step - 1, 1, 2**62 if present else step)
    return "guide" if not guiding and robot.mode == RobotMode.GUIDING else event


def _run(robot: Robot, steps: int, present: bool = True) -> list[str | None]:
    return [_tick(robot, t, present) for t in range(steps)]


def test_robot__available_counts_undeployed_time():
    r = Robot(CFG)
    _run(r, 10)
    assert r.mode == RobotMode.AVAILABLE
    assert (r.undeployed_steps, r.deployed_steps) == (10, 0)


def test_robot__switch_then_guide_then_available():
    r = Robot(CFG)
    r.initiate(7, step=0)
    assert r.mode == RobotMode.SWITCHING and r.target == 7 and r.attempted_switches == 1
    events = _run(r, SWITCH)
    assert events[:-1] == [None] * (SWITCH - 1) and events[-1] == "guide"
    assert r.mode == RobotMode.GUIDING and r.target == 7
    events = _run(r, GUIDE)
    assert events[-1] == "completed" and set(events[:-1]) == {None}
    assert r.mode == RobotMode.AVAILABLE and r.target == -1
    assert r.deployed_steps == SWITCH + GUIDE
    assert r.services[0].outcome == "completed"


def test_robot__failed_switch_returns_to_available():
    r = Robot(CFG)
    r.initiate(3, step=0)
    _run(r, 5)
    assert _tick(r, 5, present=False) == "failed"
    assert r.mode == RobotMode.AVAILABLE and r.target == -1
    assert r.services[-1].outcome == "failed"
    assert r.attempted_switches == 1 and r.deployed_steps == 6


def test_robot__abort_during_switch():
    r = Robot(CFG)
    r.initiate(3, step=0)
    _run(r, 4)
    r.abort(4)
    assert r.mode == RobotMode.AVAILABLE and r.services[-1].outcome == "aborted"
    r.initiate(3, step=4)  # the same pedestrian may be tried again
    assert r.attempted_switches == 2


def test_robot__cannot_abort_guidance_or_initiate_while_busy():
    r = Robot(CFG)
    with pytest.raises(RuntimeError, match="only a switch"):
        r.abort(4)
    r.initiate(1, step=0)
    with pytest.raises(RuntimeError, match="cannot initiate"):
        r.initiate(2, step=0)
    _run(r, SWITCH)
    with pytest.raises(RuntimeError, match="only a switch"):
        r.abort(4)


def test_robot__costs_follow_the_config():
    r = Robot(CFG.replace(switch_cost=10.0, guide_cost=5.0))
    r.initiate(0, step=0)
    events = _run(r, 20 + 10)
    assert events.index("guide") == 19 and events.index("completed") == 29


def test_a_switch_fails_even_at_the_step_it_would_complete() -> None:
    r = Robot(CFG)
    r.initiate(2, step=10)
    deployed, event, at = r.advance(10, 100, leave_step=10 + SWITCH)
    assert (deployed, event, at) == (SWITCH, "failed", 10 + SWITCH)
    assert r.undeployed_steps == 100 - SWITCH and r.services[-1].guide_step == -1


def test_guidance_is_not_failed_by_the_target_leaving() -> None:
    r = Robot(CFG)
    r.initiate(2, step=0)
    deployed, event, at = r.advance(0, 200, leave_step=SWITCH + 1)
    assert (deployed, event, at) == (SWITCH + GUIDE, "completed", SWITCH + GUIDE)
    assert r.services[-1].guide_step == SWITCH and r.undeployed_steps == 200 - SWITCH - GUIDE


def _state(r: Robot) -> tuple:
    return (
        r.mode,
        r.target,
        r.remaining_steps,
        r.undeployed_steps,
        r.deployed_steps,
        [dataclasses.astuple(s) for s in r.services],
    )


@settings(max_examples=200, deadline=None)
@given(
    start=st.integers(0, 3),  # steps after the initiation at step 0 before the stretch
    cuts=st.lists(st.integers(1, 30), min_size=1, max_size=6),
    leave=st.integers(1, 120),
    switch=st.integers(1, 40),
    guide=st.integers(1, 40),
    occupancy=st.sampled_from(["switch", "switch_and_guide"]),
)
def test_a_stretch_accounts_as_its_steps_one_by_one(
    start, cuts, leave, switch, guide, occupancy
) -> None:
    """Advancing in stretches of any lengths gives what advancing one step at a time does:
    the same state, deployed steps, and service end at the same step."""
    cfg = Config(switch_cost=switch * CFG.dt, guide_cost=guide * CFG.dt, robot_occupancy=occupancy)
    whole, single = Robot(cfg), Robot(cfg)
    for r in (whole, single):
        r.initiate(4, step=0)
        r.advance(0, start, leave)
    step = start
    for n in cuts:
        deployed, event, at = whole.advance(step, n, leave)
        ends = []
        total = 0
        for k in range(step, step + n):
            d, e, a = single.advance(k, 1, leave)
            total += d
            if e is not None:
                ends.append((e, a))
        assert deployed == total
        assert ([(event, at)] if event else []) == ends
        assert _state(whole) == _state(single)
        step += n


def test_robot__the_papers_accounting_frees_the_robot_when_the_switch_ends():
    r = Robot(PAPER)
    r.initiate(7, step=0)
    assert r.steps_to_release() == SWITCH  # no guidance to wait for
    events = _run(r, SWITCH)  # steps 0 .. SWITCH - 1 (the switch's steps 1 .. SWITCH)
    assert events[-1] == "completed" and set(events[:-1]) == {None}
    assert r.mode == RobotMode.AVAILABLE and r.target == -1
    assert r.deployed_steps == SWITCH and r.services[0].guide_step == SWITCH - 1
    assert r.services[0].outcome == "completed" and "guide" not in events
    _run(r, GUIDE)  # the visitor's stand is not the robot's time
    assert r.deployed_steps == SWITCH and r.undeployed_steps == GUIDE


def test_robot__the_papers_accounting_still_fails_a_switch_whose_target_leaves():
    r = Robot(PAPER)
    r.initiate(2, step=10)
    deployed, event, at = r.advance(10, 100, leave_step=10 + SWITCH)
    assert (deployed, event, at) == (SWITCH, "failed", 10 + SWITCH)
    r.initiate(2, step=200)
    deployed, event, at = r.advance(200, 100, leave_step=200 + SWITCH + 1)
    assert (deployed, event, at) == (SWITCH, "completed", 200 + SWITCH)
    assert r.failed_switches == 1 and r.attempted_switches == 2


@pytest.mark.parametrize("occupancy, steps", [("switch", SWITCH), ("switch_and_guide", 80)])
def test_a_services_robot_time_follows_the_occupancy(occupancy, steps):
    cfg = Config(robot_occupancy=occupancy)
    assert cfg.service_steps == steps and cfg.service_cost == steps * cfg.dt
    assert cfg.robot_guides == (occupancy == "switch_and_guide")
