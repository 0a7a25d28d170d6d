"""A training run's folder: its saved configuration (what a resumed run must match), its
checkpoints, and the validation evaluations kept across a resume (SB3's ``evaluations.npz``)."""

from __future__ import annotations

import json
import platform
import re
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import torch as th
from sb3_contrib import MaskablePPO
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.callbacks import EvalCallback
from stable_baselines3.common.vec_env import VecEnv

from agents.seeds import validation_seeds
from agents.settings import RUN_WORLD_COPIES, TrainError, TrainSettings
from agents.worlds import EpisodeWorlds
from guide_env.config import as_ran

RUN_CONFIG = "run_config.json"
CHECKPOINT = re.compile(r"^model_(\d+)_steps\.zip$")


def latest_checkpoint(out: Path) -> tuple[Path, int] | None:
    """The checkpoint with the most timesteps in ``out/checkpoints``, if any."""
    found = [
        (int(m.group(1)), p)
        for p in (out / "checkpoints").glob("model_*_steps.zip")
        if (m := CHECKPOINT.match(p.name))
    ]
    if not found:
        return None
    steps, path = max(found)
    return path, steps


def run_config(settings: TrainSettings, params: dict[str, Any]) -> dict[str, Any]:
    """What ``run_config.json`` holds: the settings, hyperparameters, world ``Config``, map
    hash, validation seeds and library versions of the run."""
    import sb3_contrib
    import stable_baselines3

    worlds = EpisodeWorlds(settings)
    return json.loads(
        json.dumps(
            {
                "settings": settings.saved(),
                "env_id": settings.env_id(),
                # checked when the model is used on a map (not for a pool)
                "map_hash": worlds.map_hash,
                "hyperparameters": {k: v for k, v in params.items() if k != "n_timesteps"},
                "world_config": worlds(0)[0].config.to_dict(),
                "validation_seeds": validation_seeds(params["n_eval_episodes"]),
                "versions": {
                    "python": platform.python_version(),
                    "torch": th.__version__,
                    "stable_baselines3": stable_baselines3.__version__,
                    "sb3_contrib": sb3_contrib.__version__,
                    "gymnasium": gym.__version__,
                },
            },
            sort_keys=True,
        )
    )


def run_config_differences(saved: dict[str, Any], wanted: dict[str, Any]) -> list[str]:
    """The entries in which a saved ``run_config.json`` differs from ``wanted`` (a fresh
    :func:`run_config`), ``settings.seed`` or ``world_config.kappa`` for one inside an entry.
    Library versions may differ; so may the settings' copies of world fields, which the
    world_config holds too (an earlier run listed even a default ``duration`` in ``config``)."""
    diff = []
    for key in sorted((set(saved) | set(wanted)) - {"versions"}):
        ours, theirs = wanted.get(key), saved.get(key)
        if key == "world_config" and isinstance(theirs, dict):
            theirs = as_ran(theirs)  # a field added since ran as the first release had it
        if key == "settings" and isinstance(ours, dict) and isinstance(theirs, dict):
            ours = {k: v for k, v in ours.items() if k not in RUN_WORLD_COPIES}
            theirs = {k: v for k, v in theirs.items() if k not in RUN_WORLD_COPIES}
        if ours == theirs:
            continue
        if isinstance(ours, dict) and isinstance(theirs, dict):
            inner = set(ours) | set(theirs)
            diff += sorted(f"{key}.{k}" for k in inner if ours.get(k) != theirs.get(k))
        else:
            diff.append(key)
    return diff


def prepare(out: Path, wanted: dict[str, Any]) -> None:
    """Create the run folder with its ``run_config.json``, or check that the folder's matches
    ``wanted`` (a resumed run)."""
    path = out / RUN_CONFIG
    if path.exists():
        diff = run_config_differences(json.loads(path.read_text()), wanted)
        if diff:
            raise TrainError(
                f"refusing to resume in {out}: its {RUN_CONFIG} differs from these settings "
                f"({', '.join(diff)}); use another --out or the same settings"
            )
    elif latest_checkpoint(out) is not None:
        raise TrainError(f"refusing to resume in {out}: checkpoints but no {RUN_CONFIG}")
    else:
        out.mkdir(parents=True, exist_ok=True)
        path.write_text(json.dumps(wanted, indent=2, sort_keys=True) + "\n")


def _evaluate(model: BaseAlgorithm, eval_env: VecEnv, n: int) -> tuple[list, list]:
    """Returns and lengths of ``n`` validation episodes, as the evaluation callback runs them."""
    if isinstance(model, MaskablePPO):
        from sb3_contrib.common.maskable.evaluation import evaluate_policy
    else:
        from stable_baselines3.common.evaluation import evaluate_policy
    rewards, lengths = evaluate_policy(
        model, eval_env, n_eval_episodes=n, deterministic=True, return_episode_rewards=True
    )
    return list(rewards), list(lengths)


def evaluate_now(model: BaseAlgorithm, callback: EvalCallback, eval_env: VecEnv, out: Path) -> None:
    """An evaluation outside the callback's schedule (before the first update, after the
    last), recorded and saved as the callback does, the best model included."""
    rewards, lengths = _evaluate(model, eval_env, callback.n_eval_episodes)
    callback.evaluations_timesteps.append(model.num_timesteps)
    callback.evaluations_results.append(rewards)
    callback.evaluations_length.append(lengths)
    if np.mean(rewards) > callback.best_mean_reward:
        callback.best_mean_reward = float(np.mean(rewards))
        model.save(out / "best_model.zip")
    np.savez(
        out / "evaluations.npz",
        timesteps=callback.evaluations_timesteps,
        results=callback.evaluations_results,
        ep_lengths=callback.evaluations_length,
    )


def restore_evaluations(callback: EvalCallback, out: Path, upto: int) -> None:
    """A resumed run keeps its earlier evaluations (and the best score to beat)."""
    path = out / "evaluations.npz"
    if upto == 0 or not path.exists():
        return
    with np.load(path) as data:
        keep = data["timesteps"] <= upto
        callback.evaluations_timesteps = data["timesteps"][keep].tolist()
        callback.evaluations_results = data["results"][keep].tolist()
        callback.evaluations_length = data["ep_lengths"][keep].tolist()
    if callback.evaluations_results:
        callback.best_mean_reward = float(np.max(np.mean(callback.evaluations_results, axis=1)))
