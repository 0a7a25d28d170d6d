"""Episode replays: any policy's episode as a self-contained HTML page to watch in a browser.

    guideinit replay --policy vt --domain II --inflow 0.05 --seed 0 --out ep.html

(also ``python -m harness.replay ...``) runs the episode that ``guideinit evaluate`` runs as
that (policy, domain, inflow, seed) in the same world options, recording
it decision by decision (:class:`guide_env.viz.recording.EpisodeRecorder`), and writes the page
(:mod:`guide_env.viz.replay_page`). ``evaluate.py --replay K`` writes the replays of the first
``K`` seeds of every cell beside its tables.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import baselines
from guide_env import jit
from guide_env.viz.recording import EpisodeRecorder, Recording
from guide_env.viz.replay_page import write_replay
from harness import cli
from harness.plots import safe_name
from harness.sweep import EpisodeKey, SweepConfig, agents_for, validate_robots, world_for


def record_key(key: EpisodeKey, config: SweepConfig) -> tuple[Recording, dict[str, float]]:
    """Run the sweep's episode ``key`` (the same world, agent seed and episode as
    :func:`~harness.sweep.run_episode_key`) with a recorder watching; returns its recording
    and the episode's metrics."""
    world = world_for(config, key.domain, key.inflow)
    agents = agents_for(config, key.policy, world)
    recorder = EpisodeRecorder(label=key.policy)
    metrics = baselines.run_episode(world, agents, seed=key.seed, after_decision=recorder)
    return recorder.recordings[-1], metrics


def replay_name(key: EpisodeKey) -> str:
    """The file name of ``key``'s replay, e.g. ``vt_II_0.05_seed0.html``."""
    policy = "".join(c if c.isalnum() or c in "-_." else "_" for c in key.policy)
    return f"{policy}_{safe_name(key.domain)}_{key.inflow:g}_seed{key.seed}.html"


def write_replays(config: SweepConfig, count: int, folder: Path) -> list[Path]:
    """The replays of the first ``count`` seeds of every (policy, domain, inflow) of the sweep
    into ``folder``, with a progress bar; returns their paths."""
    from tqdm import tqdm

    keys = [k for k in config.keys() if k.seed < config.first_seed + count]
    written = []
    for key in tqdm(keys, unit="replay", file=sys.stderr, disable=len(keys) < 2):
        recording, _ = record_key(key, config)
        written.append(write_replay(recording, folder / replay_name(key)))
    return written


PROG = "guideinit replay"


def parse_args(argv: list[str] | None, prog: str = PROG) -> argparse.Namespace:
    parser = argparse.ArgumentParser(prog=prog, description=__doc__.splitlines()[0])
    parser.add_argument(
        "--policy",
        default="vt",
        help="an agent name: keep now uncertainty v0 vt, ppo:MODEL.zip, ppo:II",
    )
    parser.add_argument(
        "--domain",
        default="II",
        help="I, II, III, a map file or a generated building procedural:KIND:SEED",
    )
    parser.add_argument("--seed", type=int, default=0, help="the episode (evaluate.py's seed)")
    parser.add_argument("--robots", type=int, default=1, help="robots in the building (a fleet)")
    cli.add_episode_world(parser)
    cli.add_observation_model(parser)
    cli.add_world_options(parser)
    cli.add_env_version(parser)
    parser.add_argument(
        "--out",
        type=Path,
        default=None,
        help="the HTML file (default: replay_<policy>_<domain>_<inflow>_seed<S>.html here)",
    )
    return parser.parse_args(argv)


def main(argv: list[str] | None = None, prog: str = PROG) -> int:
    """Record the episode and write its page; return the exit code (``prog``: the command's
    name in its messages)."""
    args = parse_args(argv, prog)
    try:
        domain = cli.check_domain(args.domain)  # the name episode keys carry: "ii" is "II"
        key = EpisodeKey(args.policy, domain.name, float(args.inflow), args.seed)
        out = args.out or Path(f"replay_{replay_name(key)}")
        if args.seed < 0:
            raise cli.ArgumentError(f"argument --seed: must be >= 0, got {args.seed}")
        if out.is_dir():
            raise cli.ArgumentError(f"argument --out: {out} is a folder; name the HTML file")
        cli.check_out(out.parent if str(out.parent) else Path("."))
        world = cli.check_world(
            args.env_version,
            duration=args.duration,
            kappa=args.kappa,
            inflow=key.inflow,
            observation_model=args.observation_model,
            **cli.world_options(args),
        )
        config = SweepConfig(
            policies=(key.policy,),
            domains=(domain,),
            inflows=(key.inflow,),
            seeds=key.seed + 1,
            world=world,
            robots=args.robots,
        )
        validate_robots(config)
        with jit.compile_notice():
            recording, metrics = record_key(key, config)
        path = write_replay(recording, out)
    except (cli.ArgumentError, ValueError, OSError) as exc:
        print(f"{cli.command_name(prog)}: error: {exc}", file=sys.stderr)
        return 2
    size = path.stat().st_size / 1e6
    print(
        f"{path} ({size:.2f} MB): {len(recording.steps)} frames, saved "
        f"{metrics['saved_time']:.1f} s, guided {metrics['guided']}; open it in a browser"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main(prog="python -m harness.replay"))
