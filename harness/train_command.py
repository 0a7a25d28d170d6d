"""Train a learned guidance initiator: ``guideinit train --domain II --inflow 0.05 --out runs/ii``
(in a checkout also ``python train.py ...``).

Trains MaskablePPO (or PPO) with the slot-scoring policy of ``agents/policy.py`` on training
episodes, evaluates it periodically on held-out validation episodes, and keeps checkpoints, the
best model, TensorBoard logs (``tensorboard --logdir OUT/tb``) and a learning curve in ``--out``
(see ``agents/training.py`` for the folder's layout). Run the same command again to resume an
interrupted run from its last checkpoint. Evaluate the result beside the scripted agents with
``guideinit evaluate --policy now vt ppo:OUT/best_model.zip --domain II``. With ``--robots N``
one policy is trained for every robot of a fleet of N (:mod:`agents.fleet_vec_env`).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from agents.settings import TRAINING_POOL, VEC_ENVS
from agents.training import ALGOS, TrainError, TrainSettings, train
from guide_env.config import ConfigError
from guide_env.jit import compile_notice
from harness import cli

PROG = "guideinit train"


def parse_args(argv: list[str] | None = None, prog: str = PROG) -> argparse.Namespace:
    parser = argparse.ArgumentParser(prog=prog, description=__doc__.split("\n\n")[0])
    parser.add_argument(
        "--domain",
        default="II",
        help="I, II, III, a map file, or a family of generated buildings procedural:KIND (rooms, "
        "corridors, open), trained on a pool of its maps (default: II)",
    )
    parser.add_argument(
        "--pool",
        type=int,
        default=TRAINING_POOL,
        help=f"maps in a family's training pool (default: {TRAINING_POOL})",
    )
    parser.add_argument(
        "--pool-seed",
        type=int,
        default=1,
        help="which pool of the family (default: 1; evaluate.py runs pool 0, never trained on)",
    )
    parser.add_argument("--inflow", type=float, default=0.05, help="arrivals per second")
    parser.add_argument("--algo", choices=list(ALGOS), default="maskable_ppo")
    parser.add_argument(
        "--timesteps", type=int, help="decisions with a choice to train on (default: the file's)"
    )
    parser.add_argument(
        "--inflow-max",
        type=float,
        help="with it, each episode's inflow is drawn "
        "uniformly from [--inflow, --inflow-max] (default: every one at --inflow)",
    )
    parser.add_argument("--n-envs", type=int, help="parallel environments (default: the file's)")
    parser.add_argument(
        "--vec-env",
        choices=list(VEC_ENVS),
        help="native: every environment in one compiled call per decision (default); subproc: "
        "one process per environment; dummy: all in this process, one after the other",
    )
    parser.add_argument(
        "--robots",
        type=int,
        default=1,
        help="robots in each world: more than 1 trains one policy shared by every robot of a "
        "fleet, each rewarded for its own services (default: 1)",
    )
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--kappa", type=float, default=0.0, help="cost of robot deployed time")
    cli.add_world_options(parser)
    parser.add_argument("--hyperparams", help="YAML file (default: agents/hyperparams/<algo>.yml)")
    parser.add_argument("--duration", type=float, help="episode length [s] (default: 1000)")
    parser.add_argument("--out", required=True, type=Path, help="run folder (resumed if it exists)")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")
    cli.add_env_version(parser)
    return parser.parse_args(argv)


def main(argv: list[str] | None = None, prog: str = PROG) -> int:
    """Train (or resume) a run; return the exit code (``prog``: the command's name in its
    messages)."""
    args = parse_args(argv, prog)
    world = {"inflow": args.inflow, "kappa": args.kappa, **cli.world_options(args)}
    if args.duration is not None:
        world["duration"] = args.duration
    if args.inflow_max is not None:
        world["inflow_max"] = args.inflow_max
    try:
        cli.check_out(args.out)  # the cheap checks first: nothing is built for a bad argument
        cli.check_domain(args.domain)
        settings = TrainSettings(
            domain=args.domain,
            algo=args.algo,
            timesteps=args.timesteps,
            n_envs=args.n_envs,
            vec_env=args.vec_env,
            seed=args.seed,
            hyperparams=args.hyperparams,
            world=cli.check_world(args.env_version, **world),
            pool=args.pool,
            pool_seed=args.pool_seed,
            robots=args.robots,
        )
        with compile_notice():
            best = train(settings, args.out, progress_bar=not args.no_progress)
    except (cli.ArgumentError, TrainError, ConfigError) as exc:
        print(f"{cli.command_name(prog)}: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"\ninterrupted: run the same command to resume from {args.out}", file=sys.stderr)
        return 130
    print(f"best model: {best}")
    maps = " --maps 30" if settings.family() else ""
    fleet = f" --robots {args.robots}" if args.robots != 1 else ""
    same = f"{maps}{fleet}{cli.world_arguments(args)}"  # in the world it was trained in
    evaluate = "python evaluate.py" if prog.endswith(".py") else "guideinit evaluate"
    print(f"evaluate it: {evaluate} --policy now ppo:{best} --domain {args.domain}{same}")
    return 0
