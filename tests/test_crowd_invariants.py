"""Invariants of the crowd simulator: walls, conservation, determinism, twins, arrivals."""

from __future__ import annotations

import hashlib
import os
import subprocess
import sys
import textwrap

import numpy as np
import pytest
import shapely
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from guide_env.config import Config
from guide_env.crowd.kernels import ARRIVED, EXPLORE, GAVE_UP, WAITING
from guide_env.crowd.population import (
    Crowd,
    sample_arrivals,
    unguided_trajectories,
    unguided_travel_times,
)
from guide_env.geometry import get_geometry
from guide_env.maps import MapError, map_from_dict


@st.composite
def room_maps(draw):
    """A row of two or three rooms joined by doors, maybe a pillar, entrances and goals."""
    n_rooms = draw(st.integers(2, 3))
    widths = [draw(st.floats(4.0, 9.0)) for _ in range(n_rooms)]
    height = draw(st.floats(4.0, 9.0))
    rooms, doors, x = [], [], 0.0
    for i, w in enumerate(widths):
        rooms.append([[x, 0], [x + w, 0], [x + w, height], [x, height]])
        x += w
        if i < n_rooms - 1:
            y0 = draw(st.floats(0.0, height - 1.2))
            width = draw(st.floats(1.0, min(2.5, height - y0)))
            doors.append(
                [[x - 0.1, y0], [x + 0.2, y0], [x + 0.2, y0 + width], [x - 0.1, y0 + width]]
            )
            x += 0.1
    obstacles = []
    if draw(st.booleans()):
        px = draw(st.floats(1.5, widths[0] - 2.0))
        py = draw(st.floats(1.5, height - 2.0))
        obstacles.append([[px, py], [px + 0.7, py], [px + 0.7, py + 0.9], [px, py + 0.9]])
    dests = []
    for k in range(draw(st.integers(1, 4))):
        dests.append(
            {
                "name": f"goal {k}",
                "position": [draw(st.floats(0.5, x - 0.5)), draw(st.floats(0.5, height - 0.5))],
            }
        )
    return {
        "format": "guideinit-map/1",
        "name": "random rooms",
        "free_space": rooms + doors,
        "obstacles": obstacles,
        "entrances": [{"name": "west", "position": [0, height / 2], "heading_deg": 0}],
        "destinations": dests,
    }


def _valid_map_or_none(data):
    try:
        return map_from_dict(data, "<random rooms>")
    except MapError:
        return None


@settings(
    max_examples=8,
    deadline=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much],
)
@given(data=room_maps(), seed=st.integers(0, 2**32 - 1))
def test_pedestrians_stay_in_free_space_and_never_cross_a_wall(data, seed):
    spec = _valid_map_or_none(data)
    assume(spec is not None)  # refusals of invalid maps are the loader tests' business
    config = Config()
    geometry = get_geometry(spec, config, use_cache=False)
    arrivals = sample_arrivals(geometry, config, seed, count=25)
    traj = unguided_trajectories(geometry, config, arrivals, n_steps=300)
    boundary = spec.free_space.boundary
    for path in traj:
        pts = path[~np.isnan(path[:, 0])]  # entry point first, so never empty
        assert np.all(shapely.contains_xy(spec.free_space, pts[:, 0], pts[:, 1]))
        clearance = np.array([boundary.distance(shapely.Point(p)) for p in pts])
        assert clearance.min() > 0.2
        moves = shapely.linestrings(np.stack([pts[:-1], pts[1:]], axis=1))
        assert not np.any(shapely.intersects(boundary, moves))


@settings(max_examples=15, deadline=None)
@given(seed=st.integers(0, 2**63 - 1))
def test_searchers_only_stand_in_walkable_cells(two_rooms_geometry, config, seed):
    crowd = Crowd(two_rooms_geometry, config.replace(inflow=0.2, duration=100.0), seed)
    for _ in range(200):
        crowd.advance(1)
        s = crowd.state
        for i in np.flatnonzero(s.mode == EXPLORE):
            assert two_rooms_geometry.row_at(s.x[i], s.y[i]) >= 0


@settings(max_examples=10, deadline=None)
@given(seed=st.integers(0, 2**63 - 1), inflow=st.sampled_from([0.025, 0.05, 0.1]))
def test_counts_are_conserved(two_rooms_geometry, config, seed, inflow):
    cfg = config.replace(inflow=inflow, max_travel_time=120.0)
    crowd = Crowd(two_rooms_geometry, cfg, seed)
    total = len(crowd.arrivals)
    while crowd.time < cfg.duration + cfg.max_travel_time + 200:
        crowd.advance(3)
        c = crowd.counts()
        assert c["arrivals"] == c["arrived"] + c["censored"] + c["present"]
        assert c["arrivals"] == int(np.count_nonzero(crowd.arrivals.entry_step < crowd.step_index))
    assert crowd.counts() == {"arrivals": total, "present": 0, **_exits(crowd)}


def _exits(crowd):
    return {
        "arrived": int(np.count_nonzero(crowd.state.mode == ARRIVED)),
        "censored": int(np.count_nonzero(crowd.state.mode == GAVE_UP)),
    }


