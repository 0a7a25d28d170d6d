"""Model files as data (agents/model_file.py): crafted files never run code, bad files are named
with their fault, and the loader acts exactly as SB3's own on the project's models."""

from __future__ import annotations

import base64
import io
import json
import re
import shutil
import subprocess
import sys
import warnings
import zipfile
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

pytest.importorskip("sb3_contrib")  # the rl extra

import cloudpickle
import torch as th
from sb3_contrib import MaskablePPO
from scenarios import TINY_HYPERPARAMS, error_lines, training_files
from stable_baselines3 import PPO
from stable_baselines3.common.policies import ActorCriticPolicy
from stable_baselines3.common.save_util import load_from_zip_file

import baselines
import evaluate
from agents.model_file import (
    DESCRIPTION_ENTRY,
    PRETRAINED_DIR,
    WEIGHTS_ENTRY,
    describe,
    describe_trusted,
    load_model,
    read_description,
    run_config,
    write_description,
)
from agents.policy import SlotActorCriticPolicy
from agents.training import DescribedMaskablePPO, DescribedPPO, TrainSettings, train
from agents.wrappers import ChoicesOnly
from guide_env.build import build_world
from guide_env.config import Config
from harness import policies

ROOT = Path(__file__).resolve().parent.parent
SHIPPED_II = PRETRAINED_DIR / "domain_II.zip"
EVALUATE = ["--domain", "II", "--inflow", "0.05", "--seeds", "1", "--no-plots"]


class TouchOnLoad:
    """Unpickling this creates ``marker``: the stand-in for whatever code a crafted file runs."""

    def __init__(self, marker: Path) -> None:
        self.marker = marker

    def __reduce__(self) -> tuple:
        return (Path.touch, (self.marker,))


def _serialized(obj: object) -> dict[str, str]:
    """An entry of SB3's ``data`` JSON as SB3 writes an object it cannot express in JSON."""
    payload = base64.b64encode(cloudpickle.dumps(obj)).decode()
    return {":type:": str(type(obj)), ":serialized:": payload}


def _entries(path: Path) -> dict[str, bytes]:
    with zipfile.ZipFile(path) as archive:
        return {name: archive.read(name) for name in archive.namelist()}


def _write_zip(path: Path, entries: dict[str, bytes | str]) -> Path:
    with zipfile.ZipFile(path, "w") as archive:
        for name, content in entries.items():
            archive.writestr(name, content)
    return path


def _crafted(path: Path, marker: Path, described: bool) -> Path:
    """A model zip whose ``data`` runs code when unpickled, beside the shipped weights."""
    shipped = _entries(SHIPPED_II)
    entries: dict[str, bytes | str] = {
        "data": json.dumps({"policy_class": _serialized(TouchOnLoad(marker))}),
        WEIGHTS_ENTRY: shipped[WEIGHTS_ENTRY],
    }
    if described:
        entries[DESCRIPTION_ENTRY] = shipped[DESCRIPTION_ENTRY]
    return _write_zip(path, entries)


def _evaluate_cli(model: Path, out: Path) -> subprocess.CompletedProcess:
    argv = [sys.executable, "evaluate.py", "--policy", f"ppo:{model}", *EVALUATE, "--out", out]
    return subprocess.run(argv, capture_output=True, text=True, cwd=ROOT, timeout=300)


def test_a_pickle_payload_in_data_never_runs(tmp_path: Path) -> None:
    marker = tmp_path / "marker"
    model = _crafted(tmp_path / "crafted.zip", marker, described=False)
    proc = _evaluate_cli(model, tmp_path / "out")
    assert proc.returncode == 2, proc.stderr
    lines = error_lines(proc.stderr)
    assert len(lines) == 1, proc.stderr
    assert str(model) in lines[0] and "not a loadable PPO / MaskablePPO model" in lines[0]
    assert f"no {DESCRIPTION_ENTRY} entry" in lines[0]
    assert not marker.exists()
    # the payload is live: SB3's loader runs it
    load_from_zip_file(model, device="cpu")
    assert marker.exists()


