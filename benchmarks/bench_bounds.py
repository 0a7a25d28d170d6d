"""What bounds the speed figures: the compiled decision's share of the environments, and the
learner's share of training.

- ``env_compiled_us_per_step``: the single env's case of ``bench_env.py`` (domain III, inflow
  0.05, keep course), the microseconds per step spent inside the episode kernel's compiled call,
  beside ``env_steps_per_s`` of the same loop. With no Python around it at all the env could not
  step faster than ``1e6 / env_compiled_us_per_step``.
- ``vector_kernel_decisions_per_s``: the native vector env of ``bench_env.py`` (32 worlds), the
  decisions per second of its compiled calls alone, beside ``vector_env_steps_per_s``.
- ``ppo_update_s`` and ``rollout_policy_s``: the shipped MaskablePPO on domain II at inflow 0.05
  with its native vector env, per rollout of ``n_steps x n_envs`` timesteps: the update (every
  epoch and minibatch), and the rollout's time outside the environment (the policy's forward
  passes, SB3's buffer); ``rollout_env_s`` is the environment's share. Their sum without the
  environment gives ``train_ceiling_steps_per_s``: the rate training could not exceed with an
  environment that cost nothing and no evaluations.

Each figure is the best of ``--repeats`` timed loops. The timers wrap the compiled calls from
outside (the modules' own functions are replaced for the run). The last line is one JSON object.

    python benchmarks/bench_bounds.py [--repeats 3] [--rollouts 2]
"""

from __future__ import annotations

import argparse
import itertools
import json
import time
import warnings
from collections.abc import Callable
from typing import Any

import numba
import numpy as np
import torch as th
from sb3_contrib import MaskablePPO
from stable_baselines3.common.vec_env import VecEnvWrapper

import guide_env.envs.vector as vector_module
from agents.policy import MaskableSlotActorCriticPolicy
from agents.settings import RUN_DEFAULTS, TrainSettings, load_hyperparams
from agents.training import native_vec_env
from guide_env.envs.single import GuidanceInitiationEnv
from guide_env.envs.vector import GuidanceVectorEnv
from guide_env.episode_kernel import EpisodeKernel


class Stopwatch:
    """Seconds spent inside the functions it wraps, since the last :meth:`clear`."""

    def __init__(self) -> None:
        self.seconds = 0.0

    def clear(self) -> None:
        self.seconds = 0.0

    def wrap(self, fn: Callable[..., Any]) -> Callable[..., Any]:
        def timed(*args: Any, **kwargs: Any) -> Any:
            start = time.perf_counter()
            try:
                return fn(*args, **kwargs)
            finally:
                self.seconds += time.perf_counter() - start

        return timed


def single_env(repeats: int) -> dict[str, float]:
    watch = Stopwatch()
    EpisodeKernel.run = watch.wrap(EpisodeKernel.run)  # every decision's compiled call
    env = GuidanceInitiationEnv("III", inflow=0.05)
    best_rate, best_us = 0.0, float("inf")
    for repeat in range(repeats + 1):  # the first pays compilation or the cache's load
        watch.clear()
        steps, start = 0, time.perf_counter()
        for episode in range(3):
            env.reset(seed=episode)
            done = False
            while not done:
                done = env.step(0)[2]
                steps += 1
        if repeat:
            best_rate = max(best_rate, steps / (time.perf_counter() - start))
            best_us = min(best_us, watch.seconds / steps * 1e6)
    return {"env_steps_per_s": round(best_rate), "env_compiled_us_per_step": round(best_us, 1)}


