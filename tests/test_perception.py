"""Robot perception: tracker noise, detector decisions, belief invariants and the calibration
criteria of docs/MODEL.md section 4.6 (back-and-forth by 4.5 s, wandering by 7.5 s, < 5% of
goal-directed walkers)."""

from __future__ import annotations

import ast
import math
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from perception_driver import Driver
from scipy.special import i0

import guide_env.perception as perception_pkg
from guide_env.config import Config
from guide_env.crowd.kernels import (
    EXPLORE,
    ROUTE,
    STAND,
    PedState,
    kernel_params,
)
from guide_env.crowd.population import Crowd, arrival_state, sample_arrivals
from guide_env.episode_kernel import RunArgs, advance_decisions, kernel_args
from guide_env.geometry import Geometry, get_geometry
from guide_env.geometry.tables import kernel_geometry
from guide_env.maps import map_from_dict
from guide_env.perception import (
    STANDING,
    STRAIGHT,
    TURNING,
    Perception,
    belief_params,
    destination_marginal,
    detect_window,
    p_uncertain,
    transition_row,
    uniform_belief,
    update_row,
)
from guide_env.perception.belief import nearest_row
from guide_env.perception.detector import still_speed, straight_resultant
from guide_env.perception.sight import sensor_params

THRESHOLD = 0.9  # pi-UncertaintyDetect's threshold (paper section V)

# A wide open room (20 x 20 m) with destinations near its walls: searchers wander in it.
WIDE_ROOM = {
    "format": "guideinit-map/1",
    "name": "wide room",
    "free_space": [[[0, 0], [20, 0], [20, 20], [0, 20]]],
    "entrances": [
        {"name": "south", "position": [10, 0], "heading_deg": 90},
        {"name": "west", "position": [0, 10], "heading_deg": 0},
    ],
    "destinations": [
        {"name": "north-east", "position": [18, 18]},
        {"name": "north-west", "position": [2, 18]},
        {"name": "south-east", "position": [18, 2]},
        {"name": "east", "position": [18.5, 10]},
    ],
}

# One convex room, destinations east, west and north of its middle (constructed cases).
HALL = {
    "format": "guideinit-map/1",
    "name": "hall",
    "free_space": [[[0, 0], [12, 0], [12, 8], [0, 8]]],
    "entrances": [{"name": "west", "position": [0, 4], "heading_deg": 0}],
    "destinations": [
        {"name": "east", "position": [10.5, 4.05]},
        {"name": "west", "position": [1.5, 4.05]},
        {"name": "north", "position": [6.05, 7.0]},
    ],
}


@pytest.fixture(scope="module")
def wide_geometry(config: Config) -> Geometry:
    return get_geometry(map_from_dict(WIDE_ROOM, "<wide room>"), config)


@pytest.fixture(scope="module")
def hall_geometry(config: Config) -> Geometry:
    return get_geometry(map_from_dict(HALL, "<hall>"), config)


def _window(start: tuple[float, float], velocities: list[tuple[float, float]], dt: float):
    """A (1, h + 1, 2) window of positions from a start and h velocity estimates."""
    pos = [np.asarray(start, dtype=float)]
    for v in velocities:
        pos.append(pos[-1] + dt * np.asarray(v, dtype=float))
    return np.ascontiguousarray(np.array(pos)[None])


def _polar(speed: float, deg: float) -> tuple[float, float]:
    return speed * math.cos(math.radians(deg)), speed * math.sin(math.radians(deg))


def _detect(w: np.ndarray, config: Config) -> tuple[int, float]:
    """The detector's status and mean direction [rad] on window row 0, with the speed and
    resultant thresholds the belief update uses."""
    v_still, r_straight = still_speed(config), straight_resultant(config.straight_threshold)
    status, ux, uy = detect_window(w, 0, config.dt, v_still, r_straight)
    return status, math.atan2(uy, ux)


# --- tracker -------------------------------------------------------------------------------