def test_a_described_crafted_zip_runs_without_its_data_being_read(tmp_path: Path) -> None:
    marker = tmp_path / "marker"
    model = _crafted(tmp_path / "crafted.zip", marker, described=True)
    world = build_world("II", 1, duration=60.0, inflow=0.1)
    agent = policies.make(f"ppo:{model}", world)
    metrics = baselines.run_episode(world, [agent], seed=0)
    assert metrics["attempted_switches"] > 0
    assert not marker.exists()


def test_a_pickle_payload_in_the_weights_is_refused(tmp_path: Path) -> None:
    marker = tmp_path / "marker"
    buffer = io.BytesIO()
    th.save(TouchOnLoad(marker), buffer)
    shipped = _entries(SHIPPED_II)
    model = _write_zip(
        tmp_path / "crafted.zip",
        {WEIGHTS_ENTRY: buffer.getvalue(), DESCRIPTION_ENTRY: shipped[DESCRIPTION_ENTRY]},
    )
    with pytest.raises(ValueError, match=f"{WEIGHTS_ENTRY} is not plain tensor data") as caught:
        load_model(model)
    assert "\n" not in str(caught.value)
    assert not marker.exists()
    # the payload is live: a plain torch.load runs it
    th.load(io.BytesIO(buffer.getvalue()), weights_only=False)
    assert marker.exists()


def _shipped_with(**changes: bytes | str | None) -> dict[str, bytes | str]:
    """The shipped domain II model's entries, some replaced (None: left out)."""
    entries: dict[str, bytes | str] = dict(_entries(SHIPPED_II))
    for name, content in changes.items():
        entries.pop(name)
        if content is not None:
            entries[name] = content
    return entries


def _description(**changes: object) -> str:
    return json.dumps({**read_description(SHIPPED_II), **changes})


BAD_FILES = {
    "not a zip": (b"PK? not a zip", "not a zip file"),
    "no weights": (_shipped_with(**{WEIGHTS_ENTRY: None}), f"no {WEIGHTS_ENTRY} entry"),
    "no description": (
        _shipped_with(**{DESCRIPTION_ENTRY: None}),
        f"no {DESCRIPTION_ENTRY} entry .*python -m agents.model_file",
    ),
    "malformed description": (
        _shipped_with(**{DESCRIPTION_ENTRY: "{'policy_class': 1"}),
        f"{DESCRIPTION_ENTRY} is not valid JSON",
    ),
    "a class by name": (
        _shipped_with(**{DESCRIPTION_ENTRY: _description(policy_class="posix.system")}),
        "policy_class must be one of .*got 'posix.system'",
    ),
    "a string argument": (
        _shipped_with(**{DESCRIPTION_ENTRY: _description(policy_kwargs={"net_arch": "os"})}),
        "policy_kwargs must be an object of numbers",
    ),
    "other shapes": (
        _shipped_with(**{DESCRIPTION_ENTRY: _description(policy_kwargs={"hidden": 32})}),
        r"embed\.0\.weight has shape \(64, 26\), the network's is \(32, 26\)",
    ),
    "other sizes": (
        _shipped_with(**{DESCRIPTION_ENTRY: _description(observation_size=510)}),
        "cannot be built: observations of size 510 do not hold 24 slots",
    ),
}


@pytest.mark.parametrize("case", list(BAD_FILES))
def test_bad_model_files_exit_2_naming_the_file_and_the_fault(case, tmp_path, capsys) -> None:
    content, fault = BAD_FILES[case]
    model = tmp_path / "model.zip"
    if isinstance(content, bytes):
        model.write_bytes(content)
    else:
        _write_zip(model, content)
    code = evaluate.main(["--policy", f"ppo:{model}", *EVALUATE, "--out", str(tmp_path / "o")])
    assert code == 2
    lines = error_lines(capsys.readouterr().err)
    assert len(lines) == 1
    assert f"{model} is not a loadable PPO / MaskablePPO model: " in lines[0]
    assert re.search(fault, lines[0]), lines[0]
    assert not (tmp_path / "o" / "episodes.jsonl").exists()


def _same_policy(ours: ActorCriticPolicy, sb3: ActorCriticPolicy, obs: np.ndarray) -> None:
    """The same logits and values, bit for bit, on these observations."""
    batch = th.as_tensor(obs)
    assert type(ours) is type(sb3)
    with th.no_grad():
        logits = [p.get_distribution(batch).distribution.logits for p in (ours, sb3)]
        assert th.equal(*logits)
        assert th.equal(ours.predict_values(batch), sb3.predict_values(batch))


