"""The learned agent reads the same view as the environment: one observation, one mask."""

from __future__ import annotations

import numpy as np
import pytest

from guide_env.envs.parallel import GuidanceParallelEnv
from harness import policies

pytest.importorskip("sb3_contrib")


def test_with_two_robots_the_learned_agents_mask_is_the_environments() -> None:
    """Robot 0 serves the oldest visitor (pi-Now), robot 1 is the shipped learned initiator:
    at every decision of a 300 s episode, the mask and observation the learned policy is given
    are the environment's, and another robot's target is never offered."""
    env = GuidanceParallelEnv(domain="II", n_robots=2, duration=300.0, inflow=0.1)
    now = policies.make("now", env, robot=0)
    learned = policies.make("ppo:II", env, robot=1)
    asked: list[tuple[np.ndarray, np.ndarray]] = []
    predict = learned.policy.predict

    def spy(obs, *args, action_masks=None, **kwargs):
        asked.append((np.array(obs), np.array(action_masks)))
        return predict(obs, *args, action_masks=action_masks, **kwargs)

    learned.policy.predict = spy
    obs, infos = env.reset(seed=3)
    now.reset(episode=0)
    learned.reset(episode=0)
    world, decisions, taken = env.world, 0, 0
    while env.agents:
        env_mask = env.action_mask("robot_1")
        np.testing.assert_array_equal(infos["robot_1"]["action_mask"], env_mask.astype(np.int8))
        before = len(asked)
        actions = [now.act(world.view(0)), learned.act(world.view(1))]
        if len(asked) > before:  # the policy was asked: with the environment's mask and obs
            np.testing.assert_array_equal(asked[-1][1], env_mask)
            np.testing.assert_array_equal(asked[-1][0], obs["robot_1"])
        else:  # it kept course on its own: the environment offered no pedestrian either
            assert not env_mask[1:-1].any()
        other = world.robots[0].target
        if other >= 0 and other in world.view(1).slots:
            slot = int(np.flatnonzero(world.view(1).slots == other)[0])
            assert not env_mask[slot + 1]
            taken += 1
        discrete = {
            f"robot_{r}": env.codec.action_of(a, world.view(r)) for r, a in enumerate(actions)
        }
        obs, _, _, _, infos = env.step(discrete)
        decisions += 1
    assert decisions == 200
    assert len(asked) > 5 and taken > 0
