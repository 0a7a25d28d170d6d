"""A robot that drives (``robot_motion="drive"``): shortest paths in the walkable space, the
pursuit of a visitor, and a world whose robot stays in free space within its speed."""

from __future__ import annotations

import math

import numpy as np
import pytest
import shapely
from hypothesis import given, settings
from hypothesis import strategies as st
from scenarios import summary_records

import baselines
from baselines.switch_times import drive_times, robot_time
from guide_env.build import build_world
from guide_env.config import Config, ConfigError
from guide_env.driving import distance_field, drive, drive_routes, home_position, pursue
from guide_env.geometry.raycast import point_clearance, segment_hits_walls
from guide_env.geometry.tables import kernel_geometry
from guide_env.perception.belief import belief_params
from guide_env.perception.sight import sensor_params
from guide_env.perception.tracking import tracked_position
from guide_env.robot import Robot, RobotMode
from guide_env.world import Action
from harness.report import markdown
from harness.stats import summarise

DRIVE = Config(robot_motion="drive")
# [m] the clearance of the walkable space: the free space eroded by a little less than the body
# margin, with round corners drawn as chords of 45 degrees
CLEARANCE = (DRIVE.body_margin - 0.02) * math.cos(math.pi / 8) - 1e-9


EVERYONE = sensor_params(Config())  # the paper's tracker: the target is always seen


def _pose(x: float, y: float) -> np.ndarray:
    return np.array([x, y, 0.0])


def _in_robot_space(spec, geometry, points: np.ndarray) -> None:
    """Every point is in the free space and clear of its walls by the walkable clearance."""
    assert shapely.contains_xy(spec.free_space, points[:, 0], points[:, 1]).all()
    for x, y in points:
        assert point_clearance(x, y, geometry.walls) >= CLEARANCE


def test_the_fields_are_checked_and_off_by_default():
    assert Config().robot_motion == "lump" and not Config().drives
    assert (DRIVE.prep_steps, DRIVE.approach_steps, DRIVE.drive_step) == (4, 120, 0.5)
    with pytest.raises(ConfigError, match="robot_motion"):
        Config(robot_motion="fly")
    with pytest.raises(ConfigError, match=r"drive_prep.*whole number"):
        Config(drive_prep=0.7)
    with pytest.raises(ConfigError, match=r"approach_limit.*must exceed"):
        Config(drive_prep=10.0, approach_limit=10.0)
    with pytest.raises(ConfigError, match="robot_speed"):
        Config(robot_speed=0.0)


@settings(max_examples=40, deadline=None)
@given(start=st.integers(0, 10**6), g=st.integers(0, 2), budget=st.floats(0.2, 3.0))
def test_driving_to_a_destination_follows_its_geodesic(
    two_rooms, two_rooms_geometry, start, g, budget
):
    """Step by step, at most ``budget`` metres each, the robot reaches the destination having
    driven the pedestrians' geodesic (the shortest path in the walkable space), and never
    leaves that space."""
    geometry = two_rooms_geometry
    routes = drive_routes(geometry)
    x, y = geometry.centres[start % len(geometry.centres)]
    goal = geometry.dest_xy[g]
    expected = geometry.geodesic(x, y, g)
    points, total = [(x, y)], 0.0
    for _ in range(int(expected / budget) + 3):
        x, y, driven = drive(routes, x, y, goal[0], goal[1], budget)
        assert driven <= budget + 1e-12
        assert math.hypot(x - points[-1][0], y - points[-1][1]) <= driven + 1e-9
        points.append((x, y))
        total += driven
    assert (x, y) == pytest.approx(tuple(goal), abs=1e-9)
    assert total == pytest.approx(expected, rel=1e-6)
    _in_robot_space(two_rooms, geometry, np.array(points))


def test_a_visitor_standing_in_the_open_is_reached_after_prep_and_the_gap(two_rooms_geometry):
    geometry = two_rooms_geometry
    G, routes = kernel_geometry(geometry), drive_routes(geometry)
    # stands still at a cell centre (the robot's goal), 5 m from the robot and in sight
    track = np.tile([[8.05, 8.05]], (60, 1))
    out = np.empty((60, 3))
    contact, end = pursue(G, routes, _pose(3.05, 8.05), track, track, EVERYONE, 4, 0.5, 1.75, out)
    assert contact == end == 4 + math.ceil((5.0 - 1.75) / 0.5)
    assert math.hypot(*(out[contact, :2] - track[contact])) <= 1.75
    np.testing.assert_array_equal(out[:5, :2], np.tile([3.05, 8.05], (5, 1)))  # preparing