def _episode(env: gym.Env, model: MaskablePPO | PPO, seed: int) -> tuple[list, list, list]:
    """One episode driven by SB3's model: its observations, masks and actions."""
    obs, _ = env.reset(options={"episode_seed": seed})
    seen, masks, actions, done = [], [], [], False
    while not done:
        mask = env.action_masks()
        kwargs = {"action_masks": mask} if isinstance(model, MaskablePPO) else {}
        action, _ = model.predict(obs, deterministic=True, **kwargs)
        seen.append(obs)
        masks.append(mask)
        actions.append(int(action))
        obs, _, done, _, _ = env.step(action)
    return seen, masks, actions


def _acts_as_sb3(path: Path, env: gym.Env, algo: type, seeds: tuple[int, ...] = (0,)) -> int:
    """The new loader's policy acts as SB3's loader's on episodes SB3's model plays; returns
    the decisions compared."""
    ours = load_model(path).policy
    sb3 = algo.load(path, device="cpu")  # trusted: the project's own files
    n = 0
    for seed in seeds:
        seen, masks, actions = _episode(env, sb3, seed)
        for obs, mask, action in zip(seen, masks, actions, strict=True):
            kwargs = {"action_masks": mask} if algo is MaskablePPO else {}
            assert int(ours.predict(obs, deterministic=True, **kwargs)[0]) == action
        _same_policy(ours, sb3.policy, np.array(seen))
        n += len(seen)
    return n


@pytest.mark.parametrize("domain", ["I", "II", "III"])
def test_the_shipped_models_act_exactly_as_with_sb3s_loader(domain: str) -> None:
    path = PRETRAINED_DIR / f"domain_{domain}.zip"
    env = ChoicesOnly(gym.make(f"GuideInit-Domain{domain}-v1", inflow=0.1, duration=600.0))
    assert _acts_as_sb3(path, env, MaskablePPO, seeds=(0, 1)) > 20
    # the description is what describe_trusted derives from the file and its run's map hash
    data, _, _ = load_from_zip_file(path, device="cpu")
    spaces = (data["observation_space"], data["action_space"])
    expected = describe(
        data["policy_class"], data["policy_kwargs"], *spaces, run_config(path)["map_hash"]
    )
    assert read_description(path) == expected
    assert expected["map_hash"] == build_world(domain, 1).spec.content_hash()


def _crossing_env(files: dict[str, str]) -> gym.Env:
    """The run's map, in episodes long enough for a few dozen choices."""
    env = gym.make("GuideInit-Custom-v1", domain=files["map"], inflow=0.1, duration=600.0)
    return ChoicesOnly(env)


@pytest.fixture(scope="module")
def run(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, dict[str, str]]:
    """A 64-step MaskablePPO run of train.py's code: checkpoints, best and final model."""
    files = training_files(tmp_path_factory.mktemp("files"), TINY_HYPERPARAMS)
    out = tmp_path_factory.mktemp("run")
    world = Config(inflow=0.1, duration=120.0)
    settings = TrainSettings(
        domain=files["map"], timesteps=64, vec_env="dummy", hyperparams=files["hp"], world=world
    )
    train(settings, out, progress_bar=False)
    return out, files


def test_a_run_saves_models_that_act_exactly_as_with_sb3s_loader(run) -> None:
    out, files = run
    models = [out / "best_model.zip", out / "final_model.zip"]
    models += sorted((out / "checkpoints").glob("*.zip"))
    assert [p.name for p in models[2:]] == ["model_64_steps.zip"]
    map_hash = json.loads((out / "run_config.json").read_text())["map_hash"]
    env = _crossing_env(files)
    for path in models:
        description = read_description(path)
        assert description["map_hash"] == map_hash
        assert description["policy_kwargs"] == {"hidden": 16, "n_slots": 24, "n_robot": 5}
        assert _acts_as_sb3(path, env, MaskablePPO) > 10, path
        assert "map_hash" not in json.loads(_entries(path)["data"])  # not an SB3 setting


