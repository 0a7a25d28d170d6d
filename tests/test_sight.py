"""A robot that sees only what is in sight (``sensing="line_of_sight"``): range, field of view
and walls; visitors known from their first sighting, their belief held while out of sight."""

from __future__ import annotations

import base64
import math

import numpy as np
import pytest

import baselines
from guide_env.build import build_world
from guide_env.config import Config, ConfigError
from guide_env.crowd.kernels import in_map_rows
from guide_env.crowd.kernels import searching as searching_row
from guide_env.driving import drive_routes, pursue
from guide_env.geometry.tables import kernel_geometry
from guide_env.perception.sight import in_sight, sensor_params
from guide_env.perception.state import out_of_sight
from guide_env.viz.recording import EpisodeRecorder
from guide_env.viz.replay_page import replay_payload
from guide_env.world import Action

SIGHT = {"robot_motion": "drive", "sensing": "line_of_sight"}
WALLS = np.array([[5.0, -5.0, 5.0, 5.0]])  # one wall along x = 5


def test_the_fields_are_checked_and_off_by_default():
    assert Config().sensing == "global" and sensor_params(Config())[0] == 0.0
    with pytest.raises(ConfigError, match="needs a robot with a position"):
        Config(sensing="line_of_sight")
    cfg = Config(**SIGHT)
    assert cfg.sensor_range == 10.0 and cfg.sensor_fov == pytest.approx(math.radians(270))
    with pytest.raises(ConfigError, match="sensor_range"):
        Config(**SIGHT, sensor_range=0.0)


def test_a_sensor_sees_within_its_range_and_view_and_not_through_walls():
    sensor = sensor_params(Config(**SIGHT))
    assert in_sight(WALLS, sensor, 0.0, 0.0, 0.0, 4.0, 0.0)  # ahead, in range
    assert not in_sight(WALLS, sensor, 0.0, 0.0, 0.0, 6.0, 0.0)  # behind the wall
    assert in_sight(WALLS, sensor, 0.0, 0.0, math.pi, -9.9, 0.0)  # range 10 m
    assert not in_sight(WALLS, sensor, 0.0, 0.0, math.pi, -10.1, 0.0)
    # 270 degrees: a point straight behind the heading is outside the view
    assert not in_sight(WALLS, sensor, 0.0, 0.0, 0.0, -3.0, 0.0)
    assert in_sight(WALLS, sensor, 0.0, 0.0, 0.0, -3.0, 3.5)  # 130 degrees off: inside
    everyone = sensor_params(Config())
    assert in_sight(WALLS, everyone, 0.0, 0.0, 0.0, 60.0, 0.0)  # the paper's tracker


def _check_sight(world) -> tuple[int, int]:
    """At this decision: each pedestrian in the map was tracked now if and only if a robot sees
    it, and is in the view if and only if it was ever seen. Returns (out of sight but known,
    never seen) among those in the map."""
    s, p = world.crowd.state, world.perception.state
    step = world.crowd.step_index
    sensor, walls = world.bodies.sensor, world.geometry.walls
    pose = world.robots[0].poses(step, step + 1)[0]
    in_view = set(world.view(0).pedestrians.ids.tolist())
    hidden = never = 0
    for i in np.flatnonzero(in_map_rows(s.mode)):
        sees = in_sight(walls, sensor, pose[0], pose[1], pose[2], s.x[i], s.y[i])
        assert bool(p.present[i]) == sees
        assert (p.last_seen[i] == step) == sees if p.known[i] else not sees
        assert (i in in_view) == bool(p.known[i])
        hidden += bool(p.known[i] and not sees)
        never += not p.known[i]
    return hidden, never


def test_only_visitors_in_sight_are_tracked_and_only_those_once_seen_are_known():
    world = build_world("I", inflow=0.1, **SIGHT)
    world.reset(2)
    hidden = never = 0
    while not world.done:
        world.decide([Action.keep()])  # the robot stays at home
        h, n = _check_sight(world)
        hidden, never = hidden + h, never + n
    assert hidden > 0 and never > 0  # some walked out of sight, some were never seen


