"""SB3's VecEnv over the native vector env: the contract PPO and MaskablePPO rely on, and the
same learning problem as the single envs the other vectorisations step."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

pytest.importorskip("sb3_contrib")  # the rl extra

import gymnasium as gym
from gymnasium.utils.env_checker import data_equivalence
from sb3_contrib.common.maskable.utils import get_action_masks, is_masking_supported
from scenarios import learn_briefly
from stable_baselines3.common.monitor import Monitor
from stable_baselines3.common.vec_env import DummyVecEnv, VecMonitor

from agents.vec_env import NativeVecEnv
from agents.wrappers import ChoicesOnly, EpisodeSeeds
from guide_env.envs.vector import GuidanceVectorEnv

WORLD = {"duration": 120.0, "inflow": 0.1}
SCALE = 0.01


def _streams(n: int) -> list:
    return [itertools.count(1000 * (i + 1)) for i in range(n)]


def _native(n: int, **kw: object) -> NativeVecEnv:
    venv = GuidanceVectorEnv(
        n,
        "II",
        choices_only=True,
        autoreset_mode="SameStep",
        episode_seeds=_streams(n),
        **WORLD,
        **kw,
    )
    return NativeVecEnv(venv, reward_scale=SCALE)


def _dummy(n: int, **kw: object) -> DummyVecEnv:
    def make(stream) -> gym.Env:
        env = gym.make("GuideInit-DomainII-v1", **WORLD, **kw)
        return ChoicesOnly(EpisodeSeeds(env, stream), reward_scale=SCALE)

    return DummyVecEnv([lambda s=s: make(s) for s in _streams(n)])


@pytest.mark.parametrize("kw", [{}, {"kappa": 0.5, "inflow_max": 0.2}])
def test_native_steps_the_learning_problem_of_the_single_envs(kw: dict) -> None:
    """Observations, scaled rewards, ends, terminal observations and masks equal those of
    DummyVecEnv over ChoicesOnly single envs on the same episode streams."""
    native, dummy = _native(3, **kw), _dummy(3, **kw)
    assert data_equivalence(native.reset(), dummy.reset(), exact=True)
    rng, ends = np.random.default_rng(0), 0
    for t in range(120):
        masks = get_action_masks(native)
        np.testing.assert_array_equal(masks, get_action_masks(dummy))
        assert not masks[:, -1].any()  # never abort
        actions = np.array([rng.choice(np.flatnonzero(m)) for m in masks])
        native.step_async(actions)
        dummy.step_async(actions)
        (o1, r1, d1, i1), (o2, r2, d2, i2) = native.step_wait(), dummy.step_wait()
        assert data_equivalence((o1, r1, d1), (o2, r2, d2), exact=True), f"step {t}"
        assert r1.dtype == np.float32
        for i in np.flatnonzero(d1):
            ends += 1
            np.testing.assert_array_equal(
                i1[i]["terminal_observation"], i2[i]["terminal_observation"]
            )
            assert i1[i]["TimeLimit.truncated"] is False
            assert i1[i]["metrics"] == pytest.approx(i2[i]["metrics"])
    assert ends >= 3


def test_the_vec_env_answers_what_sb3_asks() -> None:
    env = _native(2)
    assert env.num_envs == 2 and is_masking_supported(env)
    assert env.get_attr("render_mode") == [None, None]
    assert env.env_is_wrapped(Monitor) == [False, False]
    assert env.seed(5) == [5, 6]
    obs = env.reset()
    assert obs.shape == (2, *env.observation_space.shape)
    assert len(env.env_method("action_masks", indices=[1])) == 1
    with pytest.raises(AttributeError, match="no 'speed'"):
        env.get_attr("speed")
    with pytest.raises(AttributeError, match="cannot set"):
        env.set_attr("speed", 1.0)
    with pytest.raises(RuntimeError, match="step_async"):
        env.step_wait()
    monitored = VecMonitor(env)
    monitored.reset()
    infos, done = [], np.zeros(2, dtype=bool)
    while not done.any():
        _, _, done, infos = monitored.step(np.zeros(2, dtype=np.int64))
    assert "episode" in infos[int(np.flatnonzero(done)[0])]  # VecMonitor's statistics
    env.close()


def test_only_a_choices_only_same_step_env_is_taken() -> None:
    with pytest.raises(ValueError, match="choices_only=True"):
        NativeVecEnv(GuidanceVectorEnv(2, "II", **WORLD))
    with pytest.raises(ValueError, match="reward_scale"):
        NativeVecEnv(
            GuidanceVectorEnv(2, "II", choices_only=True, autoreset_mode="SameStep"),
            reward_scale=0.0,
        )


def test_maskable_ppo_learns_on_it() -> None:
    assert learn_briefly(_native(4)).num_timesteps == 64
