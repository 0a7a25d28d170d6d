"""Training learned initiators with Stable-Baselines3: what ``train.py`` runs.

A run lives in one folder::

    run_config.json        the exact settings, hyperparameters and versions of the run
    checkpoints/           model_<timesteps>_steps.zip, every ``checkpoint_freq`` timesteps
    best_model.zip         the best model on the validation episodes so far
    final_model.zip        the model when training ended
    evaluations.npz        every periodic evaluation (SB3's EvalCallback format)
    references.json        scripted policies on the same validation episodes
    learning_curve.png     validation return against timesteps, with the references
    warm_start.json        the warm start's fit (when the run has one; agents/warmstart.py)
    tb/                    TensorBoard logs

Starting a run in a folder that holds checkpoints resumes from the latest one, provided the
settings match (the total ``timesteps`` may grow, to train longer). See :mod:`agents.seeds`
for which episodes are trained on, validated on and kept for benchmarking;
:mod:`agents.settings` for the settings and hyperparameters, :mod:`agents.run_folder` for the
folder's configuration, checkpoints and evaluations.
"""

from __future__ import annotations

import itertools
import json
import logging
import sys
import warnings
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import gymnasium as gym
import numba
import numpy as np
import torch as th
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.callbacks import BaseCallback, CheckpointCallback, EvalCallback
from stable_baselines3.common.monitor import Monitor
from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv, VecEnv, VecMonitor
from tqdm import tqdm

import baselines
from agents.algorithms import ALGOS, DescribedMaskablePPO, DescribedPPO
from agents.curves import save_curves
from agents.fleet_vec_env import fleet_vec_env
from agents.run_folder import (
    evaluate_now,
    latest_checkpoint,
    prepare,
    restore_evaluations,
    run_config,
)
from agents.seeds import training_seeds, validation_seeds
from agents.settings import (
    HYPERPARAMS_DIR,
    RUN_DEFAULTS,
    TrainError,
    TrainSettings,
    load_hyperparams,
)
from agents.vec_env import NativeVecEnv
from agents.warmstart import warm_start
from agents.worlds import EpisodeWorlds
from agents.wrappers import ChoicesOnly, EpisodeSeeds
from guide_env.config import ConfigError
from guide_env.envs.generated import ProceduralVectorEnv
from guide_env.envs.vector import SAME_STEP, GuidanceVectorEnv

__all__ = [
    "ALGOS",
    "HYPERPARAMS_DIR",
    "DescribedMaskablePPO",
    "DescribedPPO",
    "EnvFactory",
    "TimestepBar",
    "TrainError",
    "TrainSettings",
    "latest_checkpoint",
    "load_hyperparams",
    "planned_timesteps",
    "reference_returns",
    "train",
]

WARM_START_RANK = 2**20  # the warm start's own training-seed stream, apart from every env rank
REFERENCE_POLICIES = ("keep", "now", "uncertainty")
MAX_SEED = 2**32 - 1  # numpy's legacy seeding, which SB3 uses, takes no more
MAX_EVAL_ENVS = 64  # the native evaluation's envs at most: one per validation episode
LOG = logging.getLogger(__name__)


@dataclass(frozen=True)
class EnvFactory:
    """Builds one training or validation environment (picklable, for SubprocVecEnv)."""

    settings: TrainSettings
    reward_scale: float
    rank: int = 0
    start_step: int = 0
    validation: int = 0  # > 0: cycle through this many validation episodes

    def seeds(self) -> Iterator[int]:
        if self.validation:
            return itertools.cycle(validation_seeds(self.validation))
        return training_seeds(self.settings.seed, self.rank, self.start_step)

    def __call__(self) -> gym.Env:
        # A training crowd is a few dozen pedestrians: numba's parallel loops only spin there.
        numba.set_num_threads(1)
        env = gym.make(self.settings.env_id(), **self.settings.env_kwargs())
        env = EpisodeSeeds(env, self.seeds())
        return Monitor(ChoicesOnly(env, reward_scale=self.reward_scale))


