"""Datasets for offline RL: a policy's episodes as a Minari dataset.

    guideinit dataset --policy vt --domain III --episodes 100 --out DIR

runs the policy (any registered agent: the scripted ones or ``ppo:...``) on the Gymnasium env of
the domain, episodes ``0 .. N-1`` (``evaluate.py``'s seeds, the same episodes), and records
every decision as Minari's episode buffers: the flat observation, the discrete action,
the reward and the episode's end, and as infos the action mask and the reward's two terms. The
dataset is written below ``DIR`` (Minari's ``MINARI_DATASETS_PATH``) and named by Minari's
convention, ``guideinit/<env>/<policy>-v<version>``, the env with its own version: for example
``guideinit/DomainIII-v1/vt-v0``. ``minari.load_dataset`` reads it with ``MINARI_DATASETS_PATH``
set to ``DIR``; its ``recover_environment()`` builds the env it was recorded in.
"""

from __future__ import annotations

import argparse
import os
import re
import sys
import warnings
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import numpy as np

from guide_env.versions import LATEST, env_id
from harness import cli

PROG = "guideinit dataset"


def dataset_id(env: str, name: str, version: int = 0) -> str:
    """Minari's name for a dataset on an env: ``guideinit/<env>/<name>-v<version>`` (``env``, an
    env id, without its ``GuideInit-`` prefix; ``name``, a policy's say, made name-safe)."""
    safe = re.sub(r"[^\w-]+", "_", name).strip("_")
    return f"guideinit/{env.removeprefix('GuideInit-')}/{safe}-v{version}"


def env_id_for(domain: str, version: str = LATEST) -> tuple[str, dict[str, Any]]:
    """The registered env id for ``domain`` and the keywords that name its map."""
    named = cli.check_domain(domain)
    if named.builtin is not None:
        return env_id(f"Domain{named.builtin}", version), {}
    return env_id("Custom", version), {"domain": named.name}


def step_infos(info: dict[str, Any]) -> dict[str, Any]:
    """The infos a dataset keeps of one step (or reset), of one fixed structure as Minari needs:
    the action mask, the reward's two terms and whether the action was ignored."""
    terms = info.get("reward_terms", {})
    return {
        "action_mask": np.asarray(info["action_mask"], dtype=np.int8),
        "saved_time": float(terms.get("saved_time", 0.0)),
        "deployment_cost": float(terms.get("deployment_cost", 0.0)),
        "invalid_action": bool(info.get("invalid_action", False)),
    }


def record_episode(env: Any, agent: Any, seed: int, index: int) -> Any:
    """Episode ``seed`` of ``agent`` on ``env`` (a GuideInit Gymnasium env) as Minari's
    ``EpisodeBuffer``: what the env returned at its reset and at every step."""
    from minari.data_collector.episode_buffer import EpisodeBuffer

    base = env.unwrapped
    options = {"episode_seed": seed}
    obs, info = env.reset(seed=seed, options=options)
    agent.reset(seed)
    observations, actions, rewards, ends, cuts = [obs], [], [], [], []
    infos = [step_infos(info)]
    done = False
    while not done:
        view = base.world.view(0)
        action = base.codec.action_of(agent.act(view), view)
        obs, reward, terminated, truncated, info = env.step(action)
        done = terminated or truncated
        observations.append(obs)
        actions.append(np.int64(action))
        rewards.append(float(reward))
        ends.append(bool(terminated))
        cuts.append(bool(truncated))
        infos.append(step_infos(info))
    return EpisodeBuffer(
        id=index,
        seed=seed,
        options=options,
        observations=observations,
        actions=actions,
        rewards=rewards,
        terminations=ends,
        truncations=cuts,
        infos={key: [i[key] for i in infos] for key in infos[0]},
    )