def test_tracker__noise_std_is_sigma_over_sqrt_scans(two_rooms_geometry: Geometry, config: Config):
    n = 40_000
    tracker = Driver(two_rooms_geometry, config.replace(observation_model="paper"), 11, n)
    zeros = np.zeros(n)
    tracker.step(7, zeros, zeros, np.ones(n, bool))
    tx, ty = tracker.perception.tracked_positions.T.copy()
    expected = config.sigma_pos / math.sqrt(config.scans_per_step)
    assert config.scans_per_step == 5
    for noise in (tx, ty):
        assert abs(noise.mean()) < 4 * expected / math.sqrt(n)
        assert noise.std() == pytest.approx(expected, rel=0.03)
    assert abs(np.corrcoef(tx, ty)[0, 1]) < 0.03
    tracker.step(8, zeros, zeros, np.ones(n, bool))
    tx2 = tracker.perception.tracked_positions[:, 0]
    assert abs(np.corrcoef(tx, tx2)[0, 1]) < 0.03  # independent from step to step


def test_tracker__deterministic_per_seed_and_velocity_is_difference_over_dt(
    two_rooms_geometry: Geometry, config: Config
):
    n = 50
    paper = config.replace(observation_model="paper")
    rng = np.random.default_rng(0)
    x, y = rng.uniform(0, 10, n), rng.uniform(0, 10, n)
    px, py = rng.uniform(0, 10, n), rng.uniform(0, 10, n)
    present = np.ones(n, bool)
    runs = []
    for seed in (3, 3, 4):
        tracker = Driver(two_rooms_geometry, paper, seed, n)
        tracker.step(11, px, py, present)
        before = tracker.perception.tracked_positions.copy()
        tracker.step(12, x, y, present)
        per = tracker.perception
        runs.append((before, per.tracked_positions.copy(), per.velocities.copy()))
    (before, after, velocity), same, other = runs
    for u, v in zip(runs[0], same, strict=True):
        np.testing.assert_array_equal(u, v)
    assert not np.any(other[1] == after)
    np.testing.assert_array_equal(velocity, (after - before) / paper.dt)


def test_perception__same_seed_same_tracks_whatever_the_positions_history(
    two_rooms_geometry: Geometry, config: Config
):
    """The noise of a row at a step does not depend on its earlier positions (hidden state)."""
    n = 4
    present = np.ones(n, bool)
    first = Driver(two_rooms_geometry, config, 5, n)
    second = Driver(two_rooms_geometry, config, 5, n)
    x = np.array([3.0, 15.0, 18.0, 7.0])
    y = np.array([2.0, 5.0, 7.0, 8.0])
    first.step(0, x, y, present)
    second.step(0, x + 1.0, y - 1.0, present)
    first.step(1, x, y, present)
    second.step(1, x, y, present)
    np.testing.assert_array_equal(
        first.perception.tracked_positions, second.perception.tracked_positions
    )


# --- detector ------------------------------------------------------------------------------


def test_detector__straight_walk_is_straight_with_its_direction(config: Config):
    w = _window((5.0, 5.0), [_polar(1.2, 30.0)] * 3, config.dt)
    status, u = _detect(w, config)
    assert status == STRAIGHT
    assert u == pytest.approx(math.radians(30.0))


@pytest.mark.parametrize(
    ("turns_deg", "expected"),
    [
        ((0.0, 0.0, 10.0), STRAIGHT),  # a small look: circular std 4.7 deg
        ((0.0, 0.0, 60.0), TURNING),  # a look of 60 deg
        ((0.0, 180.0, 0.0), TURNING),  # back and forth
        ((0.0, 90.0, 180.0), TURNING),  # turning around
    ],
)
def test_detector__turns_are_detected(config: Config, turns_deg, expected):
    w = _window((5.0, 5.0), [_polar(1.2, d) for d in turns_deg], config.dt)
    assert _detect(w, config)[0] == expected


def test_detector__threshold_is_the_circular_std(config: Config):
    """Directions (-a, 0, a) have circular std sqrt(-2 ln((1 + 2 cos a) / 3)): straight exactly
    when that is below delta."""
    delta = config.straight_threshold

    def std(a: float) -> float:
        return math.sqrt(-2.0 * math.log((1.0 + 2.0 * math.cos(a)) / 3.0))

    lo, hi = 0.0, math.pi / 2
    for _ in range(60):  # the spread a at which the std equals delta
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if std(mid) < delta else (lo, mid)
    for a, expected in ((0.98 * lo, STRAIGHT), (1.02 * lo, TURNING)):
        deg = math.degrees(a)
        w = _window((5.0, 5.0), [_polar(1.2, -deg), _polar(1.2, 0.0), _polar(1.2, deg)], 0.5)
        status, u = _detect(w, config)
        assert status == expected
        assert u == pytest.approx(0.0, abs=1e-12)