def test_give_up_censors_at_the_time_limit(crossing_geometry, config):
    cfg = config.replace(max_travel_time=15.0)
    arrivals = sample_arrivals(crossing_geometry, cfg, 3, count=300)
    times, censored = unguided_travel_times(crossing_geometry, cfg, arrivals)
    assert censored.any() and (~censored).any()
    np.testing.assert_array_equal(times[censored], 15.0)
    assert np.all(times[~censored] <= 15.0 + 100)  # route followers finish their walk


def test_twin_resimulation_reproduces_the_episode_trajectory(two_rooms_geometry, config):
    """A visitor walks exactly as its solo, unguided re-run: others never change its draws."""
    cfg = config.replace(inflow=0.1, duration=300.0)
    crowd = Crowd(two_rooms_geometry, cfg, seed=11)
    n_steps = 900
    episode = np.full((len(crowd.arrivals), n_steps, 2), np.nan)
    for t in range(n_steps):
        crowd.advance(1)
        present = (crowd.state.mode != WAITING) & (crowd.state.exit_age < 0)
        episode[present, t, 0] = crowd.state.x[present]
        episode[present, t, 1] = crowd.state.y[present]
    solo = unguided_trajectories(two_rooms_geometry, cfg, crowd.arrivals, n_steps=n_steps)
    for i, start in enumerate(crowd.arrivals.entry_step):
        life = episode[i, start:]
        alone = solo[i, 1 : 1 + len(life)]
        walking = ~np.isnan(life[:, 0]) & ~np.isnan(alone[:, 0])
        np.testing.assert_array_equal(life[walking], alone[walking])
    times, _ = unguided_travel_times(two_rooms_geometry, cfg, crowd.arrivals)
    done = crowd.state.exit_age >= 0
    np.testing.assert_array_equal(crowd.state.exit_age[done] * cfg.dt, times[done])


_DIGEST = textwrap.dedent(
    """
    import hashlib, sys
    sys.path.insert(0, {tests!r})
    from scenarios import TWO_ROOMS
    from guide_env.config import Config
    from guide_env.crowd.population import sample_arrivals, unguided_trajectories
    from guide_env.geometry import get_geometry
    from guide_env.maps import map_from_dict
    cfg = Config()
    geom = get_geometry(map_from_dict(TWO_ROOMS, "<two rooms>"), cfg)
    traj = unguided_trajectories(geom, cfg, sample_arrivals(geom, cfg, 2024), n_steps=400)
    print(hashlib.sha256(traj.tobytes()).hexdigest())
    """
)


@pytest.mark.parametrize("threads", ["1", "2"])
def test_same_seed_same_trajectories_in_another_process(two_rooms_geometry, config, threads):
    traj = unguided_trajectories(
        two_rooms_geometry, config, sample_arrivals(two_rooms_geometry, config, 2024), n_steps=400
    )
    here = hashlib.sha256(traj.tobytes()).hexdigest()
    script = _DIGEST.format(tests=os.path.dirname(__file__))
    env = dict(os.environ, NUMBA_NUM_THREADS=threads)
    out = subprocess.run(
        [sys.executable, "-c", script], capture_output=True, text=True, env=env, check=True
    )
    assert out.stdout.strip() == here


def test_different_seeds_give_different_visitors(two_rooms_geometry, config):
    a = sample_arrivals(two_rooms_geometry, config, 1)
    b = sample_arrivals(two_rooms_geometry, config, 2)
    assert len(a) != len(b) or not np.array_equal(a.time, b.time)


def test_arrivals_follow_the_poisson_process_and_weights(two_rooms_geometry, config):
    cfg = config.replace(inflow=0.1)
    counts = [len(sample_arrivals(two_rooms_geometry, cfg, s)) for s in range(300)]
    assert np.mean(counts) == pytest.approx(100, abs=2.0)  # 0.1/s over 1000 s
    assert np.var(counts) == pytest.approx(100, rel=0.25)  # Poisson: variance = mean
    many = sample_arrivals(two_rooms_geometry, cfg, 5, count=20000)
    gaps = np.diff(many.time)
    assert gaps.mean() == pytest.approx(10.0, rel=0.03)
    assert gaps.std() == pytest.approx(10.0, rel=0.05)  # exponential: std = mean
    assert np.bincount(many.entrance) / 20000 == pytest.approx([0.5, 0.5], abs=0.015)
    # destination weights 1, 1, 2 (tests/scenarios.py)
    assert np.bincount(many.dest) / 20000 == pytest.approx([0.25, 0.25, 0.5], abs=0.015)
    assert np.all(many.entry_step * cfg.dt >= many.time)
    assert np.all(many.entry_step * cfg.dt < many.time + cfg.dt)


def test_arrivals_stop_at_the_end_of_the_window(two_rooms_geometry, config):
    a = sample_arrivals(two_rooms_geometry, config.replace(duration=200.0), 9)
    assert np.all(a.time < 200.0)
    longer = sample_arrivals(two_rooms_geometry, config.replace(duration=400.0), 9)
    np.testing.assert_array_equal(longer.time[: len(a)], a.time)  # a prefix: same visitors
    assert len(sample_arrivals(two_rooms_geometry, config.replace(inflow=0.0), 9)) == 0