@pytest.mark.parametrize(
    ("algo", "policy", "loader"),
    [(DescribedPPO, SlotActorCriticPolicy, PPO), (DescribedMaskablePPO, "MlpPolicy", MaskablePPO)],
)
def test_ppo_and_mlp_models_save_and_load_exactly(run, algo, policy, loader, tmp_path) -> None:
    _, files = run
    env = _crossing_env(files)
    kwargs = {"policy_kwargs": {"n_slots": 24, "hidden": 8}} if policy != "MlpPolicy" else {}
    model = algo(policy, env, seed=3, device="cpu", n_steps=16, batch_size=16, **kwargs)
    model.save(tmp_path / "model")  # a bare name, as EvalCallback saves best_model
    assert read_description(tmp_path / "model.zip")["map_hash"] is None  # not set: unchecked
    assert _acts_as_sb3(tmp_path / "model.zip", env, loader) > 10


def test_describing_a_trusted_model_rewrites_only_its_description(tmp_path: Path) -> None:
    path = tmp_path / "domain_II.zip"
    shutil.copy(SHIPPED_II, path)
    shutil.copy(SHIPPED_II.with_suffix(".json"), path.with_suffix(".json"))
    before = _entries(path)
    write_description(path, {**read_description(path), "map_hash": "0" * 20})
    assert read_description(path)["map_hash"] == "0" * 20
    assert describe_trusted(path) == json.loads(before[DESCRIPTION_ENTRY])  # the sidecar's hash
    assert _entries(path) == before


def test_the_describe_command_runs_as_a_module() -> None:
    argv = [sys.executable, "-m", "agents.model_file", "--help"]
    done = subprocess.run(argv, capture_output=True, text=True, cwd=ROOT, timeout=120)
    assert done.returncode == 0, done.stderr
    assert "python -m agents.model_file" in done.stdout


def test_a_model_of_another_env_version_warns_and_runs(tmp_path: Path) -> None:
    """A model whose run configuration predates the robot-time field was trained on -v0 (the
    robot staying through each guidance): on a -v1 world it runs, with a warning that names the
    field; on a -v0 world it runs silently."""
    shipped = PRETRAINED_DIR / "domain_II.zip"
    model = tmp_path / "old.zip"
    shutil.copy(shipped, model)
    saved = json.loads(shipped.with_suffix(".json").read_text())
    saved["world_config"].pop("robot_occupancy", None)
    model.with_suffix(".json").write_text(json.dumps(saved))
    world = build_world("II", 1, duration=60.0)
    with pytest.warns(UserWarning, match=r"robot_occupancy='switch_and_guide' \(env version v0\)"):
        agent = policies.make(f"ppo:{model}", world)
    assert baselines.run_episode(world, [agent], seed=0)["invalid_actions"] == 0
    old = build_world("II", 1, robot_occupancy="switch_and_guide")
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        policies.make(f"ppo:{model}", old)


def test_the_shipped_model_is_picked_by_the_robots_body():
    """``ppo`` and ``ppo:III`` run the model trained with the world's robot: the lump-sum one,
    the one that drives (its observation holds the robot's position) or the one that also sees
    only what is in sight; a body no shipped model was trained with is refused, naming it."""
    lump = policies.make("ppo", build_world("III"))
    driving_world = build_world("III", robot_motion="drive")
    driving = policies.make("ppo", driving_world)
    assert lump.path.name == "domain_III.zip" and driving.path.name == "domain_III_drive.zip"
    assert policies.make("ppo:III", driving_world).path == driving.path
    assert driving.codec.size == _driving_world_size(driving_world)
    metrics = baselines.run_episode(driving_world, [driving], 0)
    assert metrics["guided"] > 0 and metrics["distance_driven"] > 0
    seeing_world = build_world("III", robot_motion="drive", sensing="line_of_sight")
    seeing = policies.make("ppo", seeing_world)
    assert seeing.path.name == "domain_III_see.zip"
    assert seeing.codec.slot_size == driving.codec.slot_size + 1  # the time out of sight
    assert baselines.run_episode(seeing_world, [seeing], 0)["guided"] > 0
    with pytest.raises(ValueError, match="robot_motion='drive'"):
        policies.make("ppo", build_world("I", robot_motion="drive"))


def _driving_world_size(world) -> int:
    """The observation size of a world whose robot drives: 7 robot features, then the slots."""
    return 7 + world.n_slots * (9 + 2 * world.geometry.n_destinations)
