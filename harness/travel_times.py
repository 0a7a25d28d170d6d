"""Unguided crowd statistics per domain: ``python -m harness.travel_times --domain all``.

Samples pedestrians with no robot and prints their travel times next to the targets the built-in
domains are calibrated to (docs/MODEL.md section 1), plus one 1000 s episode's counts at the chosen
inflow.
"""

from __future__ import annotations

import argparse
import json
import sys
import time

import numpy as np

from guide_env.config import Config
from guide_env.crowd.population import Crowd, sample_arrivals, unguided_travel_times
from guide_env.domain import Domain
from guide_env.geometry import get_geometry
from guide_env.maps import MapError
from guide_env.maps.builtin import UNGUIDED_ROWS
from harness import cli


def domain_statistics(domain: Domain, config: Config, n: int, seed: int) -> dict:
    """Travel-time statistics of ``n`` unguided pedestrians, and one episode's counts."""
    spec = domain.load(config)
    geometry = get_geometry(spec, config)
    arrivals = sample_arrivals(geometry, config, seed, count=n)
    start = time.perf_counter()
    times, censored = unguided_travel_times(geometry, config, arrivals)
    elapsed = time.perf_counter() - start
    crowd = Crowd(geometry, config, seed)
    crowd.advance(round((config.duration + config.max_travel_time) / config.dt) + 1)
    return {
        "domain": domain.name,
        "map": spec.name,
        "pedestrians": n,
        "mean_s": float(times.mean()),
        "std_s": float(times.std()),
        "median_s": float(np.median(times)),
        "p95_s": float(np.percentile(times, 95)),
        "censored_fraction": float(censored.mean()),
        "sim_seconds": elapsed,
        "episode": crowd.counts(),
    }


def _row(stats: dict) -> str:
    target = UNGUIDED_ROWS.get(stats["domain"])
    goal = f"{target[0]}-{target[1]} / {target[2]}-{target[3]}" if target else "-"
    ep = stats["episode"]
    return (
        f"{stats['domain']:<6} {stats['mean_s']:8.1f} {stats['std_s']:8.1f} {goal:>17} "
        f"{stats['median_s']:8.1f} {100 * stats['censored_fraction']:7.2f}% "
        f"{ep['arrivals']:5d} {ep['arrived']:5d} {ep['censored']:5d}"
    )


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m harness.travel_times", description=__doc__)
    parser.add_argument(
        "--domain",
        nargs="+",
        default=["all"],
        help="I, II, III, a map file, procedural:KIND:SEED, or all",
    )
    parser.add_argument("--pedestrians", type=int, default=2000, help="sampled pedestrians")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--inflow", type=float, default=0.05, help="[1/s] for the episode counts")
    parser.add_argument("--json", action="store_true", help="print JSON lines instead of a table")
    args = parser.parse_args(argv)
    if args.pedestrians < 1:
        parser.error(f"--pedestrians must be at least 1, got {args.pedestrians}")
    try:
        domains = cli.check_maps(args.domain)
        config = Config(inflow=args.inflow)
    except ValueError as exc:  # an ArgumentError, a ConfigError
        parser.error(str(exc))
    if not args.json:
        print(
            f"{'domain':<6} {'mean s':>8} {'std s':>8} {'target mean/std':>17} {'median':>8} "
            f"{'censored':>8} {'in':>5} {'out':>5} {'gave up':>5}"
        )
    for domain in domains:
        try:
            stats = domain_statistics(domain, config, args.pedestrians, args.seed)
        except (MapError, ValueError) as exc:
            print(f"{parser.prog}: error: {exc}", file=sys.stderr)
            return 2
        print(json.dumps(stats) if args.json else _row(stats), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
