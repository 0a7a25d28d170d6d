"""train.py and learned agents: training runs, resuming, seeds, hyperparameters, the agent."""

from __future__ import annotations

import json
import warnings
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

pytest.importorskip("sb3_contrib")  # the rl extra

from gymnasium.utils.env_checker import check_env as gym_check_env
from sb3_contrib import MaskablePPO
from scenarios import TINY_HYPERPARAMS, TWO_ROOMS, training_files

import baselines
import evaluate
from agents.model_file import PRETRAINED_DIR
from agents.run_folder import run_config, run_config_differences
from agents.seeds import (
    BENCHMARK_END,
    TRAINING_END,
    TRAINING_START,
    validation_seeds,
)
from agents.training import (
    EnvFactory,
    TrainError,
    TrainSettings,
    latest_checkpoint,
    load_hyperparams,
    train,
)
from agents.wrappers import ChoicesOnly
from guide_env.build import build_world
from guide_env.config import Config
from harness import policies
from harness.sweep import load_records, record_key, strip_wall

WORLD = {"duration": 120.0}


@pytest.fixture(scope="module")
def files(tmp_path_factory: pytest.TempPathFactory) -> dict[str, str]:
    return training_files(tmp_path_factory.mktemp("train"), TINY_HYPERPARAMS)


def _settings(files: dict[str, str], inflow: float = 0.1, **kw: object) -> TrainSettings:
    base = {
        "domain": files["map"],
        "hyperparams": files["hp"],
        "world": Config(inflow=inflow, **WORLD),
    }
    return TrainSettings(**{**base, **kw})  # type: ignore[arg-type]


