"""Waiting points (``waiting="points"``): where they are, the robot's way there while it stays
available, the actions and mask that name them, and the scripted agents' waiting rule."""

from __future__ import annotations

import copy
import math

import numpy as np
import pytest
import shapely
from hypothesis import given, settings
from hypothesis import strategies as st
from scenarios import TWO_ROOMS

import baselines
from baselines.waiting_rule import WaitingRule, crowd_in_sight
from guide_env.build import build_world
from guide_env.config import Config, ConfigError
from guide_env.driving import drive_routes, home_pose
from guide_env.envs.codec import ObservationCodec
from guide_env.geometry.raycast import point_clearance
from guide_env.maps import load_map, map_from_dict
from guide_env.maps.model import MapError
from guide_env.maps.saving import save_map
from guide_env.robot import RobotMode
from guide_env.waiting import DERIVED_POINTS, route_poses, waiting_poses
from guide_env.world import Action

WAIT = Config(robot_motion="drive", waiting="points")
SEE_AND_WAIT = WAIT.replace(sensing="line_of_sight")
CLEARANCE = (WAIT.body_margin - 0.02) * math.cos(math.pi / 8) - 1e-9  # the walkable space's


def _in_robot_space(world, xy: np.ndarray) -> None:
    """Every point is a point of the free space, clear of its walls as the walkable space is."""
    assert shapely.contains_xy(world.spec.free_space, xy[:, 0], xy[:, 1]).all()
    for x, y in xy:
        assert point_clearance(x, y, world.geometry.walls) >= CLEARANCE


def test_the_field_is_off_by_default_and_needs_a_driving_robot():
    assert Config().waiting == "in_place"
    assert build_world("II").n_waits == 0
    with pytest.raises(ConfigError, match=r"'waiting'.*robot_motion='drive'"):
        Config(waiting="points")
    with pytest.raises(ConfigError, match="waiting"):
        Config(robot_motion="drive", waiting="everywhere")


@pytest.mark.parametrize("domain", ["I", "II", "III", "procedural:rooms:3"])
def test_derived_waiting_points_are_valid_free_space_points(domain):
    """The home first, then as many derived points on every map: walkable cell centres of the
    free space, each apart from the others, facing what they see."""
    world = build_world(domain, config=WAIT)
    poses = world.bodies.waiting
    assert poses.shape == (1 + DERIVED_POINTS, 3) and np.isfinite(poses).all()
    np.testing.assert_array_equal(poses[0], home_pose(world.geometry, world.spec.robot_home))
    _in_robot_space(world, poses[:, :2])
    assert all(world.geometry.row_at(x, y) >= 0 for x, y in poses[:, :2])
    gaps = np.hypot(*(poses[:, None, :2] - poses[None, :, :2]).transpose(2, 0, 1))
    assert gaps[~np.eye(len(poses), dtype=bool)].min() > 0


def test_derived_points_see_more_of_the_building_than_the_home_alone():
    world = build_world("III", config=SEE_AND_WAIT)
    cells = world.geometry.centres
    sensor = world.bodies.sensor
    walls = world.geometry.walls
    by_point = np.array(
        [
            [crowd_in_sight(walls, sensor, pose[None], cell[None])[0] for cell in cells]
            for pose in world.bodies.waiting
        ]
    )
    assert by_point.any(axis=0).mean() > 1.5 * by_point[0].mean()


def test_declared_waiting_points_are_used_at_their_nearest_walkable_cell(tmp_path):
    data = {**copy.deepcopy(TWO_ROOMS), "waiting_points": [[2.0, 8.0], [17.0, 5.0]]}
    spec = map_from_dict(data, "<two rooms>")
    assert spec.waiting_points == ((2.0, 8.0), (17.0, 5.0))
    path = tmp_path / "rooms.json"
    save_map(spec, path)
    assert load_map(path).waiting_points == spec.waiting_points  # kept through a save
    world = build_world(spec, config=WAIT)
    poses = world.bodies.waiting
    assert len(poses) == 3
    for pose, (x, y) in zip(poses[1:], spec.waiting_points, strict=True):
        assert math.hypot(pose[0] - x, pose[1] - y) < world.geometry.cell_size
    _in_robot_space(world, poses[:, :2])
    assert spec.content_hash() == map_from_dict(TWO_ROOMS, "<x>").content_hash()


