"""A policy shared by a fleet: SB3's VecEnv over the robots of PettingZoo worlds, and
``train.py --robots N``."""

from __future__ import annotations

import itertools
import json
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("sb3_contrib")  # the rl extra

from sb3_contrib.common.maskable.utils import is_masking_supported
from scenarios import TINY_HYPERPARAMS, learn_briefly, training_files
from stable_baselines3.common.vec_env import VecMonitor

import baselines
import evaluate
from agents.fleet_vec_env import FleetVecEnv
from agents.model_file import PRETRAINED_DIR
from agents.training import TrainError, TrainSettings, load_hyperparams, train
from guide_env.build import build_world
from guide_env.config import Config
from guide_env.envs.parallel import GuidanceParallelEnv
from harness import policies
from harness.sweep import load_records

WORLD = {"duration": 200.0, "inflow": 0.1}
SCALE = 0.01


def _fleet(n_worlds: int, n_robots: int, **kw: object) -> FleetVecEnv:
    worlds = [
        GuidanceParallelEnv("II", n_robots=n_robots, choices_only=True, **{**WORLD, **kw})
        for _ in range(n_worlds)
    ]
    seeds = [itertools.count(100 * (w + 1)) for w in range(n_worlds)]
    return FleetVecEnv(worlds, seeds, reward_scale=SCALE)


def test_every_robot_of_every_world_is_one_environment_rewarded_for_its_own_services():
    env = VecMonitor(_fleet(2, 3))
    assert env.num_envs == 6 and is_masking_supported(env)
    obs = env.reset()
    assert obs.shape == (6, *env.observation_space.shape)
    assert [i["episode_seed"] for i in env.venv.reset_infos] == [100] * 3 + [200] * 3
    rng = np.random.default_rng(0)
    ended, steps, taken = {}, 0, []
    while len(ended) < 2:
        masks = env.env_method("action_masks")
        assert not any(m[-1] for m in masks)  # learned initiators never abort
        actions = np.array([rng.choice(np.flatnonzero(m)) for m in masks])
        if 0 not in ended:
            taken.append(actions[:3])  # world 0's robots
        obs, _, dones, infos = env.step(actions)
        steps += 1
        for w in range(2):
            rows = range(3 * w, 3 * w + 3)
            assert len({bool(dones[i]) for i in rows}) == 1  # a world's robots end together
            if dones[3 * w] and w not in ended:
                ended[w] = [infos[i] for i in rows]
    for infos in ended.values():
        per_robot = [info["episode"]["r"] for info in infos]
        net = infos[0]["metrics"]["net_value"]  # the team's report
        assert sum(per_robot) == pytest.approx(net * SCALE, abs=1e-3)
        assert all("terminal_observation" in info for info in infos)
    # world 0's robots, row by row, are the PettingZoo env's agents in the same episode
    alone = GuidanceParallelEnv("II", n_robots=3, choices_only=True, **WORLD)
    alone.reset(options={"episode_seed": 100})
    own = dict.fromkeys(alone.possible_agents, 0.0)
    for actions in taken:
        chosen = dict(zip(alone.possible_agents, map(int, actions), strict=True))
        _, rewards, _, _, _ = alone.step(chosen)
        for agent, r in rewards.items():
            own[agent] += r
    assert not alone.agents  # the episode ended where world 0's did
    expected = [own[a] * SCALE for a in alone.possible_agents]
    assert [i["episode"]["r"] for i in ended[0]] == pytest.approx(expected, abs=1e-3)
    assert steps < 134  # 200 s are 134 decisions: those without a choice were run through
    assert env.venv.reset_infos[0]["episode_seed"] == 101  # the world's next episode


def test_a_robot_without_a_choice_may_only_keep_course():
    env = _fleet(1, 2, inflow=0.2)
    env.reset()
    forced = 0
    world = env.worlds[0].world
    for _ in range(40):
        masks = env.action_masks()
        offered = masks[:, 1:].any(axis=1)
        assert offered.any()  # a step is handed over where some robot has a choice
        assert offered.tolist() == [world.has_choice(k) for k in range(2)]  # the others: none
        forced += int((~offered).sum())
        assert masks[:, 0].all()
        env.step_async(np.array([np.flatnonzero(m)[-1] for m in masks]))
        env.step_wait()
    assert forced > 0  # the busy robot was asked too, with keep course its only action


def test_bad_fleets_are_refused():
    world = GuidanceParallelEnv("II", n_robots=2, **WORLD)
    with pytest.raises(ValueError, match="choices_only=True"):
        FleetVecEnv([world], [itertools.count()])
    fast = GuidanceParallelEnv("II", n_robots=2, choices_only=True, **WORLD)
    with pytest.raises(ValueError, match="one seed stream per world"):
        FleetVecEnv([fast], [])
    with pytest.raises(ValueError, match="reward_scale"):
        FleetVecEnv([fast], [itertools.count()], reward_scale=0.0)
    other = GuidanceParallelEnv("II", n_robots=3, choices_only=True, **WORLD)
    with pytest.raises(ValueError, match="same robots"):
        FleetVecEnv([fast, other], [itertools.count(), itertools.count()])
    with pytest.raises(RuntimeError, match="step_async"):
        _fleet(1, 2).step_wait()


