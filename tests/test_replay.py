"""Episode recordings and their replay pages: what is recorded is what happened, the page's data
decodes to the recording, watching changes nothing, and the command lines write the pages."""

from __future__ import annotations

import base64
import json
import re
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

import baselines
import evaluate
from guide_env.build import build_world
from guide_env.config import Config
from guide_env.crowd.kernels import STAND
from guide_env.driving import home_position
from guide_env.viz.recording import GUIDED, KNOWS_ROUTE, SEARCHING, EpisodeRecorder
from guide_env.viz.replay_page import replay_html, replay_payload, write_replay
from harness import policies
from harness.replay import main as replay_main
from harness.replay import record_key, replay_name
from harness.sweep import EpisodeKey, SweepConfig, run_episode_key


def page_data(html: str) -> dict:
    """The episode data inlined in a replay page."""
    match = re.search(r"const D = (\{.*?\});\n", html, re.S)
    assert match, "the page holds no episode data"
    return json.loads(match.group(1))


def decoded(data: dict, key: str, dtype: str) -> np.ndarray:
    return np.frombuffer(base64.b64decode(data[key]), dtype=dtype)


@pytest.fixture(scope="module")
def recorded():
    """A pi-Now episode on domain II at 0.1/s (300 s), its recording, and the truth watched
    beside it: per decision the present ids, their true modes and the served flags."""
    world = build_world("II", 1, inflow=0.1, duration=300.0)
    truth = []

    def watch(w, actions, outcomes):
        ids = np.flatnonzero(w.present())
        truth.append((ids, w.crowd.state.mode[ids].copy(), w.served[ids].copy()))

    recorder = EpisodeRecorder("now")
    world.watchers.append(watch)
    metrics = baselines.run_episode(world, [policies.make("now", world)], 4, recorder)
    world.watchers.remove(watch)
    return world, recorder.recordings[0], truth, metrics


def test_recording_holds_every_decision_and_who_was_there(recorded):
    world, rec, truth, _ = recorded
    assert len(rec.steps) == world.n_decisions + 1  # the start, then every decision
    assert rec.counts[0] == 0 and rec.steps[0] == 0
    gaps = np.diff(rec.steps)  # the last frame follows the services carried through at the end
    assert np.all(gaps[:-1] == world.config.steps_per_decision)
    assert gaps[-1] >= world.config.steps_per_decision
    ids = np.split(rec.frame_rows("ids"), rec.offsets[1:-1])
    modes = np.split(rec.frame_rows("mode"), rec.offsets[1:-1])
    for k, (want_ids, true_mode, served) in enumerate(truth, start=1):
        np.testing.assert_array_equal(ids[k], want_ids)
        guided = (true_mode == STAND) | served
        assert np.all((modes[k] == GUIDED) == guided)
        assert set(np.unique(modes[k][~guided])) <= {SEARCHING, KNOWS_ROUTE}
    assert sum(rec.counts) > 100


def test_recorded_events_and_totals_agree_with_the_report(recorded):
    _, rec, _, metrics = recorded
    kinds = [e["kind"] for e in rec.events]
    assert kinds.count("initiate") == metrics["attempted_switches"] > 0
    assert kinds.count("completed") == metrics["guided"] > 0
    assert kinds.count("failed") == metrics["failed_switches"]
    saved, undeployed, guided = rec.totals[-1]
    assert saved == pytest.approx(metrics["saved_time"])
    assert undeployed == pytest.approx(metrics["undeployed_time"])
    assert guided == metrics["guided"]
    completed = sum(e["saved"] for e in rec.events if e["kind"] == "completed")
    assert completed == pytest.approx(metrics["saved_time"], abs=0.01 * len(rec.events))
    assert [e["t"] for e in rec.events] == sorted(e["t"] for e in rec.events)
    starts = {round(step * rec.world.config.dt, 3) for step in rec.steps[:-1]}  # decision starts
    actions = [e for e in rec.events if e["kind"] in ("initiate", "abort", "invalid")]
    assert all(e["t"] in starts for e in actions)


def test_declined_offers_are_recorded_and_drawn(tmp_path: Path):
    world = build_world("II", 1, inflow=0.1, duration=300.0, acceptance=0.5)
    recorder = EpisodeRecorder("now")
    metrics = baselines.run_episode(world, [policies.make("now", world)], 4, recorder)
    rec = recorder.recordings[0]
    kinds = [e["kind"] for e in rec.events]
    assert kinds.count("refused") == metrics["refused_offers"] > 0
    assert kinds.count("completed") == metrics["guided"] > 0
    assert rec.totals[-1][0] == pytest.approx(metrics["saved_time"])
    stops = [e["saved"] for e in rec.events if e["kind"] == "refused"]
    assert stops == [-world.config.refusal_stop] * len(stops)
    page = page_data(replay_html(rec))
    assert "refused" in page["event_kinds"]


