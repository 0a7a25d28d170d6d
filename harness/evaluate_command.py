"""Evaluate guidance-initiation policies: ``guideinit evaluate --policy now vt ppo:II`` (in a
checkout also ``python evaluate.py ...``).

Policies are registered agent names: the scripted ``keep``, ``now``, ``uncertainty``, ``v0``,
``vt``, and trained models as ``ppo:PATH.zip`` (from ``train.py``), ``ppo:I``/``ppo:II``/``ppo:III``
(the shipped ones) or ``ppo`` (the shipped one for each domain); trained models need the ``rl``
extra. A scripted agent's settings follow a colon, ``vt:horizon=1,k=20``, so that variants run
side by side; ``--validation`` runs them on held-out episodes, to choose settings there rather
than on the benchmark's seeds.

``--domain procedural:rooms --maps 30`` runs the first 30 generated buildings of the kind (the
same maps for every policy) and adds a table across buildings: per kind, means over maps and
seeds with intervals, and the share of maps on which each policy saves more than pi-Now.

Runs every (policy, domain, inflow, seed) episode into ``--out`` (``config.json``, one JSON line
per episode in ``episodes.jsonl``; an interrupted run resumes from the same ``--out``), then
writes Table I / II shaped summaries with 95% bootstrap confidence intervals and paired
differences (``summary.md``, ``summary.csv``, ``summary.json``) and prints the tables.
``--replay K`` also writes an HTML replay of the first K seeds of every cell (``replays/``: open
one in a browser). Bad arguments exit with code 2 before any episode runs.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path
from typing import Any

PROG = "guideinit evaluate"


def parse_args(argv: list[str] | None, prog: str = PROG) -> argparse.Namespace:
    """The command line; argparse itself exits with code 2 on malformed arguments."""
    from harness import cli
    from harness.sweep import DEFAULT_INFLOWS, DEFAULT_POLICIES

    parser = argparse.ArgumentParser(prog=prog, description=__doc__)
    parser.add_argument(
        "--policy",
        nargs="+",
        default=list(DEFAULT_POLICIES),
        help="agent names: keep now uncertainty v0 vt, ppo:MODEL.zip, ppo:II, ppo",
    )
    parser.add_argument(
        "--domain",
        nargs="+",
        default=["all"],
        help="I, II, III, a map file, all, or generated buildings: procedural:rooms, "
        "procedural:corridors, procedural:open (--maps of them) or procedural:KIND:SEED",
    )
    parser.add_argument(
        "--maps", type=int, default=30, help="generated buildings per procedural:KIND family"
    )
    parser.add_argument(
        "--pool",
        type=int,
        default=0,
        help="which pool of a family's maps (default 0, the one training runs "
        "hold out; train.py trains on pool 1)",
    )
    parser.add_argument(
        "--inflow", nargs="+", type=float, default=list(DEFAULT_INFLOWS), help="[1/s]"
    )
    parser.add_argument(
        "--seeds",
        type=int,
        default=10,
        help="episodes per cell: seeds 0..N-1 (with --validation, held-out ones)",
    )
    parser.add_argument(
        "--robots",
        type=int,
        default=1,
        help="robots sharing each building (default 1; up to 8), each run by its own agent "
        "of the policy: a fleet",
    )
    parser.add_argument(
        "--validation",
        action="store_true",
        help="run N held-out validation episodes (seeds 2**31 .. 2**31+N-1) instead of the "
        "benchmark's, for choosing an agent's settings (policy:key=value) without touching them",
    )
    parser.add_argument("--duration", type=float, default=1000.0, help="[s] arrival window")
    parser.add_argument("--kappa", type=float, default=0.0, help="weight of deployed time")
    cli.add_world_options(parser)
    parser.add_argument("--out", type=Path, default=None, help="default: out/eval-<timestamp>")
    parser.add_argument("--workers", type=int, default=os.cpu_count() or 1)
    cli.add_observation_model(parser)
    parser.add_argument(
        "--belief-quality",
        action="store_true",
        help="also score the robot's belief against the hidden truth on the same seeds, robot "
        "keeping course (belief_quality.json, belief_quality.png)",
    )
    cli.add_env_version(parser)
    parser.add_argument("--no-plots", action="store_true", help="skip the PNG figures")
    parser.add_argument(
        "--replay",
        type=int,
        default=0,
        metavar="K",
        help="also write an HTML replay of the first K seeds of every cell (replays/ in --out)",
    )
    parser.add_argument(
        "--backend",
        choices=["local", "ray"],
        default="local",
        help="local process pool (default) or Ray tasks (pip install 'ray[default]')",
    )
    parser.add_argument("--address", default=None, help="Ray cluster address (--backend ray)")
    return parser.parse_args(argv)


def main(argv: list[str] | None = None, prog: str = PROG) -> int:
    """Validate, run (or resume) the sweep, write and print the summary; return the exit code
    (``prog``: the command's name in its messages)."""
    args = parse_args(argv, prog)
    from guide_env import jit
    from harness import buildings, cli, report, sweep

    def fail(message: str) -> int:
        print(f"{cli.command_name(prog)}: error: {message}", file=sys.stderr)
        return 2

    if args.workers < 1:
        return fail(f"argument --workers: must be >= 1, got {args.workers}")
    if args.backend == "ray":
        try:
            import ray  # noqa: F401
        except ImportError:
            return fail("the ray backend needs Ray: pip install 'ray[default]'")
    out = args.out or Path("out") / time.strftime("eval-%Y%m%d-%H%M%S")
    if not 1 <= args.maps <= 10_000:
        return fail(f"argument --maps: must be in [1, 10000], got {args.maps}")
    if not 0 <= args.pool <= 10_000:
        return fail(f"argument --pool: must be in [0, 10000], got {args.pool}")
    if not 0 <= args.replay <= args.seeds:
        return fail(f"argument --replay: must be in [0, --seeds={args.seeds}], got {args.replay}")
    try:
        config = sweep_config(args, out)
    except (cli.ArgumentError, sweep.SweepError) as exc:
        return fail(str(exc))

    bar: list = []

    def start(done: int, total: int) -> None:
        from tqdm import tqdm

        bar.append(tqdm(total=total, initial=done, unit="episode", file=sys.stderr))

    def advance(_record: dict) -> None:
        if bar:
            bar[0].update(1)

    started = time.perf_counter()
    problem = None
    with jit.compile_notice():  # a first run says it compiles, and for how long
        try:
            sweep.validate(config)
            config.to_dict()  # reads map files for their hashes
        except (sweep.SweepError, ValueError, OSError) as exc:
            problem = str(exc)
        else:
            try:
                records = sweep.run_sweep(config, out, backend(args), advance, start)
            except sweep.SweepError as exc:
                problem = str(exc)
            finally:
                if bar:
                    bar[0].close()
    if problem is not None:
        return fail(problem)
    names = [d.name for d in config.domains]
    summary = buildings.summarise_sweep(records, config.policies, names)
    paths = report.write_summary(summary, out)
    report.print_tables(summary)
    print(
        f"{len(records)} episodes in {out} ({time.perf_counter() - started:.1f} s wall); "
        f"summary: {paths['md']}"
    )
    if not args.no_plots:
        write_figures(config, summary, records, out)
    if args.belief_quality:
        write_belief_quality(config, out, plot=not args.no_plots)
    if args.replay:
        from harness.replay import write_replays

        written = write_replays(config, args.replay, out / "replays")
        print(f"replays: {len(written)} in {out / 'replays'}")
    return 0


def sweep_config(args: argparse.Namespace, out: Path) -> Any:
    """The command line's sweep, its world ``Config`` checked at every inflow. The cheap checks
    come first, so nothing is read, built or compiled for a bad argument: a bad ``--out`` or
    world field raises ``harness.cli.ArgumentError`` naming the argument and its value."""
    from harness import cli, sweep

    cli.check_out(out)
    inflows = tuple(dict.fromkeys(args.inflow))
    world = {"duration": args.duration, "kappa": args.kappa, **cli.world_options(args)}
    worlds = [
        cli.check_world(
            args.env_version, **world, observation_model=args.observation_model, inflow=inflow
        )
        for inflow in inflows
    ]
    return sweep.SweepConfig(
        policies=tuple(dict.fromkeys(args.policy)),
        domains=sweep.canonical_domains(args.domain, args.maps, args.pool),
        inflows=inflows,
        seeds=args.seeds,
        first_seed=sweep.VALIDATION_SEED if args.validation else 0,
        world=worlds[0],  # each episode's inflow is its key's
        robots=args.robots,
    )


def backend(args: argparse.Namespace) -> Any:
    """The backend that runs the episodes: the local process pool or Ray tasks."""
    from harness import local_backend, ray_backend

    if args.backend == "ray":
        return ray_backend.RayBackend(args.address)
    return local_backend.LocalBackend(args.workers)


def write_belief_quality(config: Any, out: Path, plot: bool) -> None:
    """Score the belief of every domain and inflow on the sweep's seeds (robot keeping course)
    against the hidden truth; print the reports and write them (and their plot) into ``out``."""
    import json
    from dataclasses import asdict

    from harness import belief_quality
    from harness.sweep import world_for

    results = {}
    for domain in config.domains:
        for inflow in config.inflows:
            world = world_for(config, domain, inflow)
            key = f"{domain} {inflow}"
            try:
                rows = belief_quality.collect_rows(world, list(config.seed_range()))
            except ValueError:  # nobody entered in any of the episodes
                print(f"belief, {key}: no pedestrian entered, nothing to score")
                continue
            results[key] = belief_quality.score(rows)
            print(belief_quality.format_quality(results[key], f"belief, {key}"))
    path = out / "belief_quality.json"
    path.write_text(json.dumps({k: asdict(v) for k, v in results.items()}, indent=1))
    written = [path.name]
    if plot and results:
        belief_quality.plot_quality(results, out / "belief_quality.png")
        written.append("belief_quality.png")
    print("belief quality: " + ", ".join(written))


def write_figures(config: Any, summary: dict, records: list[dict], out: Path) -> None:
    """The plots (saved time and guided per cell, the trade-off) and one episode's trajectories
    with the robot's services marked; skipped with a note when matplotlib is missing."""
    try:
        import matplotlib  # noqa: F401
    except ImportError:
        print("plots skipped: pip install 'guideinit[plots]' for them", file=sys.stderr)
        return
    from harness import plots
    from harness.sweep import agents_for, world_for

    written = plots.write_plots(summary, records, out)
    policy, domain, inflow = config.policies[-1], config.domains[0], config.inflows[0]
    world = world_for(config, domain, inflow)
    name = f"episode_{policy}_{plots.safe_name(domain)}_{inflow}_seed0.png"
    written.append(plots.plot_episode(world, agents_for(config, policy, world), 0, out / name))
    print("plots: " + ", ".join(p.name for p in written))
