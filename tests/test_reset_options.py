"""The episode a reset runs: the one its options name, else one drawn from the env's generator,
which advances alike either way."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from guide_env.envs.reset_options import episode_seed


@given(seed=st.integers(0, 2**63 - 1), named=st.integers(0, 2**63 - 1))
def test_a_named_episode_runs_and_the_generator_advances_alike(seed, named):
    drawn, told = np.random.default_rng(seed), np.random.default_rng(seed)
    first = episode_seed(drawn, None)
    assert episode_seed(told, {"episode_seed": named}) == named
    assert 0 <= first < 2**63 - 1
    assert episode_seed(drawn, {}) == episode_seed(told, {"other": 1})  # later resets agree


@pytest.mark.parametrize("bad", [-1, 2**63, 1.5, True, "3", None])
def test_a_bad_episode_seed_is_refused(bad):
    with pytest.raises(ValueError, match=r"options\['episode_seed'\] must be an int"):
        episode_seed(np.random.default_rng(0), {"episode_seed": bad})