def test_a_driving_robots_positions_are_recorded_and_in_the_page():
    world = build_world("II", 1, inflow=0.1, duration=300.0, robot_motion="drive")
    recorder = EpisodeRecorder("now")
    baselines.run_episode(world, [policies.make("now", world)], 4, recorder)
    rec = recorder.recordings[0]
    xy = np.stack(rec.poses)[:, :, :2]  # (frames, robots, 2)
    assert xy.shape == (len(rec.steps), 1, 2) and np.isfinite(xy).all()
    np.testing.assert_array_equal(xy[0, 0], home_position(world.geometry, world.spec.robot_home))
    moved = np.hypot(*np.diff(xy[:, 0], axis=0).T)
    frame_time = np.diff(rec.steps) * world.config.dt  # the last one holds the drain
    assert (moved <= world.config.robot_speed * frame_time + 1e-9).all() and moved.sum() > 10
    page = page_data(replay_html(rec))
    scale, (x0, y0) = page["scale"], page["map"]["bounds"][:2]
    decoded = np.frombuffer(base64.b64decode(page["robot_xy"]), "<u2").reshape(-1, 2)
    np.testing.assert_allclose(decoded / scale + [x0, y0], xy[:, 0], atol=1.0 / scale)
    lump = build_world("II", 1, inflow=0.1, duration=300.0)
    recorder = EpisodeRecorder("now")
    baselines.run_episode(lump, [policies.make("now", lump)], 4, recorder)
    assert page_data(replay_html(recorder.recordings[0]))["robot_xy"] is None


def test_the_page_marks_the_waiting_points_where_the_robot_may_be_sent():
    options = {"robot_motion": "drive", "sensing": "line_of_sight", "waiting": "points"}
    world = build_world("II", 1, inflow=0.1, duration=300.0, **options)
    recorder = EpisodeRecorder("now")
    baselines.run_episode(world, [policies.make("now", world)], 4, recorder)
    page = page_data(replay_html(recorder.recordings[0]))
    np.testing.assert_allclose(page["map"]["waiting"], world.bodies.waiting[:, :2], atol=1e-3)
    assert len(page["map"]["waiting"]) == world.n_waits == 5
    lump = build_world("II", 1, duration=60.0)
    recorder = EpisodeRecorder("now")
    baselines.run_episode(lump, [policies.make("now", lump)], 4, recorder)
    assert page_data(replay_html(recorder.recordings[0]))["map"]["waiting"] == []


def test_an_action_at_the_last_decision_is_stamped_at_its_start():
    """The last frame follows the services carried through after the end; an action taken at
    the last decision still happened at that decision's start."""
    world = build_world("I", 1, inflow=0.3, duration=60.0)
    recorder = EpisodeRecorder()
    baselines.run_episode(world, [policies.make("now", world)], 0, recorder)
    rec = recorder.recordings[0]
    last_start = rec.steps[-2] * world.config.dt
    assert rec.steps[-1] - rec.steps[-2] > world.config.steps_per_decision  # a drain ran
    initiated = [e["t"] for e in rec.events if e["kind"] == "initiate"]
    assert initiated and max(initiated) == pytest.approx(last_start)


def test_twins_of_a_robot_that_keeps_course_are_the_pedestrians_themselves():
    world = build_world("I", 1, inflow=0.1, duration=300.0)
    recorder = EpisodeRecorder()
    baselines.run_episode(world, [policies.make("keep", world)], 0, recorder)
    rec = recorder.recordings[0]
    twins, _ = rec.twins()
    tracks = rec.tracks()
    np.testing.assert_array_equal(np.isfinite(twins), np.isfinite(tracks))  # the same frames
    np.testing.assert_array_equal(twins, tracks)
    assert np.isfinite(tracks).sum() > 500


