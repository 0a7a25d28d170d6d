"""Config's field rules: every field has one, every value outside it (non-finite, a bool, a
wrong type, out of range) is refused naming the field, through gym.make as well."""

from __future__ import annotations

import math
from dataclasses import fields

import gymnasium as gym
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import guide_env  # noqa: F401  (registers the environments)
from guide_env.config import RULES, Config, ConfigError, Number

NUMERIC = sorted(name for name, rule in RULES.items() if isinstance(rule, Number))


def test_every_field_has_a_rule_and_the_defaults_pass_them() -> None:
    assert set(RULES) == {f.name for f in fields(Config)}
    choices = {"observation_model", "robot_occupancy", "robot_motion", "sensing", "waiting"}
    assert not choices & set(NUMERIC) and len(NUMERIC) == len(RULES) - len(choices)
    Config()


@settings(max_examples=200, deadline=None)
@given(name=st.sampled_from(NUMERIC), value=st.sampled_from([math.nan, math.inf, -math.inf]))
def test_every_numeric_field_refuses_every_non_finite_value(name: str, value: float) -> None:
    for given_as in (value, np.float64(value)):
        with pytest.raises(ConfigError) as info:
            Config(**{name: given_as})
        assert info.value.fields == (name,)
        assert f"config field {name!r}" in str(info.value) and repr(value) in str(info.value)


@settings(max_examples=200, deadline=None)
@given(name=st.sampled_from(NUMERIC), value=st.sampled_from([True, False, "1", None, [1.0]]))
def test_a_bool_or_a_non_number_is_refused_naming_field_and_type(name: str, value: object) -> None:
    with pytest.raises(ConfigError) as info:
        Config(**{name: value})
    assert info.value.fields == (name,)
    assert f"config field {name!r} must be " in str(info.value)
    assert f"got {type(value).__name__} {value!r}" in str(info.value)


def _outside(rule: Number) -> st.SearchStrategy[float]:
    """Finite values just outside or far outside the rule's interval."""
    low, high = rule.bounds
    below = st.floats(max_value=low, exclude_max=rule.interval[0] == "[", allow_nan=False)
    above = st.floats(min_value=high, exclude_min=rule.interval[-1] == "]", allow_nan=False)
    options = [below.filter(math.isfinite)]
    if math.isfinite(high):
        options.append(above.filter(math.isfinite))
    return st.one_of(options)


@settings(max_examples=300, deadline=None)
@given(data=st.data(), name=st.sampled_from(NUMERIC))
def test_every_value_outside_a_fields_interval_is_refused(data: st.DataObject, name: str) -> None:
    rule = RULES[name]
    assert isinstance(rule, Number)
    value = data.draw(_outside(rule))
    if rule.integer:  # a float is refused for its type: make it an integer outside the range
        low, high = rule.bounds
        value = math.floor(value) if value <= low else math.ceil(value)
        if low <= value <= high:  # rounding moved it back inside
            return
    with pytest.raises(ConfigError) as info:
        Config(**{name: value})
    assert name in info.value.fields


@pytest.mark.parametrize(
    ("overrides", "named"),
    [
        ({"sigma_pos": math.nan}, "sigma_pos"),
        ({"sigma_pos": math.inf}, "sigma_pos"),
        ({"sigma_pos": -0.1}, "sigma_pos"),
        ({"switch_cost": -5}, "switch_cost"),
        ({"kappa": True}, "kappa"),
        ({"kappa": "x"}, "kappa"),
        ({"duration": 1e12}, "duration"),
        ({"n_directions": 72.0}, "n_directions"),
        ({"observation_model": "exact"}, "observation_model"),
    ],
)
def test_gym_make_refuses_bad_fields_naming_them(overrides: dict, named: str) -> None:
    with pytest.raises(ConfigError) as info:
        gym.make("GuideInit-DomainII-v1", **overrides)
    message = str(info.value)
    assert f"config field {named!r}" in message and repr(overrides[named]) in message
    assert "\n" not in message


@pytest.mark.parametrize(
    ("overrides", "named", "phrase"),
    [
        ({"switch_cost": 0.2}, "switch_cost", "whole number"),
        ({"dt": 1.0, "decision_period": 1e-10}, "decision_period", "whole number"),  # 0 steps
        ({"guide_cost": 0.7}, "guide_cost", "whole number"),
        ({"dt": 0.25, "max_travel_time": 0.1}, "max_travel_time", "at least one model step"),
        ({"duration": 1e-12}, "duration", "no decision"),
        ({"inflow": 200.0}, "inflow", "expected arrivals"),
        ({"cell_size": 0.4}, "cell_size", "body_margin"),
        ({"speed": 5.0}, "arrival_radius", "half a step"),
    ],
)
def test_relations_between_fields_are_checked(overrides: dict, named: str, phrase: str) -> None:
    with pytest.raises(ConfigError, match=phrase) as info:
        Config(**overrides)
    assert named in info.value.fields


def test_the_edges_of_the_ranges_are_usable() -> None:
    edges = Config(inflow=0, sigma_pos=0.0, direction_concentration=0.0, look_rate=0.0)
    assert (edges.inflow, edges.sigma_pos) == (0, 0.0)
    assert Config(duration=86_400.0, inflow=1.0).duration == 86_400.0
    assert Config(fov=2 * math.pi).half_fov_sectors == 36


def test_numpy_scalars_are_stored_as_python_numbers() -> None:
    c = Config(n_directions=np.int64(36), inflow=np.float32(0.5), kappa=np.float64(0.25))
    assert type(c.n_directions) is int and type(c.inflow) is float and type(c.kappa) is float
    assert (c.n_directions, c.inflow, c.kappa) == (36, 0.5, 0.25)
    assert Config(kappa=np.int64(1)).to_dict()["kappa"] == 1.0


def test_an_inflow_of_zero_is_an_episode_without_arrivals() -> None:
    env = gym.make("GuideInit-DomainII-v1", inflow=0, duration=15.0)
    env.reset(seed=0)
    terminated = False
    while not terminated:
        *_, terminated, _, info = env.step(0)
    assert info["metrics"]["arrivals"] == 0 and info["metrics"]["saved_time"] == 0.0
