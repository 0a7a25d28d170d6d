"""Crowd simulator speed: compiled batched rollouts against the plain per-pedestrian reference.

Both run the same model on the same map in the same process (this machine is shared and noisy:
only the ratio measured side by side is a fair comparison). Compilation and the geometry build are
done before timing. The last line printed is one JSON object.

    python benchmarks/bench_crowd.py [--domain III] [--rows 20000] [--naive-seconds 10]
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np

from guide_env.config import Config
from guide_env.crowd.kernels import advance, kernel_params
from guide_env.crowd.population import arrival_state, sample_arrivals
from guide_env.crowd.reference import ReferenceModel
from guide_env.domain import parse_domain
from guide_env.geometry import get_geometry
from guide_env.geometry.tables import kernel_geometry


def compiled_rate(geometry, config: Config, rows: int, steps: int, repeats: int) -> float:
    """Pedestrian-steps per second of batched rollouts (labelling and arrivals included)."""
    G, P = kernel_geometry(geometry), kernel_params(config)
    arrivals = sample_arrivals(geometry, config, 1, count=rows)
    warm = arrival_state(geometry, arrivals, waiting=False)
    advance(G, P, warm, 0, 2)  # compile (or load the compiled cache)
    rates = []
    for r in range(repeats):
        state = arrival_state(
            geometry, sample_arrivals(geometry, config, 100 + r, count=rows), waiting=False
        )
        start = time.perf_counter()
        advance(G, P, state, 0, steps)
        elapsed = time.perf_counter() - start
        rates.append(int(state.age.sum()) / elapsed)  # steps really taken: leavers stop early
    return float(np.median(rates))


def naive_rate(spec, config: Config, seconds: float) -> float:
    """Pedestrian-steps per second of the readable reference (shapely ray casts, one at a time)."""
    model = ReferenceModel(spec, config)
    geometry = get_geometry(spec, config)
    arrivals = sample_arrivals(geometry, config, 7, count=1000)
    steps, i = 0, 0
    start = time.perf_counter()
    while time.perf_counter() - start < seconds:
        p = model.enter(int(arrivals.entrance[i]), int(arrivals.dest[i]), arrivals.key[i])
        i += 1
        while p.exit_age < 0 and time.perf_counter() - start < seconds:
            model.step(p)
            steps += 1
    return steps / (time.perf_counter() - start)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--domain", default="III")
    parser.add_argument("--rows", type=int, default=20000, help="rollout pedestrians per call")
    parser.add_argument("--steps", type=int, default=200, help="steps per call")
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--naive-seconds", type=float, default=10.0)
    args = parser.parse_args()
    config = Config()
    spec = parse_domain(args.domain).load(config)
    geometry = get_geometry(spec, config)
    sim = compiled_rate(geometry, config, args.rows, args.steps, args.repeats)
    naive = naive_rate(spec, config, args.naive_seconds)
    print(f"compiled: {sim:,.0f} pedestrian-steps/s ({args.rows} rollouts x {args.steps} steps)")
    print(f"naive reference: {naive:,.1f} pedestrian-steps/s")
    print(
        json.dumps(
            {
                "domain": args.domain,
                "sim_ped_steps_per_s": round(sim),
                "naive_ped_steps_per_s": round(naive, 1),
                "speedup": round(sim / naive),
            }
        )
    )


if __name__ == "__main__":
    main()
