"""The env's own promises: config overrides and errors, the spec's JSON, vector envs in
fresh processes, what the observation and the mask show, rewards and metrics over whole
episodes. The checks every registered id goes through (the peers' checkers, determinism,
rendering, pickling) are in test_registry_envs.py."""

from __future__ import annotations

import copy

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.envs.registration import EnvSpec

from guide_env.config import ConfigError
from guide_env.crowd.kernels import ARRIVED, EXPLORE, ROUTE, STAND
from guide_env.crowd.population import unguided_travel_times
from guide_env.envs.codec import ObservationCodec
from guide_env.envs.parallel import GuidanceParallelEnv

SHORT = {"duration": 90.0, "inflow": 0.1}  # short episodes keep the suite fast


def _random_valid(env, rng):
    mask = env.unwrapped.action_masks() if hasattr(env, "unwrapped") else env.action_masks()
    return int(rng.choice(np.flatnonzero(mask)))


def _eager(env):
    """Initiate to the first pedestrian that can be served, never abort."""
    mask = env.action_masks()
    choices = np.flatnonzero(mask[1:-1])
    return int(choices[0] + 1) if choices.size else 0


def test_spec_json_round_trip():
    env = gym.make("GuideInit-DomainI-v1", inflow=0.1)
    spec = EnvSpec.from_json(env.spec.to_json())
    again = gym.make(spec)
    assert again.unwrapped.config.inflow == 0.1


def test_config_overrides_and_clear_errors(tmp_path):
    env = gym.make("GuideInit-DomainII-v1", inflow=0.025, kappa=0.5, switch_cost=30.0)
    cfg = env.unwrapped.config
    assert (cfg.inflow, cfg.kappa, cfg.switch_cost) == (0.025, 0.5, 30.0)
    with pytest.raises(ConfigError, match="inflow"):
        gym.make("GuideInit-DomainII-v1", inflow=-1.0)
    with pytest.raises(ConfigError, match="unknown config field"):
        gym.make("GuideInit-DomainII-v1", inflw=0.1)
    with pytest.raises(ConfigError, match="no map given"):
        gym.make("GuideInit-Custom-v1")
    with pytest.raises(ValueError, match="neither a built-in domain"):
        gym.make("GuideInit-Custom-v1", domain=str(tmp_path / "missing.json"))


def test_fresh_subprocess_vector_envs_match_a_sync_one():
    kwargs = dict(SHORT)
    sync = gym.vector.SyncVectorEnv([lambda: gym.make("GuideInit-DomainII-v1", **kwargs)] * 2)
    fns = [lambda: gym.make("guide_env:GuideInit-DomainII-v1", **kwargs)] * 2
    asyn = gym.vector.AsyncVectorEnv(fns, context="spawn")
    try:
        so, _ = sync.reset(seed=[1, 2])
        ao, _ = asyn.reset(seed=[1, 2])
        np.testing.assert_array_equal(so, ao)
        for _ in range(20):
            s = sync.step(np.zeros(2, dtype=np.int64))
            a = asyn.step(np.zeros(2, dtype=np.int64))
            np.testing.assert_array_equal(s[0], a[0])
            np.testing.assert_array_equal(s[1], a[1])
    finally:
        asyn.close()
        sync.close()


def test_sb3_subproc_vec_env_matches_dummy():
    vec = pytest.importorskip("stable_baselines3.common.vec_env")

    def make():
        return gym.make("guide_env:GuideInit-DomainI-v1", **SHORT)

    dummy = vec.DummyVecEnv([make, make])
    sub = vec.SubprocVecEnv([make, make], start_method="spawn")
    try:
        dummy.seed(4)
        sub.seed(4)
        np.testing.assert_array_equal(dummy.reset(), sub.reset())
        for _ in range(20):
            d = dummy.step(np.zeros(2, dtype=np.int64))
            s = sub.step(np.zeros(2, dtype=np.int64))
            np.testing.assert_array_equal(d[0], s[0])
            np.testing.assert_array_equal(d[1], s[1])
    finally:
        sub.close()


