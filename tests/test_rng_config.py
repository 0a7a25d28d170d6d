"""Counter-based draws and the configuration object."""

from __future__ import annotations

import math

import numpy as np
import pytest

from guide_env.build import build_world
from guide_env.config import Config, ConfigError
from guide_env.crowd.rng import TAG_AGENT, TAG_PEDESTRIAN, derive_key, seed_to_u64, uniform


def _key(seed, tag, index):
    return np.uint64(derive_key(np.uint64(seed), tag, index))  # numba boxes uint64 as int


def _draws(key, n, slot=0):
    return np.array([uniform(key, c, slot) for c in range(n)])


def test_draws_are_uniform_and_in_range():
    u = _draws(_key(1, TAG_PEDESTRIAN, 0), 20000)
    assert u.min() >= 0.0 and u.max() < 1.0
    hist = np.histogram(u, bins=20, range=(0, 1))[0]
    chi2 = ((hist - 1000) ** 2 / 1000).sum()
    assert chi2 < 45  # 19 degrees of freedom: p < 0.001 beyond this
    assert abs(np.corrcoef(u[:-1], u[1:])[0, 1]) < 0.03


def test_draws_are_a_pure_function_of_key_counter_and_slot():
    k = _key(7, TAG_PEDESTRIAN, 3)
    assert uniform(k, 5, 1) == uniform(k, 5, 1)
    assert uniform(k, 5, 0) != uniform(k, 5, 1)
    assert uniform(k, 5, 0) != uniform(k, 6, 0)


def test_streams_of_different_items_tags_and_seeds_differ():
    keys = {int(_key(s, t, i)) for s in range(5) for t in (1, 2, 3) for i in range(50)}
    assert len(keys) == 5 * 3 * 50
    a = _draws(_key(1, TAG_PEDESTRIAN, 0), 5000)
    b = _draws(_key(1, TAG_AGENT, 0), 5000)
    assert abs(np.corrcoef(a, b)[0, 1]) < 0.05


def test_any_integer_seed_is_accepted():
    assert seed_to_u64(-1) == np.uint64(2**64 - 1)
    assert seed_to_u64(2**70) == np.uint64(0)


def test_config_derived_quantities():
    c = Config()
    assert c.step_length == pytest.approx(0.6)
    assert c.look_probability == pytest.approx(1 - math.exp(-1 / 3))
    assert c.max_steps == 2400
    assert c.half_fov_sectors == 17  # 85 degrees of 5 degree sectors


@pytest.mark.parametrize(
    ("field", "value"),
    [
        ("inflow", -0.1),
        ("speed", 0.0),
        ("dt", float("nan")),
        ("fov", 7.0),
        ("n_directions", 5),
        ("cell_size", 0.5),
        ("arrival_radius", 0.2),
        ("look_rate", -1.0),
    ],
)
def test_bad_config_values_name_the_field(field, value):
    with pytest.raises(ConfigError, match=field):
        Config(**{field: value})


def test_replace_refuses_unknown_fields():
    with pytest.raises(ConfigError, match="unknown config field"):
        Config().replace(inflw=0.1)
    assert Config().replace(inflow=0.1).inflow == 0.1


def test_a_mix_of_inflows_draws_each_episode_rate_from_its_seed() -> None:
    mixed = Config(inflow=0.025, inflow_max=0.1)
    rates = [mixed.episode_inflow(s) for s in range(200)]
    assert all(0.025 <= r <= 0.1 for r in rates) and len(set(rates)) == 200
    assert rates == [mixed.episode_inflow(s) for s in range(200)]  # the seed alone decides
    assert min(rates) < 0.035 and max(rates) > 0.09
    assert Config(inflow=0.05).episode_inflow(3) == 0.05
    with pytest.raises(ConfigError, match=r"'inflow_max' \(0.01\) must be 0 \(off\)"):
        Config(inflow=0.05, inflow_max=0.01)
    # episode s of the mix is episode s at its own rate
    world = build_world("II", inflow=0.025, inflow_max=0.1, duration=200.0)
    world.reset(7)
    fixed = build_world("II", inflow=world.inflow, duration=200.0)
    fixed.reset(7)
    assert world.inflow == rates[7]
    np.testing.assert_array_equal(world.crowd.arrivals.time, fixed.crowd.arrivals.time)
    np.testing.assert_array_equal(world.twin_time, fixed.twin_time)