def write_dataset(
    policy: str,
    domain: str,
    episodes: int,
    out: Path,
    world: dict[str, Any] | None = None,
    version: str = LATEST,
    progress: bool = True,
    author: str = "GuideInit",
    name: str | None = None,
    dataset_version: int = 0,
) -> Any:
    """Record ``episodes`` episodes of ``policy`` on ``domain`` into a Minari dataset below
    ``out`` (``author``: who made it; ``name`` and ``dataset_version``: its id's, by default the
    policy's and 0); returns the dataset (``MinariDataset``)."""
    import gymnasium as gym
    import minari
    from tqdm.auto import tqdm

    import guide_env  # registers the ids; its version names the release
    from harness import policies

    env_name, kwargs = env_id_for(domain, version)
    name = dataset_id(env_name, name or policy, dataset_version)
    env = gym.make(env_name, **kwargs, **(world or {}))
    agent = policies.make(policy, env.unwrapped.world, seed=0)
    seeds = tqdm(range(episodes), desc=f"{name}: episodes", disable=not progress)
    buffers = [record_episode(env, agent, seed, k) for k, seed in enumerate(seeds)]
    with datasets_root(out), warnings.catch_warnings():
        # the requirements name the exact release: no permalink is needed
        warnings.filterwarnings("ignore", message="`code_permalink` is set to None")
        dataset = minari.create_dataset_from_buffers(
            dataset_id=name,
            buffer=buffers,
            env=env,
            eval_env=env.spec,
            algorithm_name=policy,
            author=author,
            description=(
                f"{episodes} episodes (seeds 0-{episodes - 1}) of the GuideInit policy "
                f"{policy!r} on {env_name}{' ' + str(kwargs) if kwargs else ''}; infos: the action "
                "mask, the reward's terms saved_time and deployment_cost, invalid_action"
            ),
            requirements=[f"guideinit=={guide_env.__version__}"],
        )
    env.close()
    return dataset


@contextmanager
def datasets_root(folder: Path) -> Iterator[None]:
    """Minari's datasets folder (``MINARI_DATASETS_PATH``) set to ``folder`` within the block."""
    before = os.environ.get("MINARI_DATASETS_PATH")
    os.environ["MINARI_DATASETS_PATH"] = str(folder)
    try:
        yield
    finally:
        if before is None:
            del os.environ["MINARI_DATASETS_PATH"]
        else:
            os.environ["MINARI_DATASETS_PATH"] = before


def parse_args(argv: list[str] | None, prog: str = PROG) -> argparse.Namespace:
    parser = argparse.ArgumentParser(prog=prog, description=__doc__.splitlines()[0])
    parser.add_argument("--policy", default="vt", help="an agent name (default vt)")
    parser.add_argument("--domain", default="II", help="I, II, III or a map file (default II)")
    parser.add_argument("--episodes", type=int, default=100, help="episodes 0..N-1 (default 100)")
    cli.add_episode_world(parser)
    parser.add_argument("--out", type=Path, required=True, help="the datasets' root folder")
    parser.add_argument("--author", default="GuideInit", help="who made the dataset")
    parser.add_argument(
        "--name",
        help="the dataset's name in its id (default: the policy's); one per world options",
    )
    parser.add_argument("--dataset-version", type=int, default=0, help="its id's version")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")
    cli.add_world_options(parser)
    cli.add_env_version(parser)
    return parser.parse_args(argv)


def main(argv: list[str] | None = None, prog: str = PROG) -> int:
    """Write the dataset; return the exit code (``prog``: the command's name in its messages)."""
    args = parse_args(argv, prog)
    try:
        import minari  # noqa: F401
    except ImportError:
        print(
            f"{prog}: error: minari is not installed: pip install 'guideinit[rl]'", file=sys.stderr
        )
        return 2
    try:
        if args.dataset_version < 0:
            raise cli.ArgumentError(
                f"argument --dataset-version: must be >= 0, got {args.dataset_version}"
            )
        if not 1 <= args.episodes <= 100_000:
            raise cli.ArgumentError(
                f"argument --episodes: must be in [1, 100000], got {args.episodes}"
            )
        cli.check_out(args.out)
        world = {"inflow": args.inflow, "duration": args.duration, "kappa": args.kappa}
        world.update(cli.world_options(args))
        cli.check_world(args.env_version, **world)
        dataset = write_dataset(
            args.policy,
            args.domain,
            args.episodes,
            args.out,
            world,
            args.env_version,
            progress=not args.no_progress,
            author=args.author,
            name=args.name,
            dataset_version=args.dataset_version,
        )
    except (cli.ArgumentError, ValueError, OSError) as exc:
        print(f"{cli.command_name(prog)}: error: {exc}", file=sys.stderr)
        return 2
    spec = dataset.spec
    print(
        f"{spec.dataset_id}: {spec.total_episodes} episodes, {spec.total_steps} steps in "
        f"{args.out}; load it with MINARI_DATASETS_PATH={args.out} and "
        f"minari.load_dataset({spec.dataset_id!r})"
    )
    return 0
