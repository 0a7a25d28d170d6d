"""The compiled kernels and the plain per-pedestrian reference agree draw for draw."""

from __future__ import annotations

import pytest

from guide_env.config import MAX_DIRECTIONS, Config
from guide_env.crowd.kernels import (
    ARRIVED,
    EXPLORE,
    GAVE_UP,
    PAUSE,
    ROUTE,
    STAND,
    advance,
    kernel_params,
)
from guide_env.crowd.population import arrival_state, sample_arrivals
from guide_env.crowd.reference import ReferenceModel
from guide_env.geometry.cache import get_geometry
from guide_env.geometry.tables import kernel_geometry

GUIDE_AT = 25  # [steps] when the kernels and the reference start guiding every third pedestrian
STAND_STEPS = 40
PAUSE_STEPS = 6  # and stop the next of every three, as a visitor who declines an offer


def _compare(
    spec, geometry, config: Config, seed: int, n: int, n_steps: int
) -> tuple[int, set[int]]:
    """Step both models side by side; return how many steps were compared, and the modes seen."""
    arrivals = sample_arrivals(geometry, config, seed, count=n)
    state = arrival_state(geometry, arrivals, waiting=False)
    G, P = kernel_geometry(geometry), kernel_params(config)
    ref = ReferenceModel(spec, config)
    peds = [
        ref.enter(int(arrivals.entrance[i]), int(arrivals.dest[i]), arrivals.key[i])
        for i in range(n)
    ]
    compared = 0
    seen: set[int] = set()
    for t in range(n_steps):
        if t == GUIDE_AT:
            for first, mode, steps in ((0, STAND, STAND_STEPS), (1, PAUSE, PAUSE_STEPS)):
                for i in range(first, n, 3):
                    if state.mode[i] in (EXPLORE, ROUTE):
                        state.mode[i] = peds[i].mode = mode
                        state.stand[i] = peds[i].stand = steps
        advance(G, P, state, t, 1)
        for i, p in enumerate(peds):
            if p.mode in (ARRIVED, GAVE_UP) and state.mode[i] == p.mode:
                continue
            ref.step(p)
            assert state.mode[i] == p.mode, f"pedestrian {i} step {t}: mode"
            assert state.x[i] == pytest.approx(p.x, abs=1e-9), f"pedestrian {i} step {t}: x"
            assert state.y[i] == pytest.approx(p.y, abs=1e-9), f"pedestrian {i} step {t}: y"
            assert state.sector[i] == p.sector or p.mode != EXPLORE
            assert state.exit_age[i] == p.exit_age
            compared += 1
            seen.add(p.mode)
    return compared, seen


@pytest.mark.parametrize("seed", [0, 1])
def test_kernels_match_reference_in_rooms(two_rooms, two_rooms_geometry, config, seed):
    compared, seen = _compare(two_rooms, two_rooms_geometry, config, seed, n=12, n_steps=160)
    assert compared > 400  # a few hundred steps of walking were compared
    assert {EXPLORE, ROUTE, STAND, PAUSE, ARRIVED} <= seen


def test_kernels_match_reference_in_corridors(crossing, crossing_geometry, config):
    compared, seen = _compare(crossing, crossing_geometry, config, 7, n=12, n_steps=160)
    assert compared > 400
    assert {EXPLORE, ROUTE, STAND, PAUSE, ARRIVED} <= seen


def test_kernels_match_reference_with_the_most_sectors_a_config_allows(crossing):
    # a look scores the sectors it scans (at most a full circle: MAX_DIRECTIONS) in a stack
    # buffer of that size; at the finest heading grid the field of view alone is 341 of them
    config = Config(n_directions=MAX_DIRECTIONS)
    compared, seen = _compare(crossing, get_geometry(crossing, config), config, 7, n=3, n_steps=16)
    assert compared > 40
    assert EXPLORE in seen
