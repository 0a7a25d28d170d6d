"""build_world and the envs take a whole Config as well as fields: the same world either way,
fields given beside a Config override it, and bad fields are refused naming them."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

from guide_env.build import build_world, world_config
from guide_env.config import Config, ConfigError
from guide_env.domain import parse_domain
from guide_env.envs.single import GuidanceInitiationEnv
from guide_env.envs.vector import GuidanceVectorEnv
from guide_env.versions import VERSIONS, version_overrides


def test_world_config_takes_a_config_and_fields():
    base = Config(inflow=0.1, kappa=0.5)
    assert world_config(base) == base and world_config() == Config()
    assert world_config(base, kappa=0.2) == Config(inflow=0.1, kappa=0.2)
    assert world_config(inflow=0.1, kappa=0.5) == base
    with pytest.raises(ConfigError, match="kappa"):
        world_config(base, kappa="high")
    with pytest.raises(ConfigError):
        world_config(base, no_such_field=1)


def test_build_world_from_a_name_a_domain_or_a_map():
    config = Config(inflow=0.1, duration=60.0)
    by_name = build_world("ii", config=config)
    by_domain = build_world(parse_domain("II"), config=config)
    by_map = build_world(by_name.spec, config=config)
    by_fields = build_world("II", inflow=0.1, duration=60.0)
    for world in (by_domain, by_map, by_fields):
        assert world.config == by_name.config and world.spec is by_name.spec


def _episode(env: gym.Env, seed: int = 3) -> list[float]:
    env.reset(seed=seed)
    rewards, done = [], False
    while not done:
        _, reward, terminated, truncated, _ = env.step(0)
        rewards.append(reward)
        done = terminated or truncated
    return rewards


def test_an_env_given_a_config_runs_the_episodes_of_its_fields():
    config = Config(inflow=0.1, duration=60.0, kappa=0.5)
    whole = GuidanceInitiationEnv("II", config=config)
    fields = GuidanceInitiationEnv("II", inflow=0.1, duration=60.0, kappa=0.5)
    assert whole.config == fields.config
    assert _episode(whole) == _episode(fields)
    over = GuidanceInitiationEnv("II", config=config, kappa=0.0)
    assert over.config == config.replace(kappa=0.0)


def test_the_ids_version_fields_override_a_config_unless_given_beside_it():
    first = Config().replace(**VERSIONS["v0"])
    env = gym.make("GuideInit-DomainII-v1", config=first)
    assert env.unwrapped.config.robot_occupancy == "switch"  # the id's version
    kept = gym.make("GuideInit-DomainII-v1", config=first, **version_overrides(first))
    assert kept.unwrapped.config == first


def test_the_vector_env_takes_a_config():
    config = Config(inflow=0.1, duration=60.0)
    envs = GuidanceVectorEnv(2, "II", config=config)
    assert envs.config == config
    obs, _ = envs.reset(seed=0)
    assert obs.shape[0] == 2 and np.isfinite(obs).all()


def test_a_pool_env_refuses_a_map():
    with pytest.raises(ConfigError, match="draws its own maps"):
        gym.make("GuideInit-Procedural-v1", domain="II", pool=1)