def test_an_approach_to_a_visitor_who_leaves_fails_where_it_left(two_rooms_geometry):
    geometry = two_rooms_geometry
    G, routes = kernel_geometry(geometry), drive_routes(geometry)
    track = np.tile([[18.0, 8.0]], (60, 1))  # far across the door: 15 m and more to drive
    track[9:] = np.nan  # gone after 9 steps
    out = np.empty((60, 3))
    assert pursue(G, routes, _pose(3.0, 8.0), track, track, EVERYONE, 4, 0.5, 1.5, out) == (-1, 9)


def test_an_approach_that_cannot_catch_up_ends_at_its_limit(two_rooms_geometry):
    geometry = two_rooms_geometry
    G, routes = kernel_geometry(geometry), drive_routes(geometry)
    steps = 20
    track = np.stack([np.linspace(2.0, 9.0, steps + 1), np.full(steps + 1, 2.0)], axis=1)
    out = np.empty((steps + 1, 3))  # walks away at 0.7 m a step, the robot drives 0.5
    args = (EVERYONE, 0, 0.5, 1.0, out)
    assert pursue(G, routes, _pose(0.9, 9.0), track, track, *args) == (-1, steps)


def test_a_drive_that_never_reaches_fails_at_its_end_where_the_robot_got_to():
    robot = Robot(DRIVE, position=np.zeros(2))
    approach = np.stack([np.arange(11) * 0.5, np.zeros(11), np.zeros(11)], axis=1)
    assert robot.initiate(3, 0, approach=approach, reaches=False) == 10
    assert robot.where(4).tolist() == [2.0, 0.0]
    deployed, event, at = robot.advance(0, 30, 2**62)  # the target stays in the map
    assert (deployed, event, at) == (10, "failed", 10)
    assert robot.mode == RobotMode.AVAILABLE and robot.position.tolist() == [5.0, 0.0]
    assert robot.driven == pytest.approx(5.0)


def test_an_aborted_drive_stops_where_it_is():
    robot = Robot(DRIVE, position=np.zeros(2))
    approach = np.stack([np.arange(11) * 0.5, np.zeros(11), np.zeros(11)], axis=1)
    robot.initiate(3, 100, approach=approach)
    robot.advance(100, 3, 2**62)
    robot.abort(103)
    assert robot.position.tolist() == [1.5, 0.0] and robot.driven == pytest.approx(1.5)
    assert robot.services[-1].outcome == "aborted"


def test_the_robot_starts_at_the_maps_home_in_its_own_space(two_rooms, two_rooms_geometry):
    home = home_position(two_rooms_geometry, (3.0, 8.0))
    assert math.hypot(home[0] - 3.0, home[1] - 8.0) < two_rooms_geometry.cell_size
    assert two_rooms_geometry.row_at(*home) >= 0
    entry = home_position(two_rooms_geometry, None)  # no home: by the first entrance
    assert math.hypot(*(entry - two_rooms_geometry.entry_xy[0])) < two_rooms_geometry.cell_size


@pytest.mark.parametrize("occupancy", ["switch", "switch_and_guide"])
def test_a_driving_robot_stays_in_free_space_within_its_speed(occupancy):
    """An episode of pi-Now on domain II: every position the robot takes is in the free
    space, clear of the walls, and one step from the last at most its speed."""
    world = build_world("II", robot_motion="drive", robot_occupancy=occupancy)
    approaches: dict[int, np.ndarray] = {}
    seen = []

    def watch(w, actions, outcomes):
        robot = w.robots[0]
        if robot.approach is not None:
            approaches[id(robot.approach)] = robot.approach[:, :2]
        seen.append(w.view(0).position)

    metrics = baselines.run_episode(world, [baselines.make("now", world)], 3, watch)
    assert metrics["attempted_switches"] > 10 and metrics["distance_driven"] > 50
    free = world.spec.free_space
    for path in approaches.values():
        steps = np.hypot(*np.diff(path, axis=0).T)
        assert steps.max() <= DRIVE.drive_step + 1e-9
        _in_robot_space(world.spec, world.geometry, path)
    assert all(p is not None and shapely.contains_xy(free, *p) for p in seen)
    services = world.robots[0].services
    reached = [s for s in services if s.guide_step >= 0]
    assert reached and all(s.guide_step - s.start_step >= DRIVE.prep_steps for s in reached)
    times = [(s.guide_step - s.start_step) * DRIVE.dt for s in reached]
    assert metrics["approach_time_median"] == pytest.approx(np.median(times))