def test_detector__standing_is_no_observation_and_stopping_is_a_turn(config: Config):
    noise = [(0.1, -0.2), (-0.15, 0.1), (0.05, 0.2)]  # tracker noise of a standing pedestrian
    assert _detect(_window((5.0, 5.0), noise, config.dt), config)[0] == STANDING
    stop = [_polar(1.2, 45.0), _polar(1.2, 45.0), (0.05, 0.0)]
    status, u = _detect(_window((5.0, 5.0), stop, config.dt), config)
    assert status == TURNING
    assert u == pytest.approx(math.radians(45.0))


# --- belief: constructed cases --------------------------------------------------------------


def _random_belief(n_g: int, seed: int) -> np.ndarray:
    b = np.random.default_rng(seed).uniform(0.1, 1.0, (1, 2 * n_g))
    return b / b.sum()


@pytest.mark.parametrize(
    ("heading_deg", "labelled"),
    [(0.0, {0}), (180.0, {1}), (45.0, {0, 2}), (90.0, {2}), (-90.0, set())],
)
def test_transition__moves_uncertain_mass_of_labelled_destinations(
    hall_geometry: Geometry, config: Config, heading_deg: float, labelled: set[int]
):
    """At the hall's middle (6.05, 4.05): east and west are 4.5 m away, north 2.95 m; the field
    of view (85 degrees either side) decides which are labelled."""
    T, P = kernel_geometry(hall_geometry), belief_params(config, hall_geometry)
    n_g = hall_geometry.n_destinations
    before = _random_belief(n_g, 1)
    after = before.copy()
    hx, hy = math.cos(math.radians(heading_deg)), math.sin(math.radians(heading_deg))
    transition_row(T, P, after, 0, 6.05, 4.05, hx, hy)
    for g in range(n_g):
        if g in labelled:
            assert after[0, g] == before[0, g] + before[0, n_g + g]
            assert after[0, n_g + g] == 0.0
        else:
            assert after[0, g] == before[0, g]
            assert after[0, n_g + g] == before[0, n_g + g]
    assert after.sum() == pytest.approx(1.0, abs=1e-15)


def test_transition__off_grid_position_uses_the_nearest_walkable_cell(
    hall_geometry: Geometry, config: Config
):
    T, P = kernel_geometry(hall_geometry), belief_params(config, hall_geometry)
    assert hall_geometry.row_at(6.05, 7.85) == -1  # inside the wall margin
    row = nearest_row(T, P, 6.05, 7.85)
    assert row >= 0
    assert hall_geometry.centres[row] == pytest.approx([6.05, 7.65])
    assert nearest_row(T, P, 100.0, 100.0) == -1
    far = _random_belief(hall_geometry.n_destinations, 2)
    unchanged = far.copy()
    transition_row(T, P, far, 0, 100.0, 100.0, 1.0, 0.0)
    np.testing.assert_array_equal(far, unchanged)


def test_update__equals_transition_then_bayes_rule(hall_geometry: Geometry, config: Config):
    """A noise-free straight window walking east along y = 4.05: the update is the transition at
    its end (east is labelled) times the likelihoods of docs/MODEL.md section 4.5, normalised."""
    T, P = kernel_geometry(hall_geometry), belief_params(config, hall_geometry)
    n_g = hall_geometry.n_destinations
    w = _window((4.85, 4.05), [(1.2, 0.0)] * 3, config.dt)
    belief = _random_belief(n_g, 3)
    prior = belief.copy()
    assert update_row(T, P, belief, 0, w) == STRAIGHT

    moved = prior[0].copy()
    moved[0] += moved[n_g]
    moved[n_g] = 0.0
    beta, eps = config.direction_concentration, config.turn_probability_certain
    start = w[0, 0]
    mu = [math.atan2(*(hall_geometry.dest_xy[g] - start)[::-1]) for g in range(n_g)]
    vm = np.exp(beta * np.cos(np.array(mu))) / (2 * math.pi * i0(beta))
    like = np.concatenate(
        [(1 - eps) * vm, np.full(n_g, math.exp(-config.look_rate * 3) / (2 * math.pi))]
    )
    expected = moved * like
    expected /= expected.sum()
    np.testing.assert_allclose(belief[0], expected, rtol=1e-9, atol=1e-300)


