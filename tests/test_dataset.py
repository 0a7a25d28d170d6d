"""Datasets for offline RL: a policy's episodes written as a Minari dataset, loaded back, and
replaying to the returns they recorded."""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np
import pytest

minari = pytest.importorskip("minari")  # the rl extra

from harness.command import main as guideinit  # noqa: E402
from harness.dataset import dataset_id, env_id_for  # noqa: E402
from harness.sweep import load_records  # noqa: E402

ARGS = ["--domain", "II", "--episodes", "3", "--duration", "150", "--inflow", "0.1"]


@pytest.fixture(scope="module")
def root(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("datasets")
    assert guideinit(["dataset", "--policy", "vt", *ARGS, "--out", str(out), "--no-progress"]) == 0
    return out


@pytest.fixture
def dataset(root: Path, monkeypatch: pytest.MonkeyPatch):
    monkeypatch.setenv("MINARI_DATASETS_PATH", str(root))
    return minari.load_dataset("guideinit/DomainII-v1/vt-v0")


def test_names_follow_minaris_convention_with_the_env_version() -> None:
    assert dataset_id("GuideInit-DomainIII-v1", "vt") == "guideinit/DomainIII-v1/vt-v0"
    assert dataset_id("GuideInit-Custom-v0", "vt:horizon=1,k=20", 2).endswith(
        "/vt_horizon_1_k_20-v2"
    )
    assert env_id_for("III") == ("GuideInit-DomainIII-v1", {})
    assert env_id_for("my_map.json", "v0") == ("GuideInit-Custom-v0", {"domain": "my_map.json"})


def test_the_dataset_loads_with_every_episode_step_and_mask(dataset) -> None:
    assert dataset.spec.total_episodes == 3 and dataset.storage.metadata["algorithm_name"] == "vt"
    env = dataset.recover_environment()
    n = env.action_space.n
    for episode in dataset.iterate_episodes():
        steps = len(episode)
        assert episode.observations.shape == (steps + 1, env.observation_space.shape[0])
        masks = episode.infos["action_mask"]
        assert masks.shape == (steps + 1, n) and masks.dtype == np.int8
        assert masks[np.arange(steps), episode.actions].all()  # every action was allowed
        assert episode.terminations[-1] and not episode.terminations[:-1].any()
        assert not episode.infos["invalid_action"].any()
        np.testing.assert_allclose(
            episode.rewards, episode.infos["saved_time"][1:] + episode.infos["deployment_cost"][1:]
        )
    env.close()


def test_the_episodes_replay_to_their_returns_and_are_evaluates(dataset, tmp_path: Path) -> None:
    """Each recorded episode, its actions stepped again in the recovered env from the same
    episode seed, gives the same observations and rewards; its return is the saved time that
    evaluate.py reports for that seed (kappa 0)."""
    env = dataset.recover_environment()
    returns = {}
    for episode in dataset.iterate_episodes():
        seed = int(episode.id)  # episodes 0..N-1 are seeds 0..N-1
        obs, _ = env.reset(options={"episode_seed": seed})
        np.testing.assert_array_equal(obs, episode.observations[0])
        rewards = []
        for t, action in enumerate(episode.actions):
            obs, reward, *_ = env.step(int(action))
            np.testing.assert_array_equal(obs, episode.observations[t + 1])
            rewards.append(reward)
        np.testing.assert_array_equal(rewards, episode.rewards)
        returns[seed] = float(np.sum(rewards))
    env.close()
    out = tmp_path / "ev"
    argv = ["evaluate", "--policy", "vt", "--seeds", "3", "--no-plots", "--workers", "1"]
    assert guideinit([*argv, *ARGS[:2], *ARGS[4:], "--out", str(out)]) == 0
    saved = {r["seed"]: r["saved_time"] for r in load_records(out / "episodes.jsonl")}
    assert saved == pytest.approx(returns)
    assert json.loads((out / "config.json").read_text())["policies"] == ["vt"]


def test_an_existing_dataset_is_not_overwritten(root: Path, capsys) -> None:
    before = sorted(p.stat().st_mtime for p in root.rglob("*") if p.is_file())
    code = guideinit(["dataset", "--policy", "vt", *ARGS, "--out", str(root), "--no-progress"])
    assert code == 2 and "already exists" in capsys.readouterr().err
    assert sorted(p.stat().st_mtime for p in root.rglob("*") if p.is_file()) == before
    assert os.environ.get("MINARI_DATASETS_PATH") != str(root)  # set only while writing
    other = ["--name", "vt in place", "--dataset-version", "2", "--episodes", "1"]
    assert guideinit(["dataset", "--policy", "vt", *ARGS, *other, "--out", str(root)]) == 0
    assert (root / "guideinit" / "DomainII-v1" / "vt_in_place-v2").is_dir()