def test_observation_ignores_hidden_state():
    """Shuffling destinations and route knowledge behind identical tracks changes nothing seen."""
    env = gym.make("GuideInit-DomainIII-v1", **SHORT).unwrapped
    env.reset(seed=8)
    while np.count_nonzero(env.world.present()) < 3:
        env.step(0)
    other = copy.deepcopy(env)
    s = other.world.crowd.state
    present = np.flatnonzero(other.world.present())
    s.dest[present] = np.roll(s.dest[present], 1)
    s.dest[present] = (s.dest[present] + 1) % other.world.geometry.n_destinations
    s.mode[present] = np.where(s.mode[present] == EXPLORE, ROUTE, EXPLORE)
    view, other_view = env.world._build_view(0), other.world._build_view(0)  # fresh, uncached
    np.testing.assert_array_equal(env.codec.encode(view), other.codec.encode(other_view))
    np.testing.assert_array_equal(view.pedestrians.belief, other_view.pedestrians.belief)
    np.testing.assert_array_equal(view.action_mask, other_view.action_mask)


@pytest.mark.parametrize("domain", ["I", "II", "III"])
@pytest.mark.parametrize("inflow", [0.025, 0.05, 0.1])
def test_random_valid_agent_runs_full_episodes(domain, inflow):
    env = gym.make(f"GuideInit-Domain{domain}-v1", inflow=inflow)
    rng = np.random.default_rng(0)
    env.reset(seed=1)
    steps, done, info = 0, False, {}
    while not done:
        _, reward, done, trunc, info = env.step(_random_valid(env, rng))
        assert isinstance(reward, float) and not trunc
        assert not info["invalid_action"]
        steps += 1
    m = info["metrics"]
    assert steps == env.unwrapped.world.n_decisions == 667
    assert m["arrivals"] == m["arrived"] + m["censored"]
    assert m["attempted_switches"] > 0 and m["attempted_switches"] >= m["guided"]
    assert 0 <= m["undeployed_time"] <= 1000.5


def test_saved_time_is_twin_minus_actual():
    env = gym.make("GuideInit-DomainIII-v1").unwrapped
    env.reset(seed=2)
    done = False
    while not done:
        *_, done, _, info = env.step(_eager(env))
    world = env.world
    # Let every pedestrian finish, then read actual travel times off the crowd itself.
    s = world.crowd.state
    while np.any(np.isin(s.mode, [EXPLORE, ROUTE, STAND])):
        world.crowd.advance(10)
    guided = np.flatnonzero(world.served)
    assert guided.size > 3
    twin, _ = unguided_travel_times(world.geometry, world.config, world.crowd.arrivals)
    assert np.all(s.mode[guided] == ARRIVED)
    actual = s.exit_age[guided] * world.config.dt
    np.testing.assert_allclose(world.saved[guided], twin[guided] - actual)
    assert info["metrics"]["saved_time"] == pytest.approx(float((twin[guided] - actual).sum()))
    unguided = np.setdiff1d(np.flatnonzero(s.exit_age >= 0), guided)
    np.testing.assert_array_equal(s.exit_age[unguided] * world.config.dt, twin[unguided])


def test_invalid_actions_are_reported_noops():
    env = gym.make("GuideInit-DomainII-v1", **SHORT).unwrapped
    env.reset(seed=0)
    n_slots = env.codec.n_slots
    _, _, _, _, info = env.step(n_slots + 1)  # abort with nothing to abort
    assert info["invalid_action"] and "abort" in info["invalid_reason"]
    _, _, _, _, info = env.step(n_slots)  # initiate to an empty slot
    assert info["invalid_action"]
    with pytest.raises(ValueError, match="outside Discrete"):
        env.step(n_slots + 2)