def test_update__standing_window_leaves_the_belief_unchanged(
    hall_geometry: Geometry, config: Config
):
    T, P = kernel_geometry(hall_geometry), belief_params(config, hall_geometry)
    belief = _random_belief(hall_geometry.n_destinations, 4)
    before = belief.copy()
    w = _window((6.05, 4.05), [(0.1, 0.0), (-0.1, 0.1), (0.0, -0.1)], config.dt)
    assert update_row(T, P, belief, 0, w) == STANDING
    np.testing.assert_array_equal(belief, before)


def test_update__no_underflow_with_extreme_evidence(hall_geometry: Geometry):
    """A very sharp direction model and hundreds of contradicting windows: rows stay finite and
    sum to one."""
    config = Config(direction_concentration=5000.0, turn_probability_certain=1e-12)
    T, P = kernel_geometry(hall_geometry), belief_params(config, hall_geometry)
    belief = uniform_belief(2, hall_geometry.n_destinations)
    east = _window((4.85, 2.05), [(1.2, 0.0)] * 3, config.dt)
    west = _window((7.85, 2.05), [(-1.2, 0.0)] * 3, config.dt)
    wiggle = _window((6.05, 2.05), [(1.2, 0.0), (0.0, 1.2), (-1.2, 0.0)], config.dt)
    for k in range(300):
        w = np.concatenate([east if k % 2 else west, wiggle])
        for i in range(2):
            update_row(T, P, belief, i, w)
        assert np.all(np.isfinite(belief))
        np.testing.assert_allclose(belief.sum(axis=1), 1.0, atol=1e-12)


def test_marginals(hall_geometry: Geometry):
    b = np.array([[0.1, 0.2, 0.3, 0.05, 0.15, 0.2]])
    assert p_uncertain(b)[0] == pytest.approx(0.4)
    np.testing.assert_allclose(destination_marginal(b)[0], [0.15, 0.35, 0.5])
    u = uniform_belief(3, hall_geometry.n_destinations)
    np.testing.assert_allclose(u, 1.0 / 6.0)


# --- belief invariants for arbitrary tracks ---------------------------------------------------

_coordinate = st.floats(-1e4, 1e4, allow_nan=False, allow_infinity=False)
_step = st.one_of(
    st.just((0.0, 0.0)),  # standing still
    st.tuples(st.floats(-0.7, 0.7), st.floats(-0.7, 0.7)),  # walking and turning
    st.tuples(_coordinate, _coordinate),  # jumps, far off the map
)


