"""Environment speed: decision steps per second with a keep-course agent.

``GuidanceInitiationEnv`` on domain III at inflow 0.05 (the reference case), resets included;
also through ``gym.make`` (Gymnasium's checker and order-enforcing wrappers) for comparison,
with the ``paper`` observation model (the default is ``model``) to show what scoring every
tracked step costs, and the native vector env (``vector_env_steps_per_s``: decisions summed over
its ``--num-envs`` worlds, autoresets included, the same episodes per world). Compilation
happens in a warm-up episode first. The last line is one JSON object.

    python benchmarks/bench_env.py [--episodes 10] [--num-envs 32]
"""

from __future__ import annotations

import argparse
import json
import time

import gymnasium as gym
import numpy as np

import guide_env  # noqa: F401 - registers the ids
from guide_env.envs.single import GuidanceInitiationEnv
from guide_env.envs.vector import GuidanceVectorEnv


def steps_per_second(env: gym.Env, episodes: int, first_seed: int) -> float:
    steps = 0
    start = time.perf_counter()
    for ep in range(episodes):
        env.reset(seed=first_seed + ep)
        done = False
        while not done:
            _, _, done, truncated, _ = env.step(0)
            done = done or truncated
            steps += 1
    return steps / (time.perf_counter() - start)


def vector_steps_per_second(env: GuidanceVectorEnv, episodes: int, first_seed: int) -> float:
    """Decisions per second summed over the worlds: each runs ``episodes`` episodes (the steps
    that autoreset a world are timed, not counted)."""
    keep = np.zeros(env.num_envs, dtype=np.int64)
    decisions = 0
    start = time.perf_counter()
    env.reset(seed=first_seed)
    for episode in range(episodes):
        done = np.zeros(env.num_envs, dtype=bool)
        while not done.all():
            _, _, terminated, truncated, _ = env.step(keep)
            decisions += env.num_envs
            done = terminated | truncated
        if episode < episodes - 1:
            env.step(keep)  # the next-step autoreset of every world
    return decisions / (time.perf_counter() - start)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--domain", default="III")
    parser.add_argument("--inflow", type=float, default=0.05)
    parser.add_argument("--episodes", type=int, default=10)
    parser.add_argument("--num-envs", type=int, default=32)
    args = parser.parse_args()
    raw = GuidanceInitiationEnv(domain=args.domain, inflow=args.inflow)
    steps_per_second(raw, 1, first_seed=10_000)  # warm-up: compile or load the kernels
    rate = steps_per_second(raw, args.episodes, first_seed=0)
    wrapped = gym.make(f"GuideInit-Domain{args.domain}-v1", inflow=args.inflow)
    wrapped_rate = steps_per_second(wrapped, args.episodes, first_seed=0)
    paper = GuidanceInitiationEnv(domain=args.domain, inflow=args.inflow, observation_model="paper")
    steps_per_second(paper, 1, first_seed=10_000)
    paper_rate = steps_per_second(paper, args.episodes, first_seed=0)
    vector = GuidanceVectorEnv(args.num_envs, args.domain, inflow=args.inflow)
    vector_steps_per_second(vector, 2, first_seed=10_000)  # an autoreset compiles its helpers
    vector_rate = vector_steps_per_second(vector, max(1, args.episodes // 5), first_seed=0)
    print(f"GuidanceInitiationEnv: {rate:,.0f} decision steps/s (resets included)")
    print(f"through gym.make wrappers: {wrapped_rate:,.0f} decision steps/s")
    print(f"with the paper's observation model: {paper_rate:,.0f} decision steps/s")
    print(
        f"native vector env, {args.num_envs} worlds: {vector_rate:,.0f} decision steps/s "
        f"({vector_rate / rate:.2f} x)"
    )
    print(
        json.dumps(
            {
                "domain": args.domain,
                "inflow": args.inflow,
                "env_steps_per_s": round(rate),
                "env_steps_per_s_gym_make": round(wrapped_rate),
                "env_steps_per_s_paper_observations": round(paper_rate),
                "num_envs": args.num_envs,
                "vector_env_steps_per_s": round(vector_rate),
                "vector_over_env": round(vector_rate / rate, 2),
            }
        )
    )


if __name__ == "__main__":
    main()
