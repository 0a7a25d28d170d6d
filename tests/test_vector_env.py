"""The native vector env: Gymnasium's vector API, and exactly the episodes of N single envs."""

from __future__ import annotations

import gymnasium
import numba
import numpy as np
import pytest
from gymnasium.utils.env_checker import data_equivalence
from gymnasium.vector import SyncVectorEnv

from guide_env.envs.single import GuidanceInitiationEnv
from guide_env.envs.vector import GuidanceVectorEnv

SHORT = {"duration": 90.0, "inflow": 0.1}  # 60 decisions: several episodes in a test
# Gymnasium's SyncVectorEnv has both autoreset modes from 1.1 on; 1.0's resets at the next step
SYNC_MODES = (
    ["NextStep", "SameStep"] if hasattr(gymnasium.vector, "AutoresetMode") else ["NextStep"]
)


def _sync(make, n: int, mode: str = "NextStep") -> SyncVectorEnv:
    if len(SYNC_MODES) == 1:
        return SyncVectorEnv([make] * n)
    return SyncVectorEnv([make] * n, autoreset_mode=mode)


def _random_masked(masks: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """A valid action per env, initiating more often than not."""
    out = []
    for mask in masks:
        valid = np.flatnonzero(mask)
        out.append(int(rng.choice(valid[1:])) if len(valid) > 1 and rng.random() < 0.7 else 0)
    return np.array(out)


def _assert_same_run(native, sync, seed, steps: int, rng_seed: int = 0) -> int:
    """Reset both with ``seed`` and step them with the same valid actions: every observation,
    reward, end and info is equal (exactly). Returns the episodes that ended."""
    rng = np.random.default_rng(rng_seed)
    first, second = native.reset(seed=seed), sync.reset(seed=seed)
    assert data_equivalence(first, second, exact=True)
    ended = 0
    for t in range(steps):
        masks = native.action_masks()
        np.testing.assert_array_equal(masks, np.stack(sync.call("action_masks")))
        actions = _random_masked(masks, rng)
        a, b = native.step(actions), sync.step(actions)
        for x, y, name in zip(
            a, b, ("obs", "reward", "terminated", "truncated", "info"), strict=True
        ):
            assert data_equivalence(x, y, exact=True), f"{name} differs at step {t}"
        ended += int(a[2].sum())
    return ended


@pytest.mark.parametrize("mode", SYNC_MODES)
@pytest.mark.parametrize("choices_only", [False, True])
def test_the_native_vector_env_is_n_single_envs(mode: str, choices_only: bool) -> None:
    """Gymnasium's own SyncVectorEnv over single envs is the reference: same seeds and actions
    give the same observations, rewards, episode ends and infos, autoresets included."""
    kw = {**SHORT, "choices_only": choices_only}
    native = GuidanceVectorEnv(3, "II", autoreset_mode=mode, **kw)
    sync = _sync(lambda: GuidanceInitiationEnv("II", **kw), 3, mode)
    ended = _assert_same_run(native, sync, seed=7, steps=40 if choices_only else 130)
    assert ended >= 3  # every env went through an autoreset


def test_kappa_and_the_paper_observations_agree_too() -> None:
    kw = {**SHORT, "kappa": 0.7, "observation_model": "paper", "choices_only": True}
    native = GuidanceVectorEnv(2, "III", **kw)
    sync = _sync(lambda: GuidanceInitiationEnv("III", **kw), 2)
    assert _assert_same_run(native, sync, seed=[3, 11], steps=30, rng_seed=5) >= 2


@pytest.mark.parametrize(
    ("sensing", "waiting"),
    [("global", "in_place"), ("line_of_sight", "in_place"), ("line_of_sight", "points")],
)
def test_a_driving_robot_agrees_too(sensing: str, waiting: str) -> None:
    kw = {**SHORT, "robot_motion": "drive", "sensing": sensing, "waiting": waiting}
    kw["choices_only"] = True
    native = GuidanceVectorEnv(2, "II", **kw)
    sync = _sync(lambda: GuidanceInitiationEnv("II", **kw), 2)
    steps = 30 if waiting == "in_place" else 200  # a choice at every decision: more steps
    assert _assert_same_run(native, sync, seed=[4, 9], steps=steps, rng_seed=2) >= 2


def test_the_thread_count_changes_nothing() -> None:
    """Worlds are spread over numba's threads; one thread or all give the same run."""
    runs = []
    for threads in (1, numba.config.NUMBA_NUM_THREADS):
        numba.set_num_threads(threads)
        try:
            env = GuidanceVectorEnv(4, "I", **SHORT)
            obs, _ = env.reset(seed=2)
            rng, trace = np.random.default_rng(0), [obs]
            for _ in range(70):
                step = env.step(_random_masked(env.action_masks(), rng))
                trace += [step[0], step[1]]
            runs.append(trace)
        finally:
            numba.set_num_threads(numba.config.NUMBA_NUM_THREADS)
    assert data_equivalence(runs[0], runs[1], exact=True)


def test_seeds_and_episode_seeds_choose_the_episodes() -> None:
    env = GuidanceVectorEnv(3, "II", **SHORT)
    _, info = env.reset(seed=10)
    single = GuidanceInitiationEnv("II", **SHORT)
    expected = [single.reset(seed=10 + i)[1]["episode_seed"] for i in range(3)]
    assert info["episode_seed"].tolist() == expected
    _, info = env.reset(seed=[5, None, 6])
    assert info["episode_seed"][0] == single.reset(seed=5)[1]["episode_seed"]
    assert info["episode_seed"][2] == single.reset(seed=6)[1]["episode_seed"]
    _, info = env.reset(options={"episode_seed": 4})
    assert info["episode_seed"].tolist() == [4, 4, 4]
    _, info = env.reset(options={"episode_seed": [1, 2, 3]})
    assert info["episode_seed"].tolist() == [1, 2, 3]
    streams = [iter([100 + 10 * i + k for k in range(5)]) for i in range(2)]
    env = GuidanceVectorEnv(2, "II", **SHORT, episode_seeds=streams)
    _, info = env.reset()
    assert info["episode_seed"].tolist() == [100, 110]
    seen = []
    for _ in range(2 * 61):  # two episodes, each ended by an autoreset step
        _, _, _, _, info = env.step(np.zeros(2, dtype=np.int64))
        if "episode_seed" in info:
            seen.append(info["episode_seed"][info["_episode_seed"]].tolist())
    assert seen == [[101, 111], [102, 112]]


def test_same_step_autoreset_reports_the_last_observation() -> None:
    env = GuidanceVectorEnv(2, "II", **SHORT, autoreset_mode="SameStep")
    env.reset(seed=0)
    for _ in range(59):
        *_, terminated, _, info = env.step(np.zeros(2, dtype=np.int64))
        assert not terminated.any() and "final_obs" not in info
    obs, _, terminated, _, info = env.step(np.zeros(2, dtype=np.int64))
    assert terminated.all() and info["_final_obs"].all()
    assert "metrics" in info["final_info"] and info["_episode_seed"].all()
    assert not np.array_equal(info["final_obs"][0], obs[0])  # obs is the next episode's first
    assert obs[0][4] == 0.0  # its time feature


def test_bad_arguments_are_refused_with_their_values() -> None:
    GuidanceVectorEnv.__new__(GuidanceVectorEnv).close_extras()  # what __del__ calls after one
    with pytest.raises(ValueError, match="num_envs must be an integer >= 1, got 0"):
        GuidanceVectorEnv(0)
    with pytest.raises(ValueError, match="autoreset_mode must be one of NextStep, SameStep"):
        GuidanceVectorEnv(2, autoreset_mode="Disabled")
    with pytest.raises(ValueError, match="render_mode"):
        GuidanceVectorEnv(2, render_mode="human")
    with pytest.raises(ValueError, match="one iterator per env"):
        GuidanceVectorEnv(2, episode_seeds=[iter([1])])
    env = GuidanceVectorEnv(2, "II", **SHORT)
    with pytest.raises(RuntimeError, match="reset"):
        env.step(np.zeros(2, dtype=np.int64))
    with pytest.raises(RuntimeError, match="reset"):
        env.action_masks()
    env.reset(seed=0)
    with pytest.raises(ValueError, match="expected 2 actions"):
        env.step(np.zeros(3, dtype=np.int64))
    with pytest.raises(ValueError, match="expected 2 seeds"):
        env.reset(seed=[1, 2, 3])
    with pytest.raises(ValueError, match="needs 2 seeds"):
        env.reset(options={"episode_seed": [1]})


def test_rgb_frames_and_views_come_per_env() -> None:
    env = GuidanceVectorEnv(2, "I", **SHORT, render_mode="rgb_array")
    env.reset(seed=1)
    frames = env.render()
    assert len(frames) == 2 and frames[0].ndim == 3 and frames[0].dtype == np.uint8
    views = env.views()
    assert [v.decision for v in views] == [0, 0]
    single = GuidanceInitiationEnv("I", **SHORT)
    single.reset(seed=1)
    assert single.view().time == views[0].time
    env.close()
