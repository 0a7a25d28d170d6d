"""What a training run depends on: its settings (the world ``Config`` among them) and its
hyperparameters, read from an RL Zoo style YAML file and checked before any work."""

from __future__ import annotations

import inspect
from dataclasses import dataclass, field, fields
from functools import cached_property
from pathlib import Path
from typing import Any

import yaml

from agents.algorithms import ALGOS
from guide_env.config import Config
from guide_env.domain import Domain, parse_domain
from guide_env.versions import LATEST, env_id, version_of, version_overrides
from guide_env.world import MAX_ROBOTS

HYPERPARAMS_DIR = Path(__file__).resolve().parent / "hyperparams"
# the run's own settings (environments, budget, evaluation, warm start) and their defaults;
# every other key of a hyperparameter table goes to the algorithm
RUN_DEFAULTS = {
    "n_envs": 2,
    "vec_env": "native",
    "n_timesteps": 100_000,
    "reward_scale": 1.0,
    "eval_freq": 10_000,
    "n_eval_episodes": 10,
    "checkpoint_freq": 10_000,
    "warm_start_episodes": 0,
    "warm_start_epochs": 20,
    "warm_start_tau": 20.0,
    "warm_start_threshold": 0.0,
}
# how the training environments are stepped: the native vector env (agents/vec_env.py), one
# process per env (SubprocVecEnv) or all in this process, one after the other (DummyVecEnv)
VEC_ENVS = ("native", "subproc", "dummy")
TRAINING_POOL = 50  # maps in a family's training pool (all kept in memory while training)
# the keys of run_config.json's settings that copy world fields, which its world_config holds too
RUN_WORLD_COPIES: tuple[str, ...] = ("inflow", "kappa", "config")


class TrainError(ValueError):
    """A run cannot start: a bad setting, hyperparameter file or a conflicting run folder."""


@dataclass(frozen=True)
class TrainSettings:
    """What a training run depends on. ``world`` is the world ``Config`` trained in (its
    ``inflow``, ``kappa``, ``duration``, ...); ``timesteps`` and ``n_envs`` override the
    hyperparameter file's ``n_timesteps`` and ``n_envs``."""

    domain: str = "II"
    algo: str = "maskable_ppo"
    timesteps: int | None = None
    n_envs: int | None = None
    vec_env: str | None = None  # one of VEC_ENVS (the file's ``vec_env``; default native)
    seed: int = 0
    hyperparams: str | None = None  # a YAML file; default: agents/hyperparams/<algo>.yml
    world: Config = field(default_factory=Config)
    pool: int = TRAINING_POOL  # a family's (``procedural:KIND``) training pool: its maps
    pool_seed: int = 1  # and which pool (evaluate.py runs a family's pool 0: held out)
    robots: int = 1  # > 1: one policy shared by a fleet's robots (agents/fleet_vec_env.py)

    @cached_property
    def parsed_domain(self) -> Domain:
        """``domain`` parsed (a malformed ``procedural:`` name raises ValueError)."""
        return parse_domain(self.domain)

    def family(self) -> str | None:
        """The building kind if ``domain`` names a family of generated buildings
        (``procedural:KIND``: training draws each episode's map from a pool), else None."""
        return self.parsed_domain.kind if self.parsed_domain.is_family else None

    def env_id(self) -> str:
        """The registered id of the run's environments, at the version its world runs (the
        newest if its world is no version's)."""
        return env_id(self.parsed_domain.env_name, version_of(self.world) or LATEST)

    def env_kwargs(self) -> dict[str, Any]:
        """What ``gym.make(self.env_id(), ...)`` takes for this run's environments: the world
        (with its own version fields over the id's) and its map or pool."""
        kwargs: dict[str, Any] = {"config": self.world, **version_overrides(self.world)}
        if self.family():
            kwargs.update(kind=self.family(), pool=self.pool, seed=self.pool_seed)
        elif self.parsed_domain.builtin is None:
            kwargs["domain"] = self.parsed_domain
        return kwargs

    def saved(self) -> dict[str, Any]:
        """The settings as ``run_config.json`` holds them, without ``timesteps`` (a resumed run
        may train for longer). The world is its ``inflow``, ``kappa`` and, as ``config``, its
        other fields off their defaults: as earlier runs wrote it, beside the full
        ``world_config``."""
        out = {f.name: getattr(self, f.name) for f in fields(self)}
        del out["timesteps"], out["world"]
        if not self.family():  # one map: no pool (and the settings as runs before pools saved)
            del out["pool"], out["pool_seed"]
        if self.robots == 1:  # one robot: the settings as runs before fleets saved them
            del out["robots"]
        world, defaults = self.world.to_dict(), Config().to_dict()
        out["inflow"], out["kappa"] = world.pop("inflow"), world.pop("kappa")
        out["config"] = {k: v for k, v in world.items() if v != defaults[k]}
        return out