def test_the_belief_of_a_visitor_out_of_sight_is_predicted_without_observations():
    """Unseen through a whole decision, a visitor's belief moves as the prediction alone says
    (some searchers find their route, some who knew it arrive), and never rules the truth out."""
    world = build_world("III", inflow=0.1, **SIGHT)
    world.reset(1)
    params = world.perception.params
    assert 0 < params.find_hazard < params.arrive_hazard < 1
    predicted = 0
    before: dict[int, np.ndarray] = {}
    worst = 1.0
    while not world.done:
        world.decide([Action.keep()])
        s, p = world.crowd.state, world.perception.state
        for i, b in before.items():
            if p.known[i] and not p.present[i] and p.last_seen[i] < world.crowd.step_index - 3:
                expected = b[None, :].copy()
                for _ in range(3):
                    out_of_sight(expected, 0, params.find_hazard, params.arrive_hazard)
                np.testing.assert_allclose(p.belief[i], expected[0], rtol=1e-12)
                predicted += 1
        n_g = world.geometry.n_destinations
        for i in np.flatnonzero(world.present()):
            truth = s.dest[i] + (n_g if searching_row(s, i) else 0)
            worst = min(worst, p.belief[i, truth])
        before = {int(i): p.belief[i].copy() for i in np.flatnonzero(p.known)}
    assert predicted > 50 and worst > 1e-6


def test_the_view_says_how_long_each_was_out_of_sight():
    world = build_world("III", inflow=0.1, **SIGHT)
    world.reset(1)
    for _ in range(300):
        world.decide([Action.keep()])
    view, p = world.view(0), world.perception.state
    step = world.crowd.step_index
    expected = (step - p.last_seen[view.pedestrians.ids]) * world.config.dt
    np.testing.assert_array_equal(view.pedestrians.unseen, expected)
    assert (view.pedestrians.unseen > 0).any() and (view.pedestrians.unseen == 0).any()


def test_a_driving_robot_that_sees_still_reaches_its_visitors():
    world = build_world("II", inflow=0.1, **SIGHT)
    metrics = baselines.run_episode(world, [baselines.make("now", world)], 3)
    assert metrics["guided"] > 5 and metrics["distance_driven"] > 20
    everyone = build_world("II", inflow=0.1, robot_motion="drive")
    seeing_all = baselines.run_episode(everyone, [baselines.make("now", everyone)], 3)
    assert seeing_all["attempted_switches"] > metrics["attempted_switches"]  # knows fewer


def test_a_drive_aims_at_where_the_target_was_last_seen(two_rooms_geometry):
    """The target steps behind a wall: the robot drives to where it saw it last and waits there
    (the sensor never sees it again), where a robot that sees everyone follows it on."""
    geometry = two_rooms_geometry
    G, routes = kernel_geometry(geometry), drive_routes(geometry)
    walked = np.tile([[8.05, 8.05]], (40, 1))
    walked[5:] = [16.05, 8.05]  # in the east room, behind the wall from anywhere west of it
    out = np.empty((40, 3))
    start = np.array([3.05, 8.05, 0.0])
    sight = sensor_params(Config(**SIGHT))
    assert pursue(G, routes, start, walked, walked, sight, 0, 0.5, 0.1, out) == (-1, 39)
    assert out[-1, :2] == pytest.approx([8.05, 8.05])
    contact, _ = pursue(G, routes, start, walked, walked, sensor_params(Config()), 0, 0.5, 0.1, out)
    assert contact > 0 and out[contact, 0] > 12.0  # through the door after it


def test_a_replay_outlines_what_the_sensor_sees():
    world = build_world("II", inflow=0.1, duration=120.0, **SIGHT)
    recorder = EpisodeRecorder("now")
    baselines.run_episode(world, [baselines.make("now", world)], 1, recorder)
    rec = recorder.recordings[0]
    page = replay_payload(rec)
    outline = page["sight"]
    xy = np.frombuffer(base64.b64decode(outline["xy"]), "<u2").reshape(len(rec.steps), -1, 2)
    assert xy.shape[1] == outline["points"]
    metres = xy / page["scale"] + page["map"]["bounds"][:2]
    poses = np.stack(rec.poses)[:, 0]
    reach = np.hypot(*(metres - poses[:, None, :2]).transpose(2, 0, 1))
    assert (reach <= world.config.sensor_range + 0.05).all()  # within range, walls cut it
    assert (reach[:, 1:] < world.config.sensor_range - 1).any()
    lump = build_world("II", inflow=0.1, duration=120.0, robot_motion="drive")
    recorder = EpisodeRecorder("now")
    baselines.run_episode(lump, [baselines.make("now", lump)], 1, recorder)
    assert replay_payload(recorder.recordings[0])["sight"] is None


def test_a_visitor_not_yet_seen_cannot_be_offered_guidance():
    world = build_world("III", inflow=0.1, **SIGHT)
    world.reset(2)
    s, p = world.crowd.state, world.perception.state
    hidden = np.zeros(0, dtype=np.int64)
    while not hidden.size:  # the robot keeps course until someone is in the map unseen
        world.decide([Action.keep()])
        hidden = np.flatnonzero(in_map_rows(s.mode) & ~p.known)
    outcome = world.decide([Action.initiate(int(hidden[0]))])[0]
    assert outcome.invalid and outcome.reason.endswith("is not yet seen")
