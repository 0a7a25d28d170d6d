"""train.py's progress: the bar counts the timesteps PPO really runs (whole rollouts), and the
run says so when that differs from the total asked for."""

from __future__ import annotations

import logging
from pathlib import Path
from types import SimpleNamespace

import pytest

pytest.importorskip("sb3_contrib")  # the rl extra

from scenarios import TINY_HYPERPARAMS, training_files

from agents.training import TrainSettings, latest_checkpoint, planned_timesteps, train
from guide_env.config import Config


@pytest.mark.parametrize(
    ("done", "total", "n_steps", "n_envs", "planned"),
    [
        (0, 3000, 2048, 4, 8192),  # rounded up to one rollout of 2048 steps in 4 envs
        (0, 8192, 2048, 4, 8192),
        (0, 8193, 2048, 4, 16384),
        (100, 150, 32, 2, 164),  # a resumed run collects whole rollouts from where it stopped
    ],
)
def test_planned_timesteps_are_whole_rollouts(
    done: int, total: int, n_steps: int, n_envs: int, planned: int
) -> None:
    model = SimpleNamespace(num_timesteps=done, n_steps=n_steps, n_envs=n_envs)
    assert planned_timesteps(model, total) == planned  # type: ignore[arg-type]


def test_the_bar_counts_the_timesteps_that_run_and_the_rounding_is_said(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], caplog: pytest.LogCaptureFixture
) -> None:
    files = training_files(tmp_path, TINY_HYPERPARAMS)  # n_steps 32 x 2 envs: rollouts of 64
    settings = TrainSettings(
        domain=files["map"],
        hyperparams=files["hp"],
        world=Config(inflow=0.1, duration=120.0),
        timesteps=100,
        vec_env="dummy",
    )
    out = tmp_path / "run"
    with caplog.at_level(logging.WARNING, logger="agents.training"):
        train(settings, out, progress_bar=True)
    assert latest_checkpoint(out) == (out / "checkpoints" / "model_128_steps.zip", 128)
    assert "training runs to 128 timesteps, not 100" in caplog.text
    bar = capsys.readouterr().err.split("\r")[-1]
    assert "128/128" in bar and "timestep" in bar