def test_one_recorder_on_two_worlds_keeps_each_episode_whole():
    a = gym.make("GuideInit-DomainI-v1", inflow=0.2, duration=60.0)
    b = gym.make("GuideInit-DomainI-v1", inflow=0.2, duration=60.0)
    recorder = EpisodeRecorder().attach(a).attach(b)
    recorder.attach(a)  # twice: each decision is still recorded once
    a.reset(options={"episode_seed": 1})
    b.reset(options={"episode_seed": 2})
    done = False
    while not done:
        done = a.step(0)[2]
        b.step(0)
    assert [r.seed for r in recorder.recordings] == [1, 2]
    n = a.unwrapped.world.n_decisions + 1
    assert [len(r.steps) for r in recorder.recordings] == [n, n]
    recorder.detach(a)
    recorder.detach(b)
    assert a.unwrapped.world.watchers == [] and b.unwrapped.world.watchers == []
    with pytest.raises(TypeError, match="GuidanceWorld"):
        recorder.attach(object())


def test_twins_walk_as_long_as_their_unguided_travel_time(recorded):
    world, rec, _, _ = recorded
    twins, entry = rec.twins()
    twin_time = rec.parts["twin_time"]
    steps = np.asarray(rec.steps)
    for i in range(len(entry)):
        seen = np.flatnonzero(np.isfinite(twins[i, :, 0]))
        if seen.size == 0 or seen[-1] == len(steps) - 1:
            continue  # entered after the last frame, or still walking at the end
        walked, gone = (steps[seen[-1] : seen[-1] + 2] - entry[i]) * world.config.dt
        assert walked < twin_time[i] <= gone + 1e-9  # seen last on the frame before it left
        assert np.all(np.diff(seen) == 1)  # in the map on consecutive frames


def test_page_data_decodes_to_the_recording(recorded):
    world, rec, _, _ = recorded
    data = page_data(replay_html(rec))
    np.testing.assert_array_equal(decoded(data, "offsets", "<i4"), rec.offsets)
    np.testing.assert_array_equal(decoded(data, "ids", "<u4"), rec.frame_rows("ids"))
    xy = decoded(data, "xy", "<u2").reshape(-1, 2) / data["scale"] + world.spec.bounds[:2]
    assert np.abs(xy - rec.frame_rows("xy")).max() <= 0.5 / data["scale"] + 1e-9
    pu = decoded(data, "p_uncertain", "u1")
    assert np.abs(pu / 254 - rec.frame_rows("p_uncertain")).max() <= 0.5 / 254
    pd = decoded(data, "p_destination", "u1").reshape(-1, world.geometry.n_destinations)
    assert np.all(np.abs(pd.sum(axis=1) / 254 - 1) < 0.02)
    assert data["n_frames"] == len(rec.steps) and data["events"] == rec.events
    assert len(data["map"]["destinations"]) == world.geometry.n_destinations


def test_watching_changes_no_episode_and_records_choices_only_steps():
    """A recorder on the Gymnasium env (choices-only: a step runs many decisions) records every
    decision, and the episode is the one an unwatched env runs."""
    watched = gym.make("GuideInit-DomainI-v1", inflow=0.1, duration=200.0, choices_only=True)
    plain = gym.make("GuideInit-DomainI-v1", inflow=0.1, duration=200.0, choices_only=True)
    recorder = EpisodeRecorder().attach(watched)
    rng = np.random.default_rng(0)
    for env in (watched, plain):
        env.reset(seed=3)
    done, steps = False, 0
    while not done:
        mask = watched.unwrapped.action_masks()
        action = int(rng.choice(np.flatnonzero(mask)))
        a = watched.step(action)
        b = plain.step(action)
        np.testing.assert_array_equal(a[0], b[0])
        assert a[1:4] == b[1:4]
        done, steps = a[2], steps + 1
    world = watched.unwrapped.world
    assert len(recorder.recordings) == 1 and steps < world.n_decisions
    assert len(recorder.recordings[0].steps) == world.n_decisions + 1
    watched.reset(seed=4)
    watched.step(0)
    assert len(recorder.recordings) == 2  # a new episode, a new recording


def test_replay_of_a_long_busy_episode_is_under_5_mb(tmp_path: Path):
    world = build_world("II", 1, inflow=0.1, duration=1000.0)
    recorder = EpisodeRecorder("keep")  # nobody guided: the longest walks, the most rows
    baselines.run_episode(world, [policies.make("keep", world)], 0, recorder)
    rec = recorder.recordings[0]
    path = write_replay(rec, tmp_path / "long.html")
    assert sum(rec.counts) > 5_000 and len(rec.parts["served"]) > 90
    assert path.stat().st_size < 5e6
    assert replay_payload(rec)["n_frames"] == world.n_decisions + 1