def reference_returns(settings: TrainSettings, n_episodes: int) -> dict[str, float]:
    """Mean return (net value, s) of the scripted reference policies on the validation
    episodes, per robot of the fleet (one agent of the policy each): the lines a learning
    curve should rise above."""
    worlds = EpisodeWorlds(settings, settings.robots)
    out = {}
    for name in REFERENCE_POLICIES:
        runs = []
        for s in validation_seeds(n_episodes):
            world = worlds(s)[0]
            agents = [baselines.make(name, world, robot=r) for r in range(settings.robots)]
            runs.append(baselines.run_episode(world, agents, s))
        out[name] = float(np.mean([r["net_value"] for r in runs])) / settings.robots
    return out


def train(settings: TrainSettings, out: Path, progress_bar: bool = True) -> Path:
    """Train (or resume) a run in ``out``; returns the best model's path. Sets torch and
    numba (for the environments) to one thread in this process: faster for these sizes."""
    params, map_hash = _open_run(settings, out)
    checkpoint = latest_checkpoint(out)
    start = checkpoint[1] if checkpoint else 0
    factories = [
        EnvFactory(settings, params["reward_scale"], rank=i, start_step=start)
        for i in range(params["n_envs"])
    ]
    venv, eval_env = _vec_envs(settings, params, factories)
    try:
        if checkpoint:
            # SB3's loader unpickles: fine for the run's own checkpoints, never for others'
            model = ALGOS[settings.algo][0].load(
                checkpoint[0], env=venv, device="cpu", tensorboard_log=str(out / "tb")
            )
            model.map_hash = map_hash
        else:
            model = _new_model(settings, params, venv, factories[0], out, map_hash, progress_bar)
        # the probe and the warm start's envs took one thread; a fleet's worlds step one by one
        if params["vec_env"] == "native" and settings.robots == 1:
            numba.set_num_threads(numba.config.NUMBA_NUM_THREADS)
        checkpoints, evaluation = _callbacks(settings, params, eval_env, out, start)
        if not evaluation.evaluations_timesteps:  # the curve's first point: before any update
            evaluate_now(model, evaluation, eval_env, out)
        if params["n_timesteps"] > model.num_timesteps:
            callbacks: list[BaseCallback] = [checkpoints, evaluation]
            _learn(
                model,
                settings,
                params["n_timesteps"],
                callbacks,
                out,
                progress_bar,
                resumed=checkpoint is not None,
            )
        model.save(out / "checkpoints" / f"model_{model.num_timesteps}_steps.zip")
        model.save(out / "final_model.zip")
        if evaluation.evaluations_timesteps[-1:] != [model.num_timesteps]:  # the last point
            evaluate_now(model, evaluation, eval_env, out)
    finally:
        venv.close()
        eval_env.close()
    save_curves([out], out / "learning_curve.png")
    return out / "best_model.zip"


def _vec_envs(
    settings: TrainSettings, params: dict[str, Any], factories: list[EnvFactory]
) -> tuple[VecEnv, VecEnv]:
    """The training environments as the run's ``vec_env`` steps them, and the evaluation's.
    The native vector env steps every env in one compiled call per decision, on numba's threads;
    SubprocVecEnv steps them in parallel processes, DummyVecEnv one after the other. Whichever
    steps the training, the evaluation is native: it spreads the validation episodes over as
    many envs as divide their number (up to :data:`MAX_EVAL_ENVS`: one each, for the shipped
    50), so that every evaluation runs each of them once, all of them in one compiled call per
    decision (several times faster than one env taking them in turn)."""
    scale, n_eval = params["reward_scale"], params["n_eval_episodes"]
    if params["vec_env"] == "native":  # a fleet's too
        train_env: VecEnv = native_vec_env(settings, scale, [f.seeds() for f in factories])
    elif params["vec_env"] == "subproc" and len(factories) > 1:
        train_env = SubprocVecEnv(factories, start_method="spawn")
    else:
        train_env = DummyVecEnv(factories)
    k = max(d for d in range(1, min(MAX_EVAL_ENVS, n_eval) + 1) if n_eval % d == 0)
    seeds = validation_seeds(n_eval)
    return train_env, native_vec_env(
        settings, scale, [itertools.cycle(seeds[i::k]) for i in range(k)]
    )