def vector_env(repeats: int, n_envs: int = 32) -> dict[str, float]:
    watch = Stopwatch()
    vector_module.advance_worlds = watch.wrap(vector_module.advance_worlds)
    env = GuidanceVectorEnv(n_envs, "III", inflow=0.05)
    keep = np.zeros(n_envs, dtype=np.int64)
    env.reset(seed=0)
    best_rate, best_kernel = 0.0, 0.0
    for repeat in range(repeats + 1):
        watch.clear()
        start = time.perf_counter()
        for _ in range(300):
            env.step(keep)
        if repeat:
            decisions = 300 * n_envs
            best_rate = max(best_rate, decisions / (time.perf_counter() - start))
            best_kernel = max(best_kernel, decisions / watch.seconds)
    return {
        "vector_env_steps_per_s": round(best_rate),
        "vector_kernel_decisions_per_s": round(best_kernel),
    }


class _EnvTime(VecEnvWrapper):
    """Times the wrapped vector env's steps."""

    def __init__(self, venv: Any, watch: Stopwatch) -> None:
        super().__init__(venv)
        self._timed_step = watch.wrap(venv.step_wait)

    def reset(self) -> Any:
        return self.venv.reset()

    def step_wait(self) -> Any:
        return self._timed_step()


def training(rollouts: int) -> dict[str, float]:
    settings = TrainSettings(domain="II")
    params = load_hyperparams(settings)
    n_envs, n_steps = params["n_envs"], params["n_steps"]
    seeds = [itertools.count(10_000 * rank) for rank in range(n_envs)]
    watch = Stopwatch()
    venv = _EnvTime(native_vec_env(settings, params["reward_scale"], seeds), watch)
    hp = {k: v for k, v in params.items() if k not in RUN_DEFAULTS and k != "policy"}
    env0 = GuidanceInitiationEnv("II")
    hp["policy_kwargs"] = {**hp.get("policy_kwargs", {}), "n_slots": env0.codec.n_slots}
    model = MaskablePPO(MaskableSlotActorCriticPolicy, venv, device="cpu", seed=0, **hp)
    th.set_num_threads(numba.config.NUMBA_NUM_THREADS)  # as training with the native env does
    model.learn(n_steps * n_envs)  # the first pays compilation
    update, rollout, env_s = float("inf"), float("inf"), float("inf")
    for _ in range(rollouts):
        watch.clear()
        start = time.perf_counter()
        model.learn(n_steps * n_envs, reset_num_timesteps=False)
        whole = time.perf_counter() - start
        start = time.perf_counter()
        model.train()  # the update of the rollout just collected, once more, alone
        u = time.perf_counter() - start
        update, rollout, env_s = min(update, u), min(rollout, whole - u), min(env_s, watch.seconds)
    timesteps = n_steps * n_envs
    policy = rollout - env_s
    return {
        "rollout_timesteps": timesteps,
        "ppo_update_s": round(update, 2),
        "rollout_policy_s": round(policy, 2),
        "rollout_env_s": round(env_s, 2),
        "train_ceiling_steps_per_s": round(timesteps / (update + policy)),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--rollouts", type=int, default=2)
    args = parser.parse_args()
    if args.repeats < 1 or args.rollouts < 1:
        parser.error("--repeats and --rollouts must be at least 1")
    warnings.simplefilter("ignore", UserWarning)
    figures = {**single_env(args.repeats), **vector_env(args.repeats), **training(args.rollouts)}
    print(
        f"single env: {figures['env_steps_per_s']:,} steps/s, "
        f"{figures['env_compiled_us_per_step']} us/step in the compiled call"
    )
    print(
        f"vector env: {figures['vector_env_steps_per_s']:,} decisions/s, its compiled calls "
        f"alone {figures['vector_kernel_decisions_per_s']:,}/s"
    )
    print(
        f"training: per {figures['rollout_timesteps']:,} timesteps the update takes "
        f"{figures['ppo_update_s']} s and the rollout {figures['rollout_policy_s']} s outside "
        f"the env ({figures['rollout_env_s']} s in it): at most "
        f"{figures['train_ceiling_steps_per_s']:,} timesteps/s with a free env"
    )
    print(json.dumps(figures))


if __name__ == "__main__":
    main()