def test_the_lump_sum_robot_has_no_body_and_reports_its_switch():
    world = build_world("II")
    metrics = baselines.run_episode(world, [baselines.make("now", world)], 3)
    assert world.view(0).position is None and world.robots[0].position is None
    assert metrics["distance_driven"] == 0.0
    assert metrics["approach_time_median"] == metrics["approach_time_p90"] == 20.0


def test_a_drive_episode_is_the_same_for_one_seed_and_differs_from_the_lump_sum():
    worlds = [build_world("II", robot_motion="drive", inflow=0.1) for _ in range(2)]
    runs = [baselines.run_episode(w, [baselines.make("now", w)], 8) for w in worlds]
    assert runs[0] == runs[1]
    lump = build_world("II", inflow=0.1)
    assert baselines.run_episode(lump, [baselines.make("now", lump)], 8) != runs[0]


def test_a_switch_ends_with_the_robot_in_reach_and_sight_of_its_standing_target():
    """At the contact step the target starts to stand: the robot is then within reach of the
    target's track of that step, with a clear line of sight."""
    world = build_world("II", robot_motion="drive")
    world.reset(5)
    checked = 0
    while not world.done and checked < 5:
        view = world.view(0)
        if not view.candidates.any():
            world.decide([Action.keep()])
            continue
        target = int(view.pedestrians.ids[np.flatnonzero(view.candidates)[-1]])
        world.decide([Action.initiate(target)])
        while world.robots[0].mode == RobotMode.SWITCHING and not world.done:
            world.decide([Action.keep()])
        service = world.robots[0].services[-1]
        if service.outcome != "completed":
            continue
        s, p = world.crowd.state, world.perception.state  # standing since the contact step
        x, y = tracked_position(
            p.keys[target], service.guide_step, s.x[target], s.y[target], p.sigma, p.n_scans
        )
        rx, ry = world.robots[0].position
        assert math.hypot(x - rx, y - ry) <= DRIVE.reach
        assert not segment_hits_walls(rx, ry, x, y, world.geometry.walls)
        checked += 1
    assert checked == 5


def test_the_summary_shows_the_driving_table_where_the_robot_drove():
    def records(driven: float) -> list[dict]:
        def columns(s: int) -> dict:
            return {
                "distance_driven": driven * (s + 1),
                "approach_time_median": 8.0 if driven else 20.0,
            }

        return summary_records(0.05, columns)

    lump, driving = summarise(records(0.0)), summarise(records(100.0))
    assert "table_4" not in lump and "Distance driven" not in markdown(lump)
    table = driving["table_4"]
    assert (table["main"], table["bracket"]) == ("distance_driven", "approach_time_median")
    assert table["rows"][0]["policies"]["now"]["distance_driven"]["mean"] == 200.0
    assert "Distance driven, m [approach time median, s]" in markdown(driving)


def test_the_planners_predict_a_drive_by_its_intercept(two_rooms_geometry):
    """A sample standing 5 m from the robot in sight is reached after the preparation and the
    gap less the reach; a sample that leaves first or stays out of reach is never reached."""
    geometry = two_rooms_geometry
    G = kernel_geometry(geometry)
    bp = belief_params(DRIVE, geometry)
    field = distance_field(G, 3.05, 8.05)
    assert field[geometry.row_at(8.05, 8.05)] == pytest.approx(5.0)
    path = np.tile([[8.05, 8.05]], (3, 131, 1))
    path[1, 8:] = np.nan  # gone after 8 steps
    path[2] = [19.05, 2.05]  # across the door: farther than the limit allows
    out = np.empty((3, 2), dtype=np.int64)
    deferrals = np.array([0, 3])
    drive_times(G, bp, path, deferrals, field, 4, 0.5, 1.5, 20, out)
    assert out[0].tolist() == [11, 11] and out[1].tolist() == [-1, -1]
    assert out[2].tolist() == [-1, -1]
    times = robot_time(DRIVE, out)
    assert times[0].tolist() == [5.5, 5.5] and times[2].tolist() == [60.0, 60.0]
    assert (robot_time(Config(), out) == Config().offer_cost).all()