@pytest.fixture(scope="module")
def trained(files: dict[str, str], tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A 128-step run with two SubprocVecEnv workers."""
    out = tmp_path_factory.mktemp("run")
    train(_settings(files, timesteps=128, vec_env="subproc"), out, progress_bar=False)
    return out


def test_a_run_writes_models_logs_and_its_configuration(trained: Path, files) -> None:
    for name in (
        "run_config.json",
        "best_model.zip",
        "final_model.zip",
        "evaluations.npz",
        "references.json",
        "learning_curve.png",
    ):
        assert (trained / name).is_file(), name
    assert any((trained / "tb").rglob("events.out.tfevents*"))
    assert latest_checkpoint(trained) == (trained / "checkpoints" / "model_128_steps.zip", 128)
    saved = json.loads((trained / "run_config.json").read_text())
    assert saved["settings"]["domain"] == files["map"]
    assert saved["hyperparameters"]["n_steps"] == 32
    assert saved["world_config"]["duration"] == 120.0 and saved["world_config"]["inflow"] == 0.1
    with np.load(trained / "evaluations.npz") as data:
        assert data["timesteps"].tolist() == [0, 64, 128]  # 0: the untrained policy
    assert MaskablePPO.load(trained / "final_model.zip", device="cpu").num_timesteps == 128


def test_the_loaded_agent_acts_exactly_as_the_model_on_the_environment(trained, files) -> None:
    """The agent sees only views; the model sees the env's observations and masks. Same
    episode, same decisions: the same metrics."""
    model = MaskablePPO.load(trained / "final_model.zip", device="cpu")
    env = ChoicesOnly(gym.make("GuideInit-Custom-v1", domain=files["map"], inflow=0.1, **WORLD))
    obs, _ = env.reset(options={"episode_seed": 5})
    done = False
    while not done:
        action, _ = model.predict(obs, action_masks=env.action_masks(), deterministic=True)
        obs, _, done, _, info = env.step(action)
    world = build_world(files["map"], 1, inflow=0.1, **WORLD)
    agent = policies.make(f"ppo:{trained / 'final_model.zip'}", world)
    metrics = baselines.run_episode(world, [agent], seed=5)
    assert metrics["attempted_switches"] > 0
    for name in ("saved_time", "guided", "attempted_switches", "undeployed_time"):
        assert metrics[name] == info["metrics"][name], name
    assert metrics["invalid_actions"] == 0


def test_resume_continues_the_step_count(files, tmp_path: Path) -> None:
    out = tmp_path / "run"
    train(_settings(files, timesteps=64, vec_env="dummy"), out, progress_bar=False)
    train(_settings(files, timesteps=128, vec_env="dummy"), out, progress_bar=False)
    assert MaskablePPO.load(out / "final_model.zip", device="cpu").num_timesteps == 128
    assert sorted(p.name for p in (out / "checkpoints").iterdir()) == [
        "model_128_steps.zip",
        "model_64_steps.zip",
    ]
    with np.load(out / "evaluations.npz") as data:
        assert data["timesteps"].tolist() == [0, 64, 128]  # the first leg's evaluations kept
    # a finished run started again trains no further
    train(_settings(files, timesteps=128, vec_env="dummy"), out, progress_bar=False)
    assert latest_checkpoint(out)[1] == 128


def test_resume_refuses_other_settings(trained: Path, files) -> None:
    with pytest.raises(TrainError, match="refusing to resume"):
        train(_settings(files, timesteps=256, inflow=0.2), trained, progress_bar=False)


def test_training_validation_and_benchmark_seeds_are_disjoint(files) -> None:
    settings = _settings(files)

    def episode_seeds(factory: EnvFactory, n: int) -> list[int]:
        env = factory()
        return [env.reset()[1]["episode_seed"] for _ in range(n)]

    train_seeds = [s for rank in (0, 1) for s in episode_seeds(EnvFactory(settings, 1.0, rank), 6)]
    resumed = episode_seeds(EnvFactory(settings, 1.0, rank=0, start_step=64), 6)
    held_out = episode_seeds(EnvFactory(settings, 1.0, validation=3), 7)
    assert all(TRAINING_START <= s < TRAINING_END for s in train_seeds + resumed)
    assert len(set(train_seeds + resumed)) == 18  # ranks and resumed legs draw fresh episodes
    assert held_out == [*validation_seeds(3), *validation_seeds(3), validation_seeds(3)[0]]
    assert not set(held_out) & set(train_seeds + resumed)
    assert min(held_out) >= BENCHMARK_END  # evaluate.py's seeds 0..N-1 are never seen


def test_the_choices_only_env_passes_the_gymnasium_checker(files) -> None:
    # (EpisodeSeeds deliberately ignores reset(seed=): it runs its own episode stream)
    env = gym.make("GuideInit-Custom-v1", domain=files["map"], inflow=0.1, **WORLD)
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", ".*is different from the unwrapped")
        gym_check_env(ChoicesOnly(env, reward_scale=0.01), skip_render_check=True)


@pytest.mark.parametrize("kappa", [0.0, 0.4])
def test_choices_only_is_the_bare_env_with_keep_at_forced_decisions(files, kappa) -> None:
    """Skipping forced decisions changes nothing but who presses 'keep': the bare env given
    the same actions at the choices, and keep elsewhere, shows the same observation at every
    choice, and the rewards between two choices add up (in order) to the step's reward."""

    def make() -> gym.Env:
        return gym.make(
            "GuideInit-Custom-v1", domain=files["map"], inflow=0.1, kappa=kappa, **WORLD
        )

    wrapped, bare = ChoicesOnly(make(), reward_scale=0.5), make()
    rng = np.random.default_rng(1)
    obs, _ = wrapped.reset(options={"episode_seed": 2})
    bare_obs, _ = bare.reset(options={"episode_seed": 2})
    choices, done = [], False
    while not done:
        mask = wrapped.action_masks()
        assert mask[1:-1].any() or wrapped.unwrapped.world.decision == 0 or not mask[-1]
        action = int(rng.choice(np.flatnonzero(mask)))
        choices.append((wrapped.unwrapped.world.decision, action, obs))
        obs, reward, done, _, info = wrapped.step(action)
        choices[-1] += (reward, info["skipped_decisions"])
    bare_done, k, total = False, -1, 0.0
    while not bare_done:
        decision = bare.unwrapped.world.decision
        if k + 1 < len(choices) and choices[k + 1][0] == decision:
            k += 1
            np.testing.assert_array_equal(bare_obs, choices[k][2])
            total, action = 0.0, choices[k][1]
        else:
            action = 0
        bare_obs, reward, bare_done, _, bare_info = bare.step(action)
        total += reward
        ends = bare_done or (k + 1 < len(choices) and choices[k + 1][0] == decision + 1)
        if k >= 0 and ends:
            assert total * 0.5 == choices[k][3]  # exactly: the same sum in the same order
            assert decision - choices[k][0] == choices[k][4]
    assert k == len(choices) - 1 and len(choices) < bare.unwrapped.world.n_decisions / 2
    assert info["metrics"] == bare_info["metrics"]


def test_hyperparameter_files_are_checked(files, tmp_path: Path) -> None:
    bad = tmp_path / "bad.yml"
    bad.write_text(TINY_HYPERPARAMS + "  n_stepz: 3\n")
    with pytest.raises(TrainError, match=r"bad\.yml.*unknown hyperparameter 'n_stepz'"):
        load_hyperparams(_settings(files, hyperparams=str(bad)))
    with pytest.raises(TrainError, match="cannot read hyperparameters"):
        load_hyperparams(_settings(files, hyperparams=str(tmp_path / "missing.yml")))
    with pytest.raises(TrainError, match="--algo"):
        load_hyperparams(_settings(files, algo="dqn"))
    with pytest.raises(TrainError, match="vec_env"):
        load_hyperparams(_settings(files, vec_env="threads"))
    with pytest.raises(TrainError, match="n_envs must be an integer >= 1"):
        load_hyperparams(_settings(files, n_envs=0))
    # the shipped files are valid for every built-in domain and both algorithms
    for algo in ("ppo", "maskable_ppo"):
        for domain in ("I", "II", "III"):
            assert load_hyperparams(TrainSettings(domain=domain, algo=algo))["n_envs"] >= 1


def test_train_cli_reports_bad_settings_with_exit_2(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    import train as train_cli

    assert train_cli.main(["--domain", "x.json", "--out", str(tmp_path)]) == 2
    assert "domain 'x.json' cannot be used" in capsys.readouterr().err
    with pytest.raises(TrainError, match=r"domain 'x\.json' cannot be used"):
        train(TrainSettings(domain="x.json"), tmp_path / "y", progress_bar=False)
    assert not (tmp_path / "y").exists()  # nothing written for a run that cannot start
    argv = ["--inflow", "0.1", "--inflow-max", "0.05", "--out", str(tmp_path / "z")]
    assert train_cli.main(argv) == 2
    err = capsys.readouterr().err
    assert "argument --inflow-max: config field 'inflow_max' (0.05) must be 0" in err


def test_the_saved_configuration_keeps_its_layout_and_reads_earlier_runs(trained: Path) -> None:
    saved = json.loads((trained / "run_config.json").read_text())
    assert saved["settings"]["inflow"] == 0.1 and saved["settings"]["config"] == WORLD
    # earlier runs listed a world field given at its default in the settings' config too
    earlier = json.loads(json.dumps(saved))
    earlier["settings"]["config"]["observation_model"] = "model"
    assert run_config_differences(earlier, saved) == []
    other = json.loads(json.dumps(saved))
    other["world_config"]["kappa"], other["settings"]["seed"] = 1.0, 7
    assert run_config_differences(other, saved) == ["settings.seed", "world_config.kappa"]


@pytest.mark.parametrize("domain", ["I", "II", "III", "II_fleet", "III_fleet"])
def test_the_shipped_runs_configuration_is_what_their_settings_give(domain: str) -> None:
    """A shipped model's run configuration: its run would resume with these settings."""
    saved = json.loads((PRETRAINED_DIR / f"domain_{domain}.json").read_text())
    args = {k: v for k, v in saved["settings"].items() if k not in ("inflow", "kappa", "config")}
    settings = TrainSettings(**args, world=Config(**saved["world_config"]))
    assert settings.saved() == saved["settings"]
    assert run_config_differences(saved, run_config(settings, load_hyperparams(settings))) == []


def test_evaluate_runs_a_trained_model_beside_scripted_agents(trained, files, tmp_path) -> None:
    model = trained / "best_model.zip"
    argv = [
        "--policy",
        "now",
        f"ppo:{model}",
        "--domain",
        files["map"],
        "--inflow",
        "0.1",
        "--seeds",
        "2",
        "--duration",
        "120",
        "--no-plots",
    ]
    assert evaluate.main([*argv, "--out", str(tmp_path / "ev"), "--workers", "1"]) == 0
    records = [json.loads(x) for x in (tmp_path / "ev" / "episodes.jsonl").read_text().splitlines()]
    assert sorted({r["policy"] for r in records}) == ["now", f"ppo:{model}"]
    config = json.loads((tmp_path / "ev" / "config.json").read_text())
    assert list(config["policy_files"]) == [str(model)]
    # two worker processes load the model each: the same records
    assert evaluate.main([*argv, "--out", str(tmp_path / "ev2w"), "--workers", "2"]) == 0
    again = load_records(tmp_path / "ev2w" / "episodes.jsonl")
    assert sorted(map(strip_wall, again), key=record_key) == sorted(
        map(strip_wall, records), key=record_key
    )
    missing = [
        "--policy",
        f"ppo:{tmp_path / 'none.zip'}",
        "--domain",
        files["map"],
        "--out",
        str(tmp_path / "ev2"),
    ]
    assert evaluate.main(missing) == 2


def test_a_model_refuses_a_map_it_was_not_trained_on(trained: Path, tmp_path: Path) -> None:
    model = f"ppo:{trained / 'best_model.zip'}"
    (tmp_path / "two_rooms.json").write_text(json.dumps(TWO_ROOMS))  # 3 destinations too
    with pytest.raises(ValueError, match="trained on another map"):
        policies.make(model, build_world(str(tmp_path / "two_rooms.json"), 1))
    world = build_world("II", 1, duration=30.0)  # 6 destinations: other observations
    with pytest.raises(ValueError, match="do not fit this map"):
        policies.make(model, world)
    with pytest.raises(ValueError, match="no shipped model was trained on this map"):
        policies.make("ppo", build_world(str(tmp_path / "two_rooms.json"), 1))


@pytest.mark.parametrize("domain", ["I", "II", "III"])
def test_the_shipped_models_load_by_domain_and_run(domain: str) -> None:
    path = PRETRAINED_DIR / f"domain_{domain}.zip"
    assert path.stat().st_size < 5_000_000
    world = build_world(domain, 1, duration=60.0, inflow=0.1)
    for name in (f"ppo:{domain}", "ppo"):  # plain ppo: the shipped model for this map
        agent = policies.make(name, world)
        assert agent.path == path
    metrics = baselines.run_episode(world, [agent], seed=0)
    assert metrics["attempted_switches"] > 0 and metrics["invalid_actions"] == 0


def test_a_run_shorter_than_the_evaluation_period_is_still_evaluated(files, tmp_path) -> None:
    hp = tmp_path / "rare.yml"
    hp.write_text(TINY_HYPERPARAMS.replace("eval_freq: 64", "eval_freq: 100000"))
    out = tmp_path / "run"
    best = train(_settings(files, timesteps=64, hyperparams=str(hp)), out, progress_bar=False)
    with np.load(out / "evaluations.npz") as data:
        assert data["timesteps"].tolist() == [0, 64]  # untrained, then at the end
    assert best.is_file() and (out / "learning_curve.png").is_file()


def test_plain_ppo_trains_and_runs_as_an_agent(files, tmp_path: Path) -> None:
    """PPO without masks: invalid picks are no-ops the world reports, never errors."""
    settings = _settings(files, algo="ppo", timesteps=64, vec_env="dummy")
    best = train(settings, tmp_path / "run", progress_bar=False)
    world = build_world(files["map"], 1, inflow=0.1, **WORLD)
    agent = policies.make(f"ppo:{best}", world)
    assert not agent.masked
    metrics = baselines.run_episode(world, [agent], seed=1)
    assert metrics["attempted_switches"] > 0


def test_an_interrupted_run_keeps_its_progress_and_resumes(files, tmp_path, monkeypatch) -> None:
    import agents.training as training

    class Interrupting(training.CheckpointCallback):
        def _on_step(self) -> bool:
            if self.num_timesteps >= 96:  # Ctrl-C between two checkpoints (64 and 128)
                raise KeyboardInterrupt
            return super()._on_step()

    monkeypatch.setattr(training, "CheckpointCallback", Interrupting)
    out = tmp_path / "run"
    with pytest.raises(KeyboardInterrupt):
        train(_settings(files, timesteps=256, vec_env="dummy"), out, progress_bar=False)
    assert latest_checkpoint(out) == (out / "checkpoints" / "model_96_steps.zip", 96)
    monkeypatch.undo()
    train(_settings(files, timesteps=256, vec_env="dummy"), out, progress_bar=False)
    assert MaskablePPO.load(out / "final_model.zip", device="cpu").num_timesteps >= 256


def test_a_model_trained_on_a_pool_runs_on_held_out_maps_and_a_builtin_domain(files, tmp_path):
    """A family trains on a pool of generated maps (episodes drawn across them, the warm start's
    and the references' in the maps the environment gives those episodes); the model has no
    map hash, so it runs on a map of another pool and on a built-in domain of up to the pool's
    most destinations."""
    hp = tmp_path / "warm.yml"
    hp.write_text(TINY_HYPERPARAMS + "  warm_start_episodes: 4\n  warm_start_epochs: 1\n")
    settings = TrainSettings(
        domain="procedural:corridors",
        hyperparams=str(hp),
        timesteps=64,
        pool=3,
        world=Config(inflow=0.1, **WORLD),
    )
    out = tmp_path / "run"
    best = train(settings, out, progress_bar=False)
    saved = json.loads((out / "run_config.json").read_text())
    assert saved["env_id"] == "GuideInit-Procedural-v1" and saved["map_hash"] is None
    assert saved["hyperparameters"]["vec_env"] == "native"  # each world draws its own maps
    assert (saved["settings"]["pool"], saved["settings"]["pool_seed"]) == (3, 1)
    for domain in ("procedural:corridors:5", "II"):  # pool 0's sixth map, and a built-in one
        world = build_world(domain, 1, inflow=0.1, **WORLD)
        agent = policies.make(f"ppo:{best}", world)
        assert agent.codec.n_destinations == 8 > world.geometry.n_destinations - 1
        metrics = baselines.run_episode(world, [agent], seed=3)
        assert metrics["invalid_actions"] == 0
    with pytest.raises(TrainError, match="--pool and --pool-seed are for a family"):
        load_hyperparams(TrainSettings(domain="II", pool=7))
    with pytest.raises(TrainError, match="--pool must be an integer >= 1"):
        load_hyperparams(TrainSettings(domain="procedural:open", pool=0))


@pytest.mark.parametrize(("kind", "domain"), [("rooms", "I"), ("corridors", "II"), ("open", "III")])
def test_the_shipped_pool_models_run_on_the_builtin_domain_of_their_kind(kind, domain) -> None:
    path = PRETRAINED_DIR / f"procedural_{kind}.zip"
    assert path.stat().st_size < 5_000_000
    saved = json.loads(path.with_suffix(".json").read_text())
    assert saved["map_hash"] is None and saved["settings"]["domain"] == f"procedural:{kind}"
    world = build_world(domain, 1, duration=60.0, inflow=0.1)
    agent = policies.make(f"ppo:procedural:{kind}", world)
    assert agent.path == path and agent.codec.n_destinations == 8
    metrics = baselines.run_episode(world, [agent], seed=0)
    assert metrics["attempted_switches"] > 0 and metrics["invalid_actions"] == 0
