"""The PettingZoo ParallelEnv: API conformance, robot conflicts, and equality with Gymnasium."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from pettingzoo.test import parallel_api_test

import guide_env
from guide_env.envs.parallel import GuidanceParallelEnv

SHORT = {"duration": 60.0, "inflow": 0.1}


@pytest.mark.parametrize("n_robots", [1, 2])
def test_parallel_api(n_robots):
    env = guide_env.parallel_env(domain="II", n_robots=n_robots, **SHORT)
    parallel_api_test(env, num_cycles=100)


def test_spaces_are_the_same_object_each_call():
    env = guide_env.parallel_env(domain="I", n_robots=2, **SHORT)
    assert env.observation_space("robot_0") is env.observation_space("robot_0")
    assert env.action_space("robot_1") is env.action_space("robot_1")


def test_one_robot_is_the_gymnasium_env():
    par = guide_env.parallel_env(domain="III", n_robots=1, duration=200.0, inflow=0.1)
    gym_env = gym.make("GuideInit-DomainIII-v1", duration=200.0, inflow=0.1).unwrapped
    obs_p, _ = par.reset(seed=12)
    obs_g, _ = gym_env.reset(seed=12)
    np.testing.assert_array_equal(obs_p["robot_0"], obs_g)
    rng = np.random.default_rng(0)
    done = False
    while not done:
        mask = gym_env.action_masks()
        a = int(rng.choice(np.flatnonzero(mask)))
        np.testing.assert_array_equal(par.action_mask("robot_0"), mask)
        obs_p, rew_p, term_p, _, _ = par.step({"robot_0": a})
        obs_g, rew_g, done, _, _ = gym_env.step(a)
        np.testing.assert_array_equal(obs_p["robot_0"], obs_g)
        assert rew_p["robot_0"] == rew_g and term_p["robot_0"] == done


def test_two_robots_never_serve_the_same_pedestrian():
    env = guide_env.parallel_env(domain="II", n_robots=2, duration=300.0, inflow=0.1)
    env.reset(seed=3)
    conflicts = 0
    while env.agents:
        m0 = env.action_mask("robot_0")
        choices = np.flatnonzero(m0[1:-1])
        a = int(choices[0] + 1) if choices.size else 0
        _, _, _, _, infos = env.step({"robot_0": a, "robot_1": a})
        if a and infos["robot_1"]["invalid_action"]:
            conflicts += 1
            assert "another robot" in infos["robot_1"]["invalid_reason"]
        targets = [r.target for r in env.world.robots if r.target >= 0]
        assert len(targets) == len(set(targets))
    assert conflicts > 0


def test_infos_carry_an_int8_mask_gymnasium_can_sample_from():
    env = guide_env.parallel_env(domain="II", n_robots=2, **SHORT)
    _, infos = env.reset(seed=5)
    while env.agents:
        for agent in env.agents:
            mask = infos[agent]["action_mask"]
            assert mask.dtype == np.int8
            np.testing.assert_array_equal(mask, env.action_mask(agent).astype(np.int8))
        actions = {a: env.action_space(a).sample(mask=infos[a]["action_mask"]) for a in env.agents}
        _, _, _, _, infos = env.step(actions)
        assert not infos["robot_0"]["invalid_action"]  # robot_1 may lose a pick to robot_0
        if infos["robot_1"]["invalid_action"]:
            assert "another robot" in infos["robot_1"]["invalid_reason"]


def test_reset_options_replay_an_episode_and_bad_calls_say_what_is_wrong():
    env = GuidanceParallelEnv(domain="II", n_robots=1, duration=60.0, inflow=0.1)
    with pytest.raises(RuntimeError, match="reset"):
        env.step({"robot_0": 0})
    _, infos = env.reset(seed=1, options={"episode_seed": 7})
    assert infos["robot_0"]["episode_seed"] == 7
    with pytest.raises(ValueError, match="robot_9"):
        env.step({"robot_9": 0})
    with pytest.raises(ValueError, match="episode_seed"):
        env.reset(options={"episode_seed": -1})
    gym_env = gym.make("GuideInit-DomainII-v1", duration=60.0, inflow=0.1)
    obs, _ = gym_env.reset(options={"episode_seed": 7})
    ours, _ = env.reset(options={"episode_seed": 7})
    np.testing.assert_array_equal(ours["robot_0"], obs)  # the same episode as the Gymnasium env's


def test_render_before_reset_is_a_clear_error():
    with pytest.raises(RuntimeError, match="reset"):
        GuidanceParallelEnv(domain="II", n_robots=1, render_mode="rgb_array").render()
    with pytest.raises(RuntimeError, match="reset"):
        gym.make("GuideInit-DomainII-v1", render_mode="rgb_array").unwrapped.render()


def _offer(mask: np.ndarray, k: int = 0) -> int:
    """Guidance to the ``k``-th slot the mask offers (the last if fewer), else keep course:
    robots of a fleet that pick apart."""
    offers = np.flatnonzero(mask[1:-1])
    return int(offers[min(k, offers.size - 1)] + 1) if offers.size else 0


@pytest.mark.parametrize("n_robots", [1, 2, 3])
def test_parallel_api_choices_only(n_robots):
    env = guide_env.parallel_env(domain="II", n_robots=n_robots, choices_only=True, **SHORT)
    parallel_api_test(env, num_cycles=100)


def test_one_robot_choices_only_is_the_gymnasium_env_in_that_mode():
    par = GuidanceParallelEnv("III", n_robots=1, choices_only=True, duration=300.0, inflow=0.1)
    one = gym.make("GuideInit-DomainIII-v1", choices_only=True, duration=300.0, inflow=0.1)
    obs_p, info_p = par.reset(options={"episode_seed": 5})
    obs_g, info_g = one.reset(options={"episode_seed": 5})
    assert info_p["robot_0"]["skipped_decisions"] == info_g["skipped_decisions"]
    rng, done, steps = np.random.default_rng(1), False, 0
    while not done:
        np.testing.assert_array_equal(obs_p["robot_0"], obs_g)
        a = int(rng.choice(np.flatnonzero(one.unwrapped.action_masks()[:-1])))
        obs_p, rew_p, term_p, _, info_p = par.step({"robot_0": a})
        obs_g, rew_g, done, _, info_g = one.step(a)
        assert rew_p["robot_0"] == rew_g and term_p["robot_0"] == done
        assert info_p["robot_0"]["skipped_decisions"] == info_g["skipped_decisions"]
        steps += 1
    assert steps < par.world.n_decisions  # decisions without a choice were run through


@pytest.mark.parametrize("domain,n_robots", [("II", 2), ("III", 3)])
def test_a_fleet_choices_only_is_the_plain_env_keeping_course_where_no_robot_has_a_choice(
    domain, n_robots
):
    """The same rule in both modes (robot k takes the k-th offer, else keeps course): the same
    episode; each step of the choices-only env hands over a decision where some robot has a
    choice, and its rewards are the plain env's summed over the decisions run through."""
    kw = {"domain": domain, "n_robots": n_robots, "duration": 400.0, "inflow": 0.1}
    fast, plain = guide_env.parallel_env(choices_only=True, **kw), guide_env.parallel_env(**kw)
    fast.reset(options={"episode_seed": 4})
    plain.reset(options={"episode_seed": 4})
    agents = fast.possible_agents
    owed = dict.fromkeys(agents, 0.0)  # the plain env's rewards since the last handed-over step
    got: dict[str, float] = {}
    decisions = fast_steps = together = 0
    while plain.agents:
        world = plain.world
        offered = any(world.has_choice(k) for k in range(n_robots))
        if fast.agents and fast.world.decision == world.decision:  # handed over here
            assert offered or world.decision == world.n_decisions - 1  # a reset's last one
            assert [r.target for r in fast.world.robots] == [r.target for r in world.robots]
            picks = [_offer(plain.action_mask(a), k) for k, a in enumerate(agents)]
            assert picks == [_offer(fast.action_mask(a), k) for k, a in enumerate(agents)]
            last = got or dict.fromkeys(agents, 0.0)  # before the first: the reset's, nothing
            assert all(abs(last[a] - owed[a]) < 1e-9 for a in agents)  # the last step's, all paid
            together += len({p for p in picks if p}) > 1  # services begun in one decision
            _, got, _, _, infos = fast.step(dict(zip(agents, picks, strict=True)))
            fast_steps += 1
            owed = dict.fromkeys(agents, 0.0)
        else:
            assert not offered  # run through only where no robot has a choice
            picks = [0] * n_robots
        _, rewards, _, _, _ = plain.step(dict(zip(agents, picks, strict=True)))
        decisions += 1
        for a in agents:
            owed[a] += rewards[a]
    assert all(abs(got[a] - owed[a]) < 1e-9 for a in agents)
    assert fast.world.metrics() == plain.world.metrics()
    assert 0 < fast_steps < decisions and together > 0
    assert infos["robot_0"]["metrics"]["net_value"] == plain.world.metrics()["net_value"]