@pytest.mark.parametrize(
    ("points", "element", "phrase"),
    [
        ([[2.0, 8.0], [4.5, 5.0]], "waiting_points[1]", "is outside free space"),  # the pillar
        ([[2.0, 8.0], [30.0, 5.0]], "waiting_points[1]", "is outside free space"),
        ([[2.0]], "waiting_points[0]", "point"),
        ({"x": 1}, "waiting_points", "list"),
    ],
)
def test_a_bad_waiting_point_is_named_in_the_error(points, element, phrase):
    data = {**copy.deepcopy(TWO_ROOMS), "waiting_points": points}
    with pytest.raises(MapError, match=phrase) as info:
        map_from_dict(data, "rooms.json")
    assert info.value.element == element and info.value.source == "rooms.json"


@settings(max_examples=40, deadline=None)
@given(start=st.integers(0, 10**6), goal=st.integers(0, 10**6))
def test_the_way_to_a_point_stays_walkable_within_speed_and_arrives(
    two_rooms_geometry, start, goal
):
    geometry = two_rooms_geometry
    cells = geometry.centres
    a, b = cells[start % len(cells)], cells[goal % len(cells)]
    target = np.array([b[0], b[1], 1.0])
    way = route_poses(drive_routes(geometry), np.array([a[0], a[1], 0.0]), target, 0.5, 400)
    np.testing.assert_array_equal(way[0, :2], a)
    np.testing.assert_allclose(way[-1], target)
    steps = np.hypot(*np.diff(way[:, :2], axis=0).T)
    assert steps.max(initial=0.0) <= 0.5 + 1e-9
    for x, y in way[:, :2]:
        assert point_clearance(x, y, geometry.walls) >= CLEARANCE


def _sent(world, point: int, decisions: int) -> list[np.ndarray]:
    """Send the robot to ``point``, then keep course: its position at each decision."""
    where = [world.view(0).position]
    assert not world.decide([Action.move(point)])[0].invalid
    for _ in range(decisions):
        where.append(world.view(0).position)
        assert world.robots[0].mode == RobotMode.AVAILABLE
        world.decide([Action.keep()])
    return where


def test_a_robot_sent_to_a_point_drives_there_available_and_undeployed():
    world = build_world("II", config=WAIT.replace(inflow=0.0))
    world.reset(1)
    far = int(np.argmax(np.hypot(*(world.bodies.waiting[:, :2] - world.bodies.home[:2]).T)))
    where = np.array(_sent(world, far, 80))
    step = WAIT.drive_step * WAIT.steps_per_decision
    assert np.hypot(*np.diff(where, axis=0).T).max() <= step + 1e-9
    _in_robot_space(world, where)
    np.testing.assert_allclose(world.view(0).position, world.bodies.waiting[far, :2])
    assert world.view(0).heading == pytest.approx(world.bodies.waiting[far, 2])
    assert world.view(0).goal == far and world.robots[0].deployed_steps == 0
    while not world.done:
        world.decide([Action.keep()])
    driven = world.metrics()["distance_driven"]
    straight = math.dist(where[0], world.bodies.waiting[far, :2])
    moving = np.count_nonzero(np.hypot(*np.diff(where, axis=0).T) > 0)  # decisions it moved in
    assert straight - 1e-9 <= driven <= moving * step + 1e-9


def test_an_offer_on_the_way_starts_from_where_the_robot_has_got_to():
    world = build_world("II", config=WAIT.replace(inflow=0.2))
    world.reset(2)
    world.decide([Action.move(3)])
    while not world.view(0).candidates.any():
        world.decide([Action.keep()])
    view = world.view(0)
    target = int(view.pedestrians.ids[np.flatnonzero(view.candidates)[0]])
    assert not world.decide([Action.initiate(target)])[0].invalid
    robot = world.robots[0]
    np.testing.assert_allclose(robot.approach[0, :2], view.position)
    assert robot.way is None and robot.goal == -1  # it left the way for the visitor