def test_replay_command_runs_the_evaluated_episode(tmp_path: Path, capsys):
    out = tmp_path / "ep.html"
    assert (
        replay_main(
            [
                "--policy",
                "vt",
                "--domain",
                "domain_i",  # any spelling: the episode of "I"
                "--inflow",
                "0.1",
                "--seed",
                "2",
                "--duration",
                "200",
                "--out",
                str(out),
            ]
        )
        == 0
    )
    assert "open it in a browser" in capsys.readouterr().out
    data = page_data(out.read_text())
    config = SweepConfig(
        policies=("vt",), domains=("I",), inflows=(0.1,), seeds=3, world=Config(duration=200.0)
    )
    key = EpisodeKey("vt", "I", 0.1, 2)
    record = run_episode_key(key, config)
    _, metrics = record_key(key, config)
    assert metrics["saved_time"] == record["saved_time"]
    assert decoded(data, "saved", "<f4")[-1] == pytest.approx(record["saved_time"], abs=1e-3)
    assert data["title"].startswith("vt, ") and data["seed"] == 2


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["--policy", "nope"], "unknown agent 'nope'"),
        (["--domain", "IV"], "'IV' is neither a built-in domain"),
        (["--domain", "procedural:castle"], "unknown building kind 'castle'"),
        (["--inflow", "-1"], "argument --inflow"),
        (["--seed", "-3"], "argument --seed"),
    ],
)
def test_replay_command_refuses_bad_arguments(argv, message, tmp_path: Path, capsys):
    out = tmp_path / "x.html"
    assert replay_main([*argv, "--out", str(out)]) == 2
    assert message in capsys.readouterr().err
    assert not out.exists()


def test_replay_command_refuses_a_folder_as_out(tmp_path: Path, capsys):
    assert replay_main(["--out", str(tmp_path)]) == 2
    assert "is a folder" in capsys.readouterr().err


def test_evaluate_writes_replays_of_the_first_seeds(tmp_path: Path, capsys):
    out = tmp_path / "run"
    argv = [
        "--policy",
        "now",
        "keep",
        "--domain",
        "I",
        "--inflow",
        "0.1",
        "--seeds",
        "2",
        "--duration",
        "150",
        "--no-plots",
        "--workers",
        "1",
    ]
    assert evaluate.main([*argv, "--replay", "1", "--out", str(out)]) == 0
    names = sorted(p.name for p in (out / "replays").iterdir())
    assert names == [replay_name(EpisodeKey(p, "I", 0.1, 0)) for p in ("keep", "now")]
    records = {
        json.loads(line)["policy"]: json.loads(line)
        for line in (out / "episodes.jsonl").read_text().splitlines()
        if json.loads(line)["seed"] == 0
    }
    data = page_data((out / "replays" / replay_name(EpisodeKey("now", "I", 0.1, 0))).read_text())
    saved = decoded(data, "saved", "<f4")[-1]
    assert saved == pytest.approx(records["now"]["saved_time"], abs=1e-3)
    assert evaluate.main([*argv, "--replay", "3", "--out", str(tmp_path / "b")]) == 2
    assert "argument --replay" in capsys.readouterr().err


def test_a_recorder_follows_the_procedural_env_to_every_map():
    env = gym.make(
        "GuideInit-Procedural-v1", kind="corridors", pool=3, seed=0, duration=30.0, inflow=0.3
    )
    recorder = EpisodeRecorder().attach(env)
    names = set()
    for k in range(3):
        env.reset(options={"map": k, "episode_seed": k})
        done = False
        while not done:
            done = env.step(0)[2]
        names.add(env.unwrapped.world.spec.name)
    assert len(recorder.recordings) == 3 and len(names) == 3
    assert {r.world.spec.name for r in recorder.recordings} == names
    assert all(len(r.steps) == r.world.n_decisions + 1 for r in recorder.recordings)


def test_recording_two_robots_of_the_parallel_env():
    import guide_env

    env = guide_env.parallel_env(domain="I", n_robots=2, inflow=0.2, duration=200.0)
    recorder = EpisodeRecorder().attach(env)
    _, infos = env.reset(seed=1)
    rng = np.random.default_rng(1)
    while env.agents:
        actions = {a: int(rng.choice(np.flatnonzero(infos[a]["action_mask"]))) for a in env.agents}
        _, _, _, _, infos = env.step(actions)
    rec = recorder.recordings[0]
    data = page_data(replay_html(rec))
    modes = decoded(data, "robot_mode", "u1").reshape(-1, 2)
    assert data["n_robots"] == 2 and modes.shape[0] == len(rec.steps)
    assert {e["robot"] for e in rec.events if e["kind"] == "initiate"} == {0, 1}
    metrics = env.world.metrics()
    assert rec.totals[-1][0] == pytest.approx(metrics["saved_time"])
