"""Training speed: MaskablePPO timesteps (decisions with a choice) per second, updates included.

The shipped hyperparameters on domain II at inflow 0.05, for a few vectorisation choices
measured in the same run: SubprocVecEnv (one process per environment) and DummyVecEnv (all in
this process). On a machine with few cores the second is faster, which is why the shipped
models were trained with ``--vec-env dummy``, one run per core. The last line is one JSON object.

    python benchmarks/bench_train.py [--timesteps 8192]
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import tempfile
import time
import warnings
from pathlib import Path

from agents.training import TrainSettings, train

CASES = (("subproc", 2), ("subproc", 4), ("dummy", 4))


def timesteps_per_second(settings: TrainSettings, timesteps: int) -> float:
    """Two legs in one run folder: the first pays start-up and compilation, the second (a
    resume to twice the steps) is timed."""
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp)
        train(dataclasses.replace(settings, timesteps=timesteps), out, progress_bar=False)
        start = time.perf_counter()
        train(dataclasses.replace(settings, timesteps=2 * timesteps), out, progress_bar=False)
        return timesteps / (time.perf_counter() - start)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--domain", default="II")
    parser.add_argument("--timesteps", type=int, default=8192)
    args = parser.parse_args()
    warnings.simplefilter("ignore", UserWarning)
    figures = {}
    for vec_env, n_envs in CASES:
        settings = TrainSettings(domain=args.domain, vec_env=vec_env, n_envs=n_envs)
        rate = timesteps_per_second(settings, args.timesteps)
        figures[f"train_steps_per_s_{vec_env}_{n_envs}"] = round(rate, 1)
        print(f"{vec_env:8s} n_envs={n_envs}: {rate:8.1f} timesteps/s", flush=True)
    print(json.dumps(figures))


if __name__ == "__main__":
    main()
