"""Training speed: MaskablePPO timesteps (decisions with a choice) per second, updates and
periodic evaluations included.

The shipped hyperparameters on domain II at inflow 0.05 with their native vector env
(``train_steps_per_s_native``: 32 environments in one compiled call per decision), then, in the
same run, SubprocVecEnv (one process per environment) and DummyVecEnv (all in this process, one
after the other) with the same rollout size (``n_steps`` x ``n_envs`` = 8192) and everything else
shipped. Each case is timed over a resumed run of one rollout by default (``--timesteps``):
its start-up (the checkpoint loaded, the environments built again and, for SubprocVecEnv, their
processes spawned), the rollout, its update and the closing evaluation, after a first leg that
pays the compilation and the run folder's one-off work. The warm start, paid once before the first
timestep, is timed on its own and left out of the rest: ``warm_start_s`` over the first
``warm_start_episodes`` of its pi-Now episodes (``--warm-start-episodes``, 200 by default) and
the fit over what they recorded, with the shipped epochs. Both grow with the episodes in
proportion, so 200 give its rate without the 1,000 it ships with. ``--quick`` times only what a
change's bars compare (native and subproc_2) and 50 warm-start episodes. The last line is one
JSON object.

    python benchmarks/bench_train.py [--timesteps 8192] [--warm-start-episodes 200] [--quick]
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
    """Two legs in one run folder: the first pays compilation and the folder's one-off work
    (the scripted references' returns, the first evaluation), the second (a resume to twice
    the steps) is timed whole: its start-up, rollouts, updates and closing evaluation (from
    20,000 timesteps on, the periodic ones too)."""
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp)
        train(dataclasses.replace(settings, timesteps=timesteps), out, progress_bar=False)
        start = time.perf_counter()
        train(dataclasses.replace(settings, timesteps=2 * timesteps), out, progress_bar=False)
        return timesteps / (time.perf_counter() - start)


def warm_start_seconds(settings: TrainSettings, episodes: int) -> float:
    """The shipped warm start on a fresh policy, over the first ``episodes`` of its pi-Now
    episodes and with its epochs: the seconds."""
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
        episodes=episodes,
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
    parser.add_argument("--timesteps", type=int, default=8192)
    parser.add_argument(
        "--warm-start-episodes",
        type=int,
        default=None,
        help="pi-Now episodes the warm start is timed over (default 200; --quick: 50)",
    )
    parser.add_argument(
        "--quick", action="store_true", help="native and subproc_2 only, 50 warm-start episodes"
    )
    args = parser.parse_args()
    episodes = args.warm_start_episodes
    if episodes is None:
        episodes = 50 if args.quick else 200
    if episodes < 1:
        parser.error(f"--warm-start-episodes must be at least 1, got {episodes}")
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
    seconds = warm_start_seconds(TrainSettings(domain=args.domain), episodes)
    figures["warm_start_s"] = round(seconds, 1)
    figures["warm_start_episodes"] = episodes
    print(f"warm start: {seconds:.1f} s ({episodes} episodes)", flush=True)
    print(json.dumps(figures))


if __name__ == "__main__":
    main()
