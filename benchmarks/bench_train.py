"""Training speed: MaskablePPO timesteps (decisions with a choice) per second, updates and
periodic evaluations included.

The shipped hyperparameters on domain II at inflow 0.05 with their native vector env
(``train_steps_per_s_native``: 32 environments in one compiled call per decision), then, in the
same run, SubprocVecEnv (one process per environment) and DummyVecEnv (all in this process, one
after the other) with the same rollout size (``n_steps`` x ``n_envs`` = 8192) and everything else
shipped. Each case is timed over one rollout and its update by default (``--timesteps``), after a
first leg that pays start-up and compilation. The warm start, paid once before the first
timestep, is timed on its own (``warm_start_s``, over ``warm_start_episodes`` of the shipped
warm start's episodes and its epochs) and left out of the rest. ``--quick`` times only what a
change's bars compare (native and subproc_2) and a tenth of the warm start's episodes. The last
line is one JSON object.

    python benchmarks/bench_train.py [--timesteps 8192] [--quick]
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
QUICK_CASES = CASES[:2]


def timesteps_per_second(settings: TrainSettings, timesteps: int) -> float:
    """Two legs in one run folder: the first pays start-up and compilation, the second (a
    resume to twice the steps) is timed, its closing evaluation included (from 20,000
    timesteps on, the periodic ones too)."""
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp)
        train(dataclasses.replace(settings, timesteps=timesteps), out, progress_bar=False)
        start = time.perf_counter()
        train(dataclasses.replace(settings, timesteps=2 * timesteps), out, progress_bar=False)
        return timesteps / (time.perf_counter() - start)


def warm_start_seconds(settings: TrainSettings, episodes: int | None) -> tuple[float, int]:
    """The shipped warm start on a fresh policy, over ``episodes`` of its pi-Now episodes
    (``None``: all it ships with): the seconds and the episodes."""
    params = load_hyperparams(settings)
    if episodes is None:
        episodes = params["warm_start_episodes"]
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
        episodes=episodes,
        epochs=params["warm_start_epochs"],
        tau=params["warm_start_tau"],
        threshold=params["warm_start_threshold"],
        gamma=params["gamma"],
        progress=False,
    )
    return time.perf_counter() - start, episodes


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
    parser.add_argument("--timesteps", type=int, default=8192)
    parser.add_argument(
        "--quick", action="store_true", help="native and subproc_2 only, a tenth of the warm start"
    )
    args = parser.parse_args()
    warnings.simplefilter("ignore", UserWarning)
    figures = {}
    with tempfile.TemporaryDirectory() as tmp:
        for vec_env, n_envs in QUICK_CASES if args.quick else CASES:
            settings = TrainSettings(
                domain=args.domain,
                vec_env=vec_env,
                hyperparams=without_warm_start(Path(tmp), n_envs),
            )
            rate = timesteps_per_second(settings, args.timesteps)
            name = f"{vec_env}_{n_envs}" if n_envs else vec_env
            figures[f"train_steps_per_s_{name}"] = round(rate, 1)
            print(f"{name:10s}: {rate:8.1f} timesteps/s", flush=True)
    native, subproc = figures["train_steps_per_s_native"], figures["train_steps_per_s_subproc_2"]
    figures["native_over_subproc_2"] = round(native / subproc, 2)
    shipped = load_hyperparams(TrainSettings(domain=args.domain))["warm_start_episodes"]
    episodes = max(1, shipped // 10) if args.quick else None
    seconds, episodes = warm_start_seconds(TrainSettings(domain=args.domain), episodes)
    figures["warm_start_s"] = round(seconds, 1)
    figures["warm_start_episodes"] = episodes
    print(f"warm start: {seconds:.1f} s ({episodes} episodes)", flush=True)
    print(json.dumps(figures))


if __name__ == "__main__":
    main()