def native_vec_env(
    settings: TrainSettings, reward_scale: float, seeds: list[Iterator[int]]
) -> VecEnv:
    """The learning problem of :class:`EnvFactory`'s environments, one per seed stream, in one
    native vector env, or for a fleet one world of its robots per stream (with SB3's episode
    statistics)."""
    kwargs = {"choices_only": True, "autoreset_mode": SAME_STEP, "episode_seeds": seeds}
    if settings.robots > 1:
        return VecMonitor(fleet_vec_env(settings, reward_scale, seeds))
    if settings.family():  # a pool of generated maps: each world draws its own
        venv: GuidanceVectorEnv = ProceduralVectorEnv(len(seeds), **kwargs, **settings.env_kwargs())
    else:
        venv = GuidanceVectorEnv(
            len(seeds), settings.parsed_domain, **kwargs, config=settings.world
        )
    return VecMonitor(NativeVecEnv(venv, reward_scale))


def _open_run(settings: TrainSettings, out: Path) -> tuple[dict[str, Any], str]:
    """Check the settings, create or check the run folder, and note the reference policies'
    returns there; returns the hyperparameters and the training map's hash."""
    seed = settings.seed
    if isinstance(seed, bool) or not isinstance(seed, int) or not 0 <= seed <= MAX_SEED:
        raise TrainError(f"argument --seed: must be an integer in [0, 2**32 - 1], got {seed!r}")
    params = load_hyperparams(settings)
    # Small networks: with an environment per process, more threads cost more than they give;
    # the native vector env and the updates take turns, and each has every core.
    th.set_num_threads(numba.config.NUMBA_NUM_THREADS if params["vec_env"] == "native" else 1)
    try:
        saved = run_config(settings, params)
    except ConfigError as exc:
        raise TrainError(str(exc)) from exc
    except (ValueError, OSError) as exc:  # MapError is a ValueError
        raise TrainError(f"domain {settings.domain!r} cannot be used: {exc}") from exc
    prepare(out, saved)
    refs_path = out / "references.json"
    if not refs_path.exists():
        refs = reference_returns(settings, params["n_eval_episodes"])
        refs_path.write_text(json.dumps(refs, indent=2) + "\n")
    return params, saved["map_hash"]


def _new_model(
    settings: TrainSettings,
    params: dict[str, Any],
    venv: VecEnv,
    probe: EnvFactory,
    out: Path,
    map_hash: str,
    progress_bar: bool,
) -> BaseAlgorithm:
    """A fresh model of the run's algorithm and policy, warm-started if the run has one
    (``probe`` builds an environment to size the slot policy by)."""
    algo_cls, slot_policy, _ = ALGOS[settings.algo]
    hp = {k: v for k, v in params.items() if k not in RUN_DEFAULTS}
    policy = slot_policy if hp.pop("policy", "SlotPolicy") == "SlotPolicy" else "MlpPolicy"
    kwargs = dict(hp)
    if policy is slot_policy:
        codec = probe().unwrapped.codec
        sizes = {"n_slots": codec.n_slots, "n_robot": codec.robot_size}
        kwargs["policy_kwargs"] = {**hp.get("policy_kwargs", {}), **sizes}
    model = algo_cls(
        policy, venv, seed=settings.seed, device="cpu", tensorboard_log=str(out / "tb"), **kwargs
    )
    model.map_hash = map_hash
    if params["warm_start_episodes"]:
        _warm_start(model, settings, params, out, progress_bar)
    return model