def test_observation_encodes_the_robot_view():
    """The flat observation holds exactly the view's fields, slot by slot (one source)."""
    env = gym.make("GuideInit-DomainIII-v1", **SHORT).unwrapped
    env.reset(seed=4)
    while np.count_nonzero(env.world.present()) < 3:
        env.step(_eager(env))
    view, enc = env.view(), env.codec
    obs = enc.encode(view)
    slots = obs[5:].reshape(enc.n_slots, enc.slot_size)
    g = env.world.geometry
    origin, extent = np.asarray(g.origin), np.array([g.nx, g.ny]) * g.cell_size
    for row, pid in enumerate(view.pedestrians.ids):
        slot = int(np.flatnonzero(view.slots == pid)[0])
        f = slots[slot]
        p = view.pedestrians
        np.testing.assert_allclose(f[1:3], np.clip((p.position[row] - origin) / extent, 0, 1), 1e-6)
        np.testing.assert_allclose(f[3:5], np.clip(p.velocity[row] / 3.0, -1, 1), 1e-6)
        assert f[5] == pytest.approx(min(1.0, p.time_in_map[row] / 1200.0), rel=1e-6)
        assert (f[6], f[7], f[8]) == (p.served[row], p.attempted[row], pid == view.target)
        np.testing.assert_allclose(f[9:], p.belief[row], rtol=1e-6, atol=1e-7)
    assert np.count_nonzero(slots[:, 0]) == len(view.pedestrians)


def test_views_encode_to_the_environment_observations():
    """A codec built from the public model and fed only views (as a learned agent is)
    reproduces every observation and mask of an episode bit for bit, overflowing slots too."""
    env = gym.make("GuideInit-DomainII-v1", duration=200.0, inflow=0.2, n_slots=6).unwrapped
    obs, info = env.reset(seed=8)
    codec = ObservationCodec(env.world.geometry, env.config, n_slots=6)
    rng = np.random.default_rng(0)
    steps = 0
    while True:
        view = env.view()
        np.testing.assert_array_equal(codec.encode(view), obs)
        np.testing.assert_array_equal(view.action_mask.astype(np.int8), info["action_mask"])
        valid = np.flatnonzero(env.action_masks())
        obs, _, done, _, info = env.step(int(rng.choice(valid)))
        steps += 1
        if done:
            break
    assert env.world.overflow > 0  # slots overflowed
    assert steps == env.world.n_decisions


def test_info_mask_is_int8_and_samples_only_valid_actions():
    env = gym.make("GuideInit-DomainII-v1", duration=120.0, inflow=0.1)
    _, info = env.reset(seed=4)
    done = False
    while not done:
        mask = info["action_mask"]
        assert mask.dtype == np.int8
        np.testing.assert_array_equal(mask.astype(bool), env.unwrapped.action_masks())
        _, _, done, _, info = env.step(env.action_space.sample(mask=mask))
        assert not info["invalid_action"]


def test_view_mask_agrees_with_what_the_world_accepts():
    """With two robots, a slot is offered exactly when the world would accept its pedestrian,
    and another robot's target is marked in the view."""
    env = GuidanceParallelEnv(domain="II", n_robots=2, duration=200.0, inflow=0.1)
    _, infos = env.reset(seed=2)
    world = env.world
    rng = np.random.default_rng(0)
    marked = 0
    while env.agents:
        for r, robot in enumerate(world.robots):
            view = world.view(r)
            offered = view.action_mask[1:-1]
            accepted = [
                pid >= 0 and robot.can_initiate() and not world.eligible(int(pid))
                for pid in view.slots
            ]
            np.testing.assert_array_equal(offered, accepted)
            others = {o.target for i, o in enumerate(world.robots) if i != r} - {-1}
            peds = view.pedestrians
            np.testing.assert_array_equal(peds.other_target, np.isin(peds.ids, list(others)))
            marked += int(peds.other_target.sum())
        actions = {a: int(rng.choice(np.flatnonzero(infos[a]["action_mask"]))) for a in env.agents}
        _, _, _, _, infos = env.step(actions)
    assert marked > 0


def test_the_view_guards_what_actions_mean():
    env = gym.make("GuideInit-DomainII-v1", duration=60.0, inflow=0.1).unwrapped
    with pytest.raises(RuntimeError, match="reset"):
        env.view()
    env.reset(seed=1)
    view = env.view()
    with pytest.raises(ValueError, match="read-only"):
        view.action_mask[1] = True
    with pytest.raises(ValueError, match="read-only"):
        view.slots[0] = 3
    mask = env.action_masks()
    mask[:] = True  # a copy, for learners that write theirs
    assert not env.view().action_mask[1:-1].all()
    with pytest.raises(ValueError, match="robot"):
        env.world.view(1)
