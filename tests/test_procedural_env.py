"""The environment over a pool of generated buildings: maps drawn per episode, one set of spaces
for all of them, the same maps and episodes in any process."""

from __future__ import annotations

import hashlib
import subprocess
import sys

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import data_equivalence

import guide_env  # noqa: F401 - registers the ids
from guide_env.config import ConfigError
from guide_env.envs.codec import SLOT_FEATURES, ObservationCodec
from guide_env.envs.generated import ProceduralGuidanceEnv, ProceduralVectorEnv
from guide_env.procedural import POOL_STRIDE, episode_map, pool_seeds

QUICK = {"duration": 45.0, "inflow": 0.3}
SHORT = {"duration": 90.0, "inflow": 0.1}  # 60 decisions: several episodes in a test


def _episode_hash(env: gym.Env, seed: int) -> str:
    h = hashlib.sha256()
    obs, info = env.reset(seed=seed)
    h.update(obs.tobytes())
    h.update(str(info["map"]).encode())
    rng = np.random.default_rng(seed)
    done = False
    while not done:
        action = int(rng.choice(np.flatnonzero(info["action_mask"])))
        obs, reward, done, _, info = env.step(action)
        h.update(obs.tobytes())
        h.update(np.float64(reward).tobytes())
    return h.hexdigest()


def test_procedural_env__maps_are_drawn_per_episode_and_can_be_chosen():
    env = gym.make("GuideInit-Procedural-v1", kind="corridors", pool=3, seed=0, **QUICK)
    maps = {env.reset(seed=s)[1]["map"] for s in range(12)}
    assert maps == {0, 1, 2}
    inner = env.unwrapped
    assert len({m.content_hash() for m in inner.map_specs}) == 3
    _, info = env.reset(options={"map": 1, "episode_seed": 4})
    assert info["map"] == 1 and info["episode_seed"] == 4
    assert inner.world.spec.content_hash() == inner.map_specs[1].content_hash()
    with pytest.raises(ValueError, match=r"options\['map'\] must be an int in \[0, 3\)"):
        env.reset(options={"map": 3})


def test_procedural_env__an_episode_seed_names_its_map_whatever_the_env_drew_before():
    env = gym.make("GuideInit-Procedural-v1", kind="corridors", pool=3, seed=0, **QUICK)
    other = gym.make("GuideInit-Procedural-v1", kind="corridors", pool=3, seed=0, **QUICK)
    other.reset(seed=99)
    for e in range(12):
        _, info = env.reset(options={"episode_seed": e})
        _, again = other.reset(options={"episode_seed": e})
        assert info["map"] == episode_map(e, 3) == again["map"]
    assert {episode_map(e, 3) for e in range(12)} == {0, 1, 2}


def test_procedural_env__one_observation_space_for_maps_with_different_destinations():
    env = ProceduralGuidanceEnv(kind="rooms", pool=4, seed=0, **QUICK)
    counts = {len(m.destinations) for m in env.map_specs}
    assert len(counts) > 1, "the pool should mix destination counts"
    for k in range(4):
        obs, _ = env.reset(seed=k, options={"map": k})
        assert env.observation_space.contains(obs)
        assert obs.shape == env.observation_space.shape
    # beliefs are padded half by half: (g, certain) first, (g, uncertain) after the pool's most
    padded = env.codec.n_destinations
    n_g = env.world.geometry.n_destinations
    done = False
    while not done:
        obs, _, done, _, _ = env.step(0)
        view = env.view()
        if view.slots[0] >= 0:
            break
    row = view.pedestrians.row_of(view.slots[0])
    start = 5 + len(SLOT_FEATURES)
    np.testing.assert_allclose(obs[start : start + n_g], view.pedestrians.belief[row, :n_g])
    np.testing.assert_allclose(
        obs[start + padded : start + padded + n_g], view.pedestrians.belief[row, n_g:]
    )
    assert not obs[start + n_g : start + padded].any()
    # a map's own codec writes the same numbers unpadded
    own = ObservationCodec(env.world.geometry, env.config, env.codec.n_slots).encode(view)
    assert own[start : start + 2 * n_g].tolist() == (
        obs[start : start + n_g].tolist() + obs[start + padded : start + padded + n_g].tolist()
    )


def test_procedural_env__two_processes_give_the_same_maps_and_episodes():
    env = gym.make("GuideInit-Procedural-v1", kind="open", pool=2, seed=1, **QUICK)
    here = [_episode_hash(env, s) for s in (0, 1)]
    maps = [m.content_hash() for m in env.unwrapped.map_specs]
    code = (
        "import gymnasium as gym, guide_env, sys; sys.path.insert(0, 'tests');"
        "from test_procedural_env import _episode_hash, QUICK;"
        "env = gym.make('GuideInit-Procedural-v1', kind='open', pool=2, seed=1, **QUICK);"
        "print([m.content_hash() for m in env.unwrapped.map_specs]);"
        "print([_episode_hash(env, s) for s in (0, 1)])"
    )
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, check=True
    ).stdout.splitlines()
    assert out == [str(maps), str(here)]


def test_procedural_env__pools_are_disjoint_and_inputs_are_checked():
    assert not set(pool_seeds(5, 0)) & set(pool_seeds(5, 1))
    assert pool_seeds(2, 3) == [3 * POOL_STRIDE, 3 * POOL_STRIDE + 1]
    with pytest.raises(ValueError, match="pool must be an integer"):
        pool_seeds(0, 0)
    with pytest.raises(ValueError, match="seed must be a non-negative integer"):
        pool_seeds(2, -1)
    with pytest.raises(ValueError, match="unknown building kind 'tower'"):
        ProceduralGuidanceEnv(kind="tower", pool=2)
    with pytest.raises(ConfigError, match="pass kind=, pool= and seed="):
        ProceduralGuidanceEnv(kind="rooms", pool=2, domain="II")


@pytest.mark.parametrize("choices_only", [False, True])
def test_the_native_vector_env_over_a_pool_is_n_single_envs(choices_only: bool) -> None:
    """Every world draws its own maps, as a single env seeded alike does: the same maps,
    observations, rewards, episode ends and infos for the same seeds and actions."""
    kw = {"kind": "corridors", "pool": 3, "seed": 0, "choices_only": choices_only, **SHORT}
    native = gym.make_vec(
        "GuideInit-Procedural-v1", num_envs=3, vectorization_mode="vector_entry_point", **kw
    )
    assert isinstance(native, ProceduralVectorEnv)
    sync = gym.vector.SyncVectorEnv([lambda: ProceduralGuidanceEnv(**kw)] * 3)
    maps = set()
    rng = np.random.default_rng(0)
    a, b = native.reset(seed=5), sync.reset(seed=5)
    assert data_equivalence(a, b, exact=True)
    for t in range(40 if choices_only else 130):
        masks = native.action_masks()
        np.testing.assert_array_equal(masks, np.stack(sync.call("action_masks")))
        actions = [int(rng.choice(np.flatnonzero(m))) for m in masks]
        a, b = native.step(np.array(actions)), sync.step(np.array(actions))
        for x, y, name in zip(
            a, b, ("obs", "reward", "terminated", "truncated", "info"), strict=True
        ):
            assert data_equivalence(x, y, exact=True), f"{name} differs at step {t}"
        maps |= {
            int(m)
            for m, have in zip(a[4].get("map", []), a[4].get("_map", []), strict=True)
            if have
        }
    assert len(maps) >= 2  # worlds changed maps at their autoresets
    _, info = native.reset(options={"episode_seed": [4, 5, 6]})
    assert info["map"].tolist() == [episode_map(e, 3) for e in (4, 5, 6)]