def load_hyperparams(settings: TrainSettings) -> dict[str, Any]:
    """The run's hyperparameters: the file's entry for the environment id (or ``default``),
    every key checked against the algorithm, then ``timesteps``/``n_envs`` applied."""
    if settings.algo not in ALGOS:
        raise TrainError(f"--algo must be one of {', '.join(ALGOS)}, got {settings.algo!r}")
    path = Path(settings.hyperparams or HYPERPARAMS_DIR / f"{settings.algo}.yml")
    try:
        table = yaml.safe_load(path.read_text())
    except (OSError, yaml.YAMLError) as exc:
        raise TrainError(f"cannot read hyperparameters {path}: {exc}") from exc
    if not isinstance(table, dict):
        raise TrainError(f"{path}: expected a mapping of environment ids to hyperparameters")
    key = settings.env_id() if settings.env_id() in table else "default"
    if not isinstance(table.get(key), dict):
        raise TrainError(f"{path}: no entry for {settings.env_id()!r} and no 'default' entry")
    params = {**RUN_DEFAULTS, **table[key]}
    algo_cls = ALGOS[settings.algo][0]
    accepted = set(inspect.signature(algo_cls.__init__).parameters) - {"self", "env"}
    for name in params:
        if name not in RUN_DEFAULTS and name not in accepted:
            raise TrainError(
                f"{path}: entry {key!r} has unknown hyperparameter {name!r} "
                f"({settings.algo} takes: {', '.join(sorted(accepted))})"
            )
    policy = params.get("policy", "SlotPolicy")
    if policy not in ("SlotPolicy", "MlpPolicy"):
        raise TrainError(f"{path}: policy must be SlotPolicy or MlpPolicy, not {policy!r}")
    if policy != "SlotPolicy" and params["warm_start_episodes"]:
        raise TrainError(f"{path}: a warm start (warm_start_episodes) needs policy SlotPolicy")
    for name, value in (("n_timesteps", settings.timesteps), ("n_envs", settings.n_envs)):
        if value is not None:
            params[name] = int(value)
    if settings.vec_env is not None:
        params["vec_env"] = settings.vec_env
    _check_pool(settings)
    _check_values(params, path)
    _check_robots(settings, params["vec_env"])
    return params


def _check_robots(settings: TrainSettings, vec_env: str) -> None:
    robots = settings.robots
    if isinstance(robots, bool) or not isinstance(robots, int) or not 1 <= robots <= MAX_ROBOTS:
        raise TrainError(
            f"argument --robots: must be an integer in [1, {MAX_ROBOTS}], got {robots!r}"
        )
    if robots == 1:
        return
    if settings.family():
        raise TrainError(
            f"argument --robots: fleets train on one map, not a family ({settings.domain!r})"
        )
    if vec_env != "native":
        raise TrainError(
            f"argument --vec-env: a fleet ({robots} robots) steps its worlds in this process, "
            f"so vec_env {vec_env} does not apply"
        )


def _check_values(params: dict[str, Any], path: Path) -> None:
    """The environment keys' types and ranges."""
    if params["vec_env"] not in VEC_ENVS:
        raise TrainError(f"vec_env must be one of {', '.join(VEC_ENVS)}, got {params['vec_env']!r}")
    for name in (
        "n_timesteps",
        "n_envs",
        "eval_freq",
        "n_eval_episodes",
        "checkpoint_freq",
        "warm_start_epochs",
        "warm_start_episodes",
    ):
        least = 0 if name == "warm_start_episodes" else 1  # 0 episodes: no warm start
        value = params[name]
        if isinstance(value, bool) or not isinstance(value, int) or value < least:
            raise TrainError(f"{name} must be an integer >= {least}, got {value!r}")
    for name in ("warm_start_tau", "warm_start_threshold"):
        if isinstance(params[name], bool) or not isinstance(params[name], int | float):
            raise TrainError(f"{path}: {name} must be a number of seconds, got {params[name]!r}")
    if not params["warm_start_tau"] > 0:
        raise TrainError(f"{path}: warm_start_tau must be > 0 s, got {params['warm_start_tau']!r}")


def _check_pool(settings: TrainSettings) -> None:
    if not settings.family():
        if (settings.pool, settings.pool_seed) != (TRAINING_POOL, 1):
            raise TrainError(
                f"--pool and --pool-seed are for a family of generated buildings "
                f"(--domain procedural:KIND), not {settings.domain!r}"
            )
        return
    for name in ("pool", "pool_seed"):
        value, least = getattr(settings, name), 1 if name == "pool" else 0
        if isinstance(value, bool) or not isinstance(value, int) or value < least:
            raise TrainError(
                f"--{name.replace('_', '-')} must be an integer >= {least}, got {value!r}"
            )
