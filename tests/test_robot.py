"""The robot's task-switch state machine: every transition and its accounting."""

from __future__ import annotations

import pytest

from guide_env.config import Config
from guide_env.robot import Robot, RobotMode

CFG = Config()
SWITCH = round(CFG.switch_cost / CFG.dt)
GUIDE = round(CFG.guide_cost / CFG.dt)


def _run(robot: Robot, steps: int, present: bool = True) -> list[str | None]:
    return [robot.tick(t, present) for t in range(steps)]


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
    assert r.tick(5, target_present=False) == "failed"
    assert r.mode == RobotMode.AVAILABLE and r.target == -1
    assert r.services[-1].outcome == "failed"
    assert r.attempted_switches == 1 and r.deployed_steps == 6


def test_robot__abort_during_switch():
    r = Robot(CFG)
    r.initiate(3, step=0)
    _run(r, 4)
    r.abort()
    assert r.mode == RobotMode.AVAILABLE and r.services[-1].outcome == "aborted"
    r.initiate(3, step=4)  # the same pedestrian may be tried again
    assert r.attempted_switches == 2


def test_robot__cannot_abort_guidance_or_initiate_while_busy():
    r = Robot(CFG)
    with pytest.raises(RuntimeError, match="only a switch"):
        r.abort()
    r.initiate(1, step=0)
    with pytest.raises(RuntimeError, match="cannot initiate"):
        r.initiate(2, step=0)
    _run(r, SWITCH)
    with pytest.raises(RuntimeError, match="only a switch"):
        r.abort()


def test_robot__costs_follow_the_config():
    r = Robot(Config(switch_cost=10.0, guide_cost=5.0))
    r.initiate(0, step=0)
    events = _run(r, 20 + 10)
    assert events.index("guide") == 19 and events.index("completed") == 29
