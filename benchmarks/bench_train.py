"""Training speed: MaskablePPO timesteps (decisions with a choice) per second, updates and
periodic evaluations included.

The shipped hyperparameters on domain II at inflow 0.05 with their native vector env
(``train_steps_per_s_native``: 32 environments in one compiled call per decision), then, in the
same run, SubprocVecEnv (one process per environment) and DummyVecEnv (all in this process, one
after the other) with the same rollout size (``n_steps`` x ``n_envs`` = 8192) and everything else
shipped. The warm start, paid once before the first timestep, is timed on its own
(``warm_start_s``) and left out of the rest. The last line is one JSON object.

    python benchmarks/bench_train.py [--timesteps 32768]
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import tempfile
import time
import warnings
from pathlib import Path

import yaml
from sb3_contrib import MaskablePPO
from stable_baselines3.common.vec_env import DummyVecEnv

from agents.policy import MaskableSlotActorCriticPolicy
from agents.training import HYPERPARAMS_DIR, EnvFactory, TrainSettings, load_hyperparams, train
from agents.warmstart import warm_start

CASES = (("native", None), ("subproc", 2), ("subproc", 4), ("dummy", 4))  # None: shipped


def timesteps_per_second(settings: TrainSettings, timesteps: int) -> float:
    """Two legs in one run folder: the first pays start-up and compilation, the second (a
    resume to twice the steps) is timed. With the default 32,768 timesteps the timed leg holds
    the periodic evaluations (every 20,000) and the closing one."""
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp)
        train(dataclasses.replace(settings, timesteps=timesteps), out, progress_bar=False)
        start = time.perf_counter()
        train(dataclasses.replace(settings, timesteps=2 * timesteps), out, progress_bar=False)
        return timesteps / (time.perf_counter() - start)


def warm_start_seconds(settings: TrainSettings) -> float:
    """The shipped warm start (episodes, epochs) on a fresh policy."""
    params = load_hyperparams(settings)
    factory = EnvFactory(settings, params["reward_scale"])
    n_slots = factory().unwrapped.codec.n_slots
    model = MaskablePPO(
        MaskableSlotActorCriticPolicy,
        DummyVecEnv([factory]),
        device="cpu",
        policy_kwargs={**params["policy_kwargs"], "n_slots": n_slots},
    )
    start = time.perf_counter()
    warm_start(
        model.policy,
        factory,
        episodes=params["warm_start_episodes"],
        epochs=params["warm_start_epochs"],
        tau=params["warm_start_tau"],
        threshold=params["warm_start_threshold"],
        gamma=params["gamma"],
        progress=False,
    )
    return time.perf_counter() - start


def without_warm_start(folder: Path, n_envs: int | None) -> str:
    """The shipped MaskablePPO file with the warm start off (the timesteps alone are timed)
    and, for ``n_envs`` environments, ``n_steps`` keeping the shipped rollout size."""
    table = yaml.safe_load((HYPERPARAMS_DIR / "maskable_ppo.yml").read_text())
    for entry in table.values():
        entry["warm_start_episodes"] = 0
        if n_envs is not None:
            entry["n_steps"] = entry["n_steps"] * entry["n_envs"] // n_envs
            entry["n_envs"] = n_envs
    path = folder / f"no_warm_start_{n_envs}.yml"
    path.write_text(yaml.safe_dump(table))
    return str(path)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--domain", default="II")
    parser.add_argument("--timesteps", type=int, default=32768)
    args = parser.parse_args()
    warnings.simplefilter("ignore", UserWarning)
    figures = {}
    with tempfile.TemporaryDirectory() as tmp:
        for vec_env, n_envs in CASES:
            settings = TrainSettings(
                domain=args.domain,
                vec_env=vec_env,
                hyperparams=without_warm_start(Path(tmp), n_envs),
            )
            rate = timesteps_per_second(settings, args.timesteps)
            name = f"{vec_env}_{n_envs}" if n_envs else vec_env
            figures[f"train_steps_per_s_{name}"] = round(rate, 1)
            print(f"{name:10s}: {rate:8.1f} timesteps/s", flush=True)
    seconds = warm_start_seconds(TrainSettings(domain=args.domain))
    figures["warm_start_s"] = round(seconds, 1)
    print(f"warm start: {seconds:.1f} s", flush=True)
    print(json.dumps(figures))


if __name__ == "__main__":
    main()