@settings(
    max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(
    start=st.tuples(st.floats(-3.0, 25.0), st.floats(-3.0, 13.0)),
    steps=st.lists(st.lists(_step, min_size=3, max_size=3), min_size=2, max_size=12),
    sigma=st.sampled_from([0.0, 0.1, 1.0]),
)
def test_beliefs__sum_to_one_in_unit_interval_for_any_track(
    two_rooms_geometry: Geometry, start, steps, sigma
):
    config = Config(sigma_pos=sigma)
    n = 3
    robot = Driver(two_rooms_geometry, config, 9, n)
    per = robot.perception
    present = np.ones(n, bool)
    pos = np.array(start, dtype=float)
    t = 0
    robot.step(t, np.full(n, pos[0]), np.full(n, pos[1]), present)
    for group in steps:
        for dx, dy in group:
            t += 1
            pos = pos + np.array([dx, dy])
            x = pos[0] + np.array([0.0, 0.05, -0.05])
            robot.step(t, x, np.full(n, pos[1]), present)
        robot.decide(present)
        b = per.beliefs
        assert np.all(np.isfinite(b))
        assert np.all((b >= 0.0) & (b <= 1.0))
        np.testing.assert_allclose(b.sum(axis=1), 1.0, atol=1e-12)
        assert np.all(np.isfinite(per.tracked_positions))


# --- Perception: bookkeeping ------------------------------------------------------------------


def test_perception__paper_entrants_start_fresh_absent_rows_keep_their_values(
    two_rooms_geometry: Geometry,
):
    config = Config(observation_model="paper")
    n = 2
    robot = Driver(two_rooms_geometry, config, 1, n)
    per = robot.perception
    prior = 1.0 / (2 * two_rooms_geometry.n_destinations)
    both = np.ones(n, bool)
    only_first = np.array([True, False])
    x = np.array([2.0, 14.0])
    y = np.array([2.0, 2.0])
    for t in range(4):  # h velocity estimates need h + 1 tracked positions
        robot.step(t, x + 0.6 * t, y, both)
        if t < 3:
            robot.decide(both)
            np.testing.assert_array_equal(per.beliefs, prior)  # no full window yet
    np.testing.assert_allclose(per.velocities[:, 0], 1.2, atol=0.5)  # 0.6 m per 0.5 s step
    robot.decide(both)
    assert not np.allclose(per.beliefs, prior)
    once = per.beliefs.copy()
    robot.decide(both)  # the same window again: no new evidence
    np.testing.assert_array_equal(per.beliefs, once)

    kept = per.tracked_positions[1].copy(), per.beliefs[1].copy()
    robot.step(4, x + 2.4, y, only_first)
    robot.decide(only_first)
    np.testing.assert_array_equal(per.tracked_positions[1], kept[0])
    np.testing.assert_array_equal(per.beliefs[1], kept[1])
    np.testing.assert_array_equal(per.present, only_first)
    robot.step(5, x + 3.0, y, both)  # row 1 re-enters: a fresh track and the even prior
    np.testing.assert_array_equal(per.beliefs[1], prior)
    np.testing.assert_array_equal(per.velocities[1], [0.0, 0.0])
    assert per.track_length[1] == 1

    for view in (per.beliefs, per.tracked_positions, per.velocities, per.present):
        with pytest.raises(ValueError):
            view[0] = 1.0  # read-only views


def test_perception__model_entrants_start_searching_and_every_step_updates(
    two_rooms_geometry: Geometry, config: Config
):
    n_g = two_rooms_geometry.n_destinations
    prior = np.concatenate([np.zeros(n_g), two_rooms_geometry.dest_weight])
    n = 2
    robot = Driver(two_rooms_geometry, config, 1, n)
    per = robot.perception
    both = np.ones(n, bool)
    x = np.array([2.0, 14.0])  # far from the entrances: the first position keeps the prior
    y = np.array([2.0, 2.0])
    robot.step(0, x, y, both)
    np.testing.assert_array_equal(per.beliefs, np.tile(prior, (n, 1)))
    np.testing.assert_allclose(per.headings, 1.0 / two_rooms_geometry.dir_cos.shape[0])
    seen = []
    for t in range(1, 4):
        robot.step(t, x + 0.6 * t, y, both)
        seen.append(per.beliefs.copy())
        robot.decide(both)  # decisions add nothing: the steps were scored as they came
        np.testing.assert_array_equal(per.beliefs, seen[-1])
    assert not np.array_equal(seen[0], seen[1])
    n_dir = two_rooms_geometry.dir_cos.shape[0]
    assert set(per.headings.argmax(axis=1)) <= {0, n_dir - 1}  # the sectors either side of east
    kept = per.beliefs[1].copy()
    robot.step(4, x + 2.4, y, np.array([True, False]))
    np.testing.assert_array_equal(per.beliefs[1], kept)
    robot.step(5, x + 3.0, y, both)  # row 1 re-enters: a fresh track and the prior
    np.testing.assert_array_equal(per.beliefs[1], prior)


def test_perception__model_entrant_first_step_is_scored_from_its_entrance(
    two_rooms_geometry: Geometry, config: Config
):
    """One step in from an entrance along its inward heading, the heading belief is that
    sector's; the same position with no entrance near keeps any heading."""
    g = two_rooms_geometry
    sector = int(g.entry_sector[0])
    x = g.entry_xy[0, 0] + config.step_length * g.dir_cos[sector]
    y = g.entry_xy[0, 1] + config.step_length * g.dir_sin[sector]
    robot = Driver(g, config.replace(sigma_pos=0.0), 1, 1)
    robot.step(0, np.array([x]), np.array([y]), np.ones(1, bool))
    per = robot.perception
    assert int(per.headings[0].argmax()) == sector
    assert per.headings[0, sector] > 0.5


def _copy_state(s: PedState) -> PedState:
    return PedState(*(a.copy() for a in s))


def test_perception__beliefs_depend_on_positions_only(two_rooms_geometry: Geometry, config: Config):
    """Two crowds with different destinations, modes and streams but the same positions give
    the same tracks and beliefs."""
    crowd = Crowd(two_rooms_geometry, config, 21)
    twin = _copy_state(crowd.state)
    n_g = two_rooms_geometry.n_destinations
    n = len(crowd.arrivals)
    first = Driver(two_rooms_geometry, config, 8, n)
    second = Driver(two_rooms_geometry, config, 8, n)
    for t in range(400):
        crowd.advance(1)
        s = crowd.state
        present = np.isin(s.mode, (EXPLORE, ROUTE, STAND))
        for name in ("x", "y"):
            getattr(twin, name)[:] = getattr(s, name)
        twin.dest[:] = (s.dest + 1) % n_g
        twin.mode[:] = np.where(s.mode == EXPLORE, ROUTE, np.where(s.mode == ROUTE, EXPLORE, 9))
        twin.key[:] = s.key[::-1]
        first.step(t, s.x, s.y, present)
        second.step(t, twin.x.copy(), twin.y.copy(), present.copy())
        if (t + 1) % config.steps_per_decision == 0:
            first.decide(present)
            second.decide(present)
    a, b = first.perception, second.perception
    assert np.any(a.p_uncertain() != 0.5)
    np.testing.assert_array_equal(a.beliefs, b.beliefs)
    np.testing.assert_array_equal(a.tracked_positions, b.tracked_positions)


def test_perception__never_imports_the_hidden_pedestrian_state():
    """Perception may use the random-stream helpers but not the crowd's state or kernels."""
    root = Path(perception_pkg.__file__).parent
    for path in root.glob("*.py"):
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.ImportFrom) and node.module:
                assert node.module not in (
                    "guide_env.crowd.kernels",
                    "guide_env.crowd.population",
                ), path.name