def test_maskable_ppo_learns_one_shared_policy_on_it():
    """One rollout of 16 steps in 4 robot environments, then an update of the one policy."""
    env = _fleet(2, 2)
    model = learn_briefly(env, timesteps=0)
    before = [p.detach().clone() for p in model.policy.parameters()]
    model.learn(64)
    assert model.num_timesteps == 64 and env.num_envs == 4
    assert any(not (p == b).all() for p, b in zip(model.policy.parameters(), before, strict=True))


@pytest.fixture(scope="module")
def files(tmp_path_factory: pytest.TempPathFactory) -> dict[str, str]:
    return training_files(tmp_path_factory.mktemp("fleet"), TINY_HYPERPARAMS)


def _settings(files: dict[str, str], **kw: object) -> TrainSettings:
    world = Config(inflow=0.1, duration=120.0)
    base = {"domain": files["map"], "hyperparams": files["hp"], "world": world, "robots": 2}
    return TrainSettings(**{**base, **kw})  # type: ignore[arg-type]


def test_a_fleet_run_trains_evaluates_and_is_evaluated_as_a_fleet(files, tmp_path: Path) -> None:
    out = tmp_path / "run"
    train(_settings(files, timesteps=128), out, progress_bar=False)
    saved = json.loads((out / "run_config.json").read_text())
    assert saved["settings"]["robots"] == 2
    with np.load(out / "evaluations.npz") as data:
        # every 64 timesteps: SB3 counts the 4 robots' (2 worlds x 2) steps
        assert data["timesteps"].tolist() == [0, 64, 128]
        assert data["results"].shape == (3, 4)  # 2 validation episodes x 2 robots
    refs = json.loads((out / "references.json").read_text())
    assert refs["keep"] == 0.0 and refs["now"] > 0  # per robot of a fleet of pi-Now agents
    argv = ["--policy", f"ppo:{out / 'best_model.zip'}", "--domain", files["map"]]
    argv += ["--robots", "2", "--inflow", "0.1", "--seeds", "2", "--duration", "120"]
    assert evaluate.main([*argv, "--out", str(tmp_path / "eval"), "--no-plots"]) == 0
    records = load_records(tmp_path / "eval" / "episodes.jsonl")
    assert [r["seed"] for r in records] == [0, 1]
    assert all(r["attempted_switches"] > 0 for r in records)  # both robots ran the model
    one = tmp_path / "one"
    train(_settings(files, timesteps=64, robots=1), one, progress_bar=False)
    assert "robots" not in json.loads((one / "run_config.json").read_text())["settings"]


def test_fleet_settings_are_checked(files, tmp_path: Path, capsys) -> None:
    import train as train_cli

    assert train_cli.main(["--robots", "9", "--out", str(tmp_path / "run")]) == 2
    assert "train.py: error: argument --robots: must be an integer in [1, 8], got 9" in (
        capsys.readouterr().err
    )
    assert not (tmp_path / "run").exists()  # refused before anything is written
    for robots in (0, 9, True):
        with pytest.raises(TrainError, match=r"--robots: must be an integer in \[1, 8\]"):
            load_hyperparams(_settings(files, robots=robots))
    with pytest.raises(TrainError, match="fleets train on one map"):
        load_hyperparams(_settings(files, domain="procedural:rooms"))
    with pytest.raises(TrainError, match="vec_env subproc does not apply"):
        load_hyperparams(_settings(files, vec_env="subproc"))


@pytest.mark.parametrize("domain", ["II", "III"])
def test_a_fleets_ppo_is_the_shipped_model_trained_with_a_fleet(domain: str) -> None:
    """``ppo`` and ``ppo:<domain>`` with several robots: the model trained so, on every robot;
    alone, the model trained alone. The fleet's model was trained with 2 and runs with any."""
    fleet_model = PRETRAINED_DIR / f"domain_{domain}_fleet.zip"
    assert json.loads(fleet_model.with_suffix(".json").read_text())["settings"]["robots"] == 2
    for n_robots in (2, 3):
        world = build_world(domain, n_robots, duration=200.0, inflow=0.1)
        for name in ("ppo", f"ppo:{domain}"):
            agents = [policies.make(name, world, robot=r) for r in range(n_robots)]
            assert {a.path for a in agents} == {fleet_model}
        metrics = baselines.run_episode(world, agents, seed=0)
        assert metrics["guided"] > 0
    alone = policies.make("ppo", build_world(domain, 1))
    assert alone.path == PRETRAINED_DIR / f"domain_{domain}.zip"
