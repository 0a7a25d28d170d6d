"""A real learning test: starting as a robot that never offers guidance, a short MaskablePPO
run learns from its own experience that guiding lost visitors pays, and beats keep-course."""

from __future__ import annotations

import json
import warnings
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("sb3_contrib")  # the rl extra

from scenarios import LOBBY

import baselines
from agents.policy import MaskableSlotActorCriticPolicy
from agents.training import DescribedMaskablePPO, EnvFactory, TrainSettings, train
from guide_env.build import build_world
from guide_env.config import Config
from harness import policies

HYPERPARAMS = """\
default:
  n_envs: 4
  vec_env: dummy
  policy: SlotPolicy
  # keep_bias 1: the untrained policy's most likely action is always to keep course
  policy_kwargs: {hidden: 32, keep_bias: 1.0}
  learning_rate: 1.0e-3
  n_steps: 128
  batch_size: 128
  n_epochs: 5
  gamma: 0.95
  ent_coef: 0.01
  reward_scale: 0.01
  eval_freq: 100000
  n_eval_episodes: 5
  checkpoint_freq: 100000
"""
WORLD = {"duration": 300.0, "inflow": 0.05, "kappa": 0.5}
SEEDS = range(10)  # benchmark seeds: never trained or validated on


def _net_values(world, name: str) -> np.ndarray:
    agent = policies.make(name, world)
    runs = [baselines.run_episode(world, [agent], seed) for seed in SEEDS]
    return np.array([r["net_value"] for r in runs])


@pytest.mark.slow
def test_a_short_run_learns_to_guide_and_beats_keep_course(tmp_path: Path) -> None:
    (tmp_path / "lobby.json").write_text(json.dumps(LOBBY))
    (tmp_path / "hp.yml").write_text(HYPERPARAMS)
    settings = TrainSettings(
        domain=str(tmp_path / "lobby.json"),
        timesteps=6000,
        hyperparams=str(tmp_path / "hp.yml"),
        world=Config(**WORLD),
    )
    world = build_world(str(tmp_path / "lobby.json"), 1, **WORLD)

    # the starting point: the same network, untrained, keeps course
    env = EnvFactory(settings, 0.01)()
    untrained = DescribedMaskablePPO(  # its saves carry what the agent loads it by
        MaskableSlotActorCriticPolicy,
        env,
        seed=0,
        device="cpu",
        policy_kwargs={"hidden": 32, "keep_bias": 1.0, "n_slots": 24},
    )
    untrained.save(tmp_path / "untrained.zip")
    assert np.all(_net_values(world, f"ppo:{tmp_path / 'untrained.zip'}") == 0.0)

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)
        best = train(settings, tmp_path / "run", progress_bar=False)
    learned = _net_values(world, f"ppo:{tmp_path / 'run' / 'final_model.zip'}")
    now = _net_values(world, "now")
    # pi-Now, which guides everyone at once, shows how much guiding is worth here
    assert now.mean() > 300.0
    assert learned.mean() > 0.8 * now.mean()  # keep-course's net value is 0
    assert (learned > 0).sum() >= 8
    assert best.is_file()