# --- calibration (docs/MODEL.md section 4.6, paper section V) -----------------------------------


def _back_and_forth(geometry: Geometry, config: Config, n: int, seed: int) -> np.ndarray:
    """P(uncertain) after each of 3 updates of synthetic pedestrians that walk at walking speed
    from a random walkable cell in a random direction and reverse every 1 or 2 steps."""
    rng = np.random.default_rng(seed)
    pos = geometry.centres[rng.integers(0, geometry.centres.shape[0], n)].copy()
    theta = rng.uniform(0.0, 2 * math.pi, n)
    step = config.step_length * np.stack([np.cos(theta), np.sin(theta)], axis=1)
    sign = np.ones(n)
    left = rng.integers(1, 3, n)
    robot = Driver(geometry, config, seed, n)
    present = np.ones(n, bool)
    robot.step(0, pos[:, 0], pos[:, 1], present)
    out = []
    for t in range(1, 3 * config.steps_per_decision + 1):
        pos += sign[:, None] * step
        left -= 1
        flip = left == 0
        sign[flip] *= -1
        left[flip] = rng.integers(1, 3, int(flip.sum()))
        robot.step(t, pos[:, 0], pos[:, 1], present)
        if t % config.steps_per_decision == 0:
            robot.decide(present)
            out.append(robot.perception.p_uncertain().copy())
    return np.array(out).T