def _callbacks(
    settings: TrainSettings, params: dict[str, Any], eval_env: VecEnv, out: Path, start: int
) -> tuple[CheckpointCallback, EvalCallback]:
    """The checkpoint and evaluation callbacks, the latter holding the run's evaluations up
    to ``start`` (a resumed run's). A fleet's every robot is an environment: SB3 counts them
    all, and each validation episode is as many of its episodes."""
    n_envs = params["n_envs"] * settings.robots
    every = max(params["checkpoint_freq"] // n_envs, 1)
    checkpoints = CheckpointCallback(every, str(out / "checkpoints"), name_prefix="model")
    warnings.filterwarnings("ignore", "Training and eval env are not of the same type")
    evaluation = ALGOS[settings.algo][2](
        eval_env,
        n_eval_episodes=params["n_eval_episodes"] * settings.robots,
        eval_freq=max(params["eval_freq"] // n_envs, 1),
        log_path=str(out),
        best_model_save_path=str(out),
        deterministic=True,
        verbose=0,
    )
    restore_evaluations(evaluation, out, start)
    return checkpoints, evaluation


def _learn(
    model: BaseAlgorithm,
    settings: TrainSettings,
    total: int,
    callbacks: list[BaseCallback],
    out: Path,
    progress_bar: bool,
    resumed: bool,
) -> None:
    """Learn up to ``total`` timesteps; an interrupted run checkpoints what it learnt."""
    planned = planned_timesteps(model, total)
    if planned != total:
        LOG.warning(
            "training runs to %s timesteps, not %s: %s learns from whole rollouts of "
            "n_steps %s x %s environments",
            f"{planned:,}",
            f"{total:,}",
            settings.algo,
            f"{model.n_steps:,}",
            model.n_envs,
        )
    if progress_bar:
        callbacks = [*callbacks, TimestepBar(planned - model.num_timesteps)]
    try:
        model.learn(
            total - model.num_timesteps,
            callback=callbacks,
            progress_bar=False,
            reset_num_timesteps=not resumed,
            tb_log_name="run",
        )
    except KeyboardInterrupt:  # keep what was learnt since the last checkpoint
        model.save(out / "checkpoints" / f"model_{model.num_timesteps}_steps.zip")
        raise


def planned_timesteps(model: BaseAlgorithm, total: int) -> int:
    """The timestep count at which ``model.learn`` stops when asked to reach ``total``: PPO
    collects whole rollouts of ``n_steps`` in each environment, so it may run past ``total``."""
    start, rollout = model.num_timesteps, model.n_steps * model.n_envs
    return start + -(-(total - start) // rollout) * rollout


class TimestepBar(BaseCallback):
    """A progress bar over the timesteps learning will really run (see
    :func:`planned_timesteps`); SB3's own counts to the total asked for."""

    def __init__(self, total: int) -> None:
        super().__init__()
        self.total = total
        self.bar: tqdm | None = None

    def _on_training_start(self) -> None:
        self.bar = tqdm(total=self.total, unit="timestep", file=sys.stderr, dynamic_ncols=True)

    def _on_step(self) -> bool:
        if self.bar is not None:
            self.bar.update(self.training_env.num_envs)
        return True

    def _on_training_end(self) -> None:
        if self.bar is not None:
            self.bar.close()


def _warm_start(
    model: BaseAlgorithm,
    settings: TrainSettings,
    params: dict[str, Any],
    out: Path,
    progress_bar: bool,
) -> None:
    """Fit a fresh model's policy to hindsight labels (agents/warmstart.py) and checkpoint it
    as timestep 0, so that a resumed run does not fit it again."""
    losses = warm_start(
        model.policy,
        EnvFactory(settings, params["reward_scale"], rank=WARM_START_RANK),
        episodes=params["warm_start_episodes"],
        epochs=params["warm_start_epochs"],
        tau=params["warm_start_tau"],
        threshold=params["warm_start_threshold"],
        gamma=float(params.get("gamma", 0.99)),
        seed=settings.seed,
        progress=progress_bar,
    )
    (out / "checkpoints").mkdir(exist_ok=True)
    (out / "warm_start.json").write_text(json.dumps({"loss_per_epoch": losses}, indent=2) + "\n")
    model.save(out / "checkpoints" / "model_0_steps.zip")