def test_moves_are_refused_where_they_cannot_be_made():
    off = build_world("II", robot_motion="drive")
    off.reset(0)
    assert "waiting='points'" in off.decide([Action.move(0)])[0].reason
    world = build_world("II", config=WAIT.replace(inflow=0.2))
    world.reset(3)
    assert "not one of" in world.decide([Action.move(world.n_waits)])[0].reason
    while not world.view(0).candidates.any():
        world.decide([Action.keep()])
    view = world.view(0)
    world.decide([Action.initiate(int(view.pedestrians.ids[np.flatnonzero(view.candidates)[0]]))])
    assert world.robots[0].mode == RobotMode.SWITCHING
    assert "SWITCHING" in world.decide([Action.move(1)])[0].reason


def test_the_actions_and_the_mask_name_the_waiting_points():
    world = build_world("II", config=WAIT)
    world.reset(4)
    codec = ObservationCodec(world.geometry, world.config, world.n_slots, n_waits=world.n_waits)
    n, w = world.n_slots, world.n_waits
    assert codec.action_space.n == n + w + 2
    obs, mask = codec.encode_world(world)
    view = world.view(0)
    np.testing.assert_array_equal(mask, view.action_mask)
    np.testing.assert_array_equal(obs, codec.encode(view))
    assert mask[n + 1 : n + 1 + w].all() and not mask[-1]  # available: every point, no abort
    for k in range(w):
        assert codec.decode(n + 1 + k, view.slots) == Action.move(k)
        assert codec.action_of(Action.move(k), view) == n + 1 + k
    assert codec.decode(n + w + 1, view.slots) == Action.abort()
    with pytest.raises(ValueError, match="waiting point"):
        codec.action_of(Action.move(w), view)
    with pytest.raises(ValueError, match="waiting points"):
        ObservationCodec(world.geometry, world.config, world.n_slots).encode_world(world)


def test_the_waiting_rule_goes_where_most_of_the_crowd_is_seen():
    world = build_world("III", config=SEE_AND_WAIT.replace(inflow=0.1))
    rule = WaitingRule(world.geometry, world.config)
    world.reset(5)
    assert rule(world.view(0)) == Action.keep()  # at home, nobody seen from anywhere: stay
    moved = 0
    while not world.done:
        view = world.view(0)
        action = rule(view)
        if action.kind == "move":
            peds = view.pedestrians
            xy = np.ascontiguousarray(peds.position[peds.offerable])
            counts = crowd_in_sight(rule.walls, rule.sensor, view.waiting_points, xy)
            assert counts[action.target] == counts.max()
            assert view.goal < 0 or counts[view.goal] < counts.max()
            moved += 1
        world.decide([action])
    assert moved >= 1


def test_the_scripted_agents_wait_by_the_rule_and_see_more():
    """pi-Now with the waiting rule drives to points, sees visitors for more of their time
    than when it waits where its last service left it, and the episode is reproducible."""
    runs = {}
    for waiting in ("in_place", "points", "points"):
        world = build_world("II", config=SEE_AND_WAIT.replace(waiting=waiting, inflow=0.1))
        agent = baselines.make("now", world)
        runs.setdefault(waiting, []).append(baselines.run_episode(world, [agent], 6))
    assert runs["points"][0] == runs["points"][1]
    assert runs["points"][0]["share_in_sight"] > runs["in_place"][0]["share_in_sight"]
    keep = build_world("II", config=SEE_AND_WAIT)
    report = baselines.run_episode(keep, [baselines.make("keep", keep)], 6)
    assert report["distance_driven"] == 0.0  # the do-nothing reference never moves


def test_the_poses_are_the_same_for_one_map_and_sensor():
    world = build_world("I", config=WAIT)
    again = waiting_poses(world.spec, world.geometry, world.config)
    np.testing.assert_array_equal(again, world.bodies.waiting)
    wider = waiting_poses(world.spec, world.geometry, WAIT.replace(sensor_range=30.0))
    assert wider.shape == again.shape