def _crowd_run(
    geometry: Geometry, config: Config, n: int, n_steps: int, route: bool, seed: int
) -> tuple[np.ndarray, np.ndarray]:
    """Run ``n`` pedestrians entering together (route followers from the start if ``route``)
    through the episode kernel, as the world runs them while the robot keeps its course.
    Returns P(uncertain) at every decision (column 0: the prior; NaN once gone) and each
    pedestrian's mode at every decision."""
    arrivals = sample_arrivals(geometry, config, seed, count=n)
    state = arrival_state(geometry, arrivals, waiting=False)
    if route:
        for i in range(n):
            row = geometry.row_at(state.x[i], state.y[i])
            state.wp[i] = geometry.cell_wp[state.dest[i], row]
            state.mode[i] = ROUTE
    per = Perception(geometry, config, seed + 1, n)
    args = kernel_args(kernel_geometry(geometry), kernel_params(config), state, per)
    k = config.steps_per_decision
    pu = np.full((n, n_steps // k + 1), np.nan)
    modes = np.zeros((n, n_steps // k + 1), np.int8)
    pu[:, 0] = 0.5
    modes[:, 0] = state.mode
    no_guidance = np.full(n, -1, np.int64)
    present = np.zeros(n, bool)
    no_robot = np.full(1, -1, np.int64)  # no slots and no robot's target
    closed = declines = np.zeros(n, bool)  # nobody guided, nobody declining
    no_body, everyone = np.zeros((1, 1, 3)), sensor_params(config)  # the paper's tracker
    world = RunArgs(
        args.crowd,
        args.perception,
        no_guidance,
        present,
        no_robot,
        closed,
        no_robot,
        declines,
        no_body,
        everyone,
    )
    for d in range(1, n_steps // k + 1):
        # one decision of k steps, beliefs updated at its end; the slots are not assigned
        t0 = (d - 1) * k
        advance_decisions(
            args.geometry, args.params, args.belief, tuple(world), t0, k, 1, 0, 0, False, True, True
        )
        if not present.any():
            break
        pu[present, d] = per.p_uncertain()[present]
        modes[:, d] = state.mode
    return pu, modes


@pytest.mark.slow
@pytest.mark.parametrize("observation_model", ["model", "paper"])
def test_calibration__back_and_forth_detected_within_4_5_s(
    two_rooms_geometry: Geometry,
    crossing_geometry: Geometry,
    wide_geometry: Geometry,
    observation_model: str,
):
    """At least 90% of back-and-forth walkers pass 0.9 within 3 updates (measured 97-98% with
    the paper's model; the rest are near a destination, whose mass the transition first moves
    to 'certain'; the model's prior holds searching from the start)."""
    config = Config(observation_model=observation_model)
    for seed, geometry in enumerate((two_rooms_geometry, crossing_geometry, wide_geometry)):
        pu = _back_and_forth(geometry, config, 300, seed)
        assert np.mean(pu.max(axis=1) > THRESHOLD) >= 0.9


@pytest.mark.slow
@pytest.mark.parametrize("observation_model", ["model", "paper"])
def test_calibration__wandering_in_a_wide_room_detected_within_7_5_s(
    wide_geometry: Geometry, observation_model: str
):
    """Median time of the first pass over 0.9, among pedestrians still searching 7.5 s after
    entering a 20 x 20 m room (paper: measured 6.0 s, 69% pass by 7.5 s; model: from the
    first update)."""
    config = Config(observation_model=observation_model)
    pu, modes = _crowd_run(wide_geometry, config, 400, 60, route=False, seed=3)
    dt_update = config.decision_period
    wandering = modes[:, int(7.5 / dt_update)] == EXPLORE
    assert wandering.sum() > 300
    passed = pu[wandering] > THRESHOLD
    first = np.where(passed.any(axis=1), passed.argmax(axis=1) * dt_update, np.inf)
    assert np.median(first) <= 7.5


@pytest.mark.slow
def test_calibration__paper_few_goal_directed_walkers_ever_pass_the_threshold(
    two_rooms_geometry: Geometry, crossing_geometry: Geometry, wide_geometry: Geometry
):
    """Pedestrians that know their route from the entrance: under 5% ever pass 0.9 over their
    whole walk (measured 0 of 1,200). The ``model`` observation model cannot be asked this:
    in its pedestrian model nobody enters knowing the route (see the next test)."""
    config = Config(observation_model="paper")
    ever = []
    for seed, geometry in enumerate((two_rooms_geometry, crossing_geometry, wide_geometry)):
        pu, _ = _crowd_run(geometry, config, 400, 600, route=True, seed=40 + seed)
        assert np.all(np.isnan(pu[:, -1]))  # everyone arrived
        ever.append(np.nan_to_num(pu) > THRESHOLD)
    assert np.mean(np.concatenate([e.any(axis=1) for e in ever])) < 0.05


@pytest.mark.slow
def test_calibration__model_few_walkers_who_learnt_their_route_pass_the_threshold(
    two_rooms_geometry: Geometry, crossing_geometry: Geometry, wide_geometry: Geometry
):
    """Searchers who labelled their destination: under 5% pass 0.9 at any update from the one
    after they learnt it on (measured 0 of about 650 walkers' updates)."""
    config = Config(observation_model="model")
    ever = []
    for seed, geometry in enumerate((two_rooms_geometry, crossing_geometry, wide_geometry)):
        pu, modes = _crowd_run(geometry, config, 400, 600, route=False, seed=40 + seed)
        knows = modes == ROUTE
        first = np.where(knows.any(axis=1), knows.argmax(axis=1), pu.shape[1])
        after = knows & (np.arange(pu.shape[1])[None, :] > first[:, None]) & ~np.isnan(pu)
        walkers = after.any(axis=1)
        ever.append(((pu > THRESHOLD) & after).any(axis=1)[walkers])
    ever = np.concatenate(ever)
    assert ever.size > 300
    assert np.mean(ever) < 0.05
