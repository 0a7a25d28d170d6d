"""The native vector environment: N worlds of one map stepped together.

``gym.make_vec("GuideInit-DomainII-v1", num_envs=16)`` builds it (the registry's
``vector_entry_point``). Every world is the one
:class:`~guide_env.envs.single.GuidanceInitiationEnv` runs, and each decision advances all of them
in one compiled call that spreads the worlds over numba's threads; worlds share nothing, so env
``i`` seeded ``s`` runs exactly the episodes a single env seeded ``s`` runs, whatever N and the
thread count.
"""

from __future__ import annotations

import os
from collections.abc import Iterator, Sequence
from typing import Any, ClassVar

import numpy as np
from gymnasium.utils import seeding
from gymnasium.vector import VectorEnv
from gymnasium.vector.utils import batch_space

from guide_env.build import build_world, world_config
from guide_env.config import Config, ConfigError
from guide_env.domain import Domain
from guide_env.envs.codec import ObservationCodec
from guide_env.envs.rendering import Screens
from guide_env.envs.reset_options import episode_seed
from guide_env.envs.single import choice_step_info
from guide_env.episode_kernel import advance_worlds
from guide_env.jit import CompiledList, chunks_of
from guide_env.maps.model import MapSpec
from guide_env.view import RobotView
from guide_env.world import DEFAULT_SLOTS, Action, GuidanceWorld, Outcome

try:  # Gymnasium 1.1 and later name the modes; 1.0 knows next-step autoreset only
    from gymnasium.vector import AutoresetMode

    NEXT_STEP, SAME_STEP = AutoresetMode.NEXT_STEP, AutoresetMode.SAME_STEP
except ImportError:  # pragma: no cover - Gymnasium 1.0
    NEXT_STEP, SAME_STEP = "NextStep", "SameStep"
AUTORESET_MODES = {"NextStep": NEXT_STEP, "SameStep": SAME_STEP}  # as Gymnasium names them


class GuidanceVectorEnv(VectorEnv):
    """``num_envs`` copies of the guidance environment (same map and config), as one
    :class:`gymnasium.vector.VectorEnv`.

    Observations, actions, rewards and episode ends are those of
    :class:`~guide_env.envs.single.GuidanceInitiationEnv`, batched. Autoreset follows Gymnasium's
    next-step mode by default (the step after an episode ends resets that env: reward 0, not
    terminated, its info the reset's); ``autoreset_mode=AutoresetMode.SAME_STEP`` (or
    ``"SameStep"``) resets at once and puts
    the last observation and info in ``info["final_obs"]`` and ``info["final_info"]``.

    ``reset(seed=s)`` seeds env ``i`` with ``s + i`` (a list gives each its own), as
    Gymnasium's ``SyncVectorEnv`` does; ``options={"episode_seed": e}`` runs episode ``e`` in
    every env, or ``e[i]`` in env ``i`` for a list. ``episode_seeds`` (one iterator per env)
    chooses every episode, autoresets included, as the training streams do. Info values are
    arrays over the envs, each with its ``"_key"`` mask: ``action_mask`` (``int8``),
    ``invalid_action``, ``reward_terms``, ``skipped_decisions`` (``choices_only``), and
    ``episode_seed`` at a reset and ``metrics`` at an episode's end. ``action_masks()`` is the
    batched mask as bools.
    """

    metadata: ClassVar[dict[str, Any]] = {
        "render_modes": ["rgb_array"],
        "render_fps": 4,
        "autoreset_mode": NEXT_STEP,
    }

    def __init__(
        self,
        num_envs: int = 1,
        domain: str | os.PathLike[str] | Domain | MapSpec | None = "II",
        render_mode: str | None = None,
        n_slots: int = DEFAULT_SLOTS,
        choices_only: bool = False,
        autoreset_mode: Any = NEXT_STEP,
        episode_seeds: Sequence[Iterator[int]] | None = None,
        config: Config | None = None,
        **overrides: Any,
    ) -> None:
        if isinstance(num_envs, bool) or not isinstance(num_envs, int) or num_envs < 1:
            raise ValueError(f"num_envs must be an integer >= 1, got {num_envs!r}")
        self._screens = Screens(render_mode, self.metadata["render_modes"], 0, num_envs)
        autoreset_mode = getattr(autoreset_mode, "value", autoreset_mode)
        if autoreset_mode not in AUTORESET_MODES:
            raise ValueError(
                f"autoreset_mode must be one of {', '.join(AUTORESET_MODES)}, "
                f"got {autoreset_mode!r}"
            )
        if episode_seeds is not None and len(episode_seeds) != num_envs:
            raise ValueError(
                f"episode_seeds needs one iterator per env ({num_envs}), got {len(episode_seeds)}"
            )
        self.worlds, self.codec = self._build_worlds(
            num_envs, domain, n_slots, world_config(config, **overrides)
        )
        self.codecs = [self.codec] * num_envs  # each world's encoding (a pool's: its map's)
        self.domain, self.config = domain, self.worlds[0].config
        self.choices_only = bool(choices_only)
        self.same_step = autoreset_mode == "SameStep"
        self.metadata = {**self.metadata, "autoreset_mode": AUTORESET_MODES[autoreset_mode]}
        self.episode_seeds = list(episode_seeds) if episode_seeds is not None else None
        self.num_envs = num_envs
        self.single_observation_space = self.codec.observation_space
        self.single_action_space = self.codec.action_space
        self.observation_space = batch_space(self.single_observation_space, num_envs)
        self.action_space = batch_space(self.single_action_space, num_envs)
        self.render_mode = render_mode
        self._rngs = [seeding.np_random(None)[0] for _ in range(num_envs)]
        # each world's run_args and view_args (as plain tuples), renewed at its reset, and its
        # map's and belief's tables (shared_args)
        self._args = CompiledList()
        self._view_args = CompiledList()
        self._maps = CompiledList()
        self._beliefs = CompiledList()
        self._tables_of: list[GuidanceWorld | None] = [None] * num_envs  # whose tables those are
        self._consts = np.zeros((num_envs, self.codec.constants.size))  # each codec's constants
        self._masks = np.zeros((num_envs, self.codec.action_space.n), dtype=bool)
        self._autoreset = np.zeros(num_envs, dtype=bool)
        self._started = False

    # --- Gymnasium's API ---
    def reset(
        self, *, seed: int | Sequence[int | None] | None = None, options: dict | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        seeds = self._seeds(seed)
        options = dict(options or {})
        chosen = options.pop("episode_seed", None)
        if chosen is not None and isinstance(chosen, list | tuple | np.ndarray):
            if len(chosen) != self.num_envs:
                raise ValueError(
                    f"options['episode_seed'] needs {self.num_envs} seeds, got {len(chosen)}"
                )
            per_env = list(chosen)
        else:
            per_env = [chosen] * self.num_envs
        infos: list[dict[str, Any]] = [{} for _ in range(self.num_envs)]
        for i in range(self.num_envs):
            if seeds[i] is not None:
                self._rngs[i] = seeding.np_random(seeds[i])[0]
            opts = {**options, "episode_seed": per_env[i]} if per_env[i] is not None else options
            self._reset_world(i, opts, infos[i])
        self._autoreset[:] = False
        self._started = True
        return self._observe(infos), gather_infos(infos)

    def step(
        self, actions: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, dict[str, Any]]:
        if not self._started:
            raise RuntimeError("call reset() before step()")
        actions = np.asarray(actions)
        if actions.shape != (self.num_envs,):
            raise ValueError(f"expected {self.num_envs} actions, got shape {actions.shape}")
        n = self.num_envs
        rewards = np.zeros(n)
        terminated = np.zeros(n, dtype=bool)
        infos: list[dict[str, Any]] = [{} for _ in range(n)]
        stepping = [i for i in range(n) if not self._autoreset[i]]
        for i in range(n):
            if self._autoreset[i]:  # next-step autoreset: this step is the reset
                self._reset_world(i, None, infos[i])
        # choices only: each env runs on from its action, keeping course to its next choice
        first = self._run(stepping, {i: int(actions[i]) for i in stepping})
        skipped = {i: first[i][0] - 1 for i in stepping}
        outcomes = {i: first[i][1][1:] for i in stepping}
        if self.choices_only:
            pending = stepping
            while pending := [
                i for i in pending if not self.worlds[i].done and not self.worlds[i].has_choice()
            ]:
                for i, (ran, outs) in self._run(pending, None).items():
                    skipped[i] += ran
                    outcomes[i] += outs
        for i in stepping:
            world = self.worlds[i]
            reward, info = first[i][1][0].step_info(self.config.kappa)
            if self.choices_only:
                reward, info = choice_step_info(
                    reward, info, skipped[i], outcomes[i], self.config.kappa
                )
            rewards[i], terminated[i] = reward, world.done
            if world.done:
                info["metrics"] = world.metrics()
            infos[i] = info
            if world.done and self.same_step:  # Gymnasium's same-step autoreset
                view = world.view(0)
                info["action_mask"] = view.action_mask.astype(np.int8)
                infos[i] = {"final_obs": self.codecs[i].encode(view), "final_info": info}
                self._reset_world(i, None, infos[i])
        self._autoreset = terminated & (not self.same_step)
        obs = self._observe(infos)
        return obs, rewards, terminated, np.zeros(n, dtype=bool), gather_infos(infos)

    def action_masks(self) -> np.ndarray:
        """(num_envs, n_slots + 2) bool: each env's valid actions now (a copy)."""
        if not self._started:
            raise RuntimeError("call reset() before reading the action masks")
        return self._masks.copy()

    def views(self) -> list[RobotView]:
        """Each env's robot view, as the single env's ``view()`` gives it."""
        if not self._started:
            raise RuntimeError("call reset() before reading the robots' views")
        return [w.view(0) for w in self.worlds]

    def render(self) -> tuple[np.ndarray, ...] | None:
        frames = self._screens.draw(self.worlds, self._started)
        return None if frames is None else tuple(frames)

    def close_extras(self, **kwargs: Any) -> None:
        if hasattr(self, "_screens"):  # none if the constructor refused
            self._screens.close()

    # --- internals ---
    def _seeds(self, seed: int | Sequence[int | None] | None) -> list[int | None]:
        if seed is None:
            return [None] * self.num_envs
        if isinstance(seed, int | np.integer) and not isinstance(seed, bool):
            return [int(seed) + i for i in range(self.num_envs)]
        seeds = list(seed)
        if len(seeds) != self.num_envs:
            raise ValueError(f"expected {self.num_envs} seeds, got {len(seeds)}")
        return seeds

    def _reset_world(self, i: int, options: dict | None, infos: dict[str, Any]) -> None:
        """Start env ``i``'s next episode (as the single env's reset does); its info but the
        action mask (:meth:`_observe` adds it) is added to ``infos``."""
        if self.episode_seeds is not None and not (options and "episode_seed" in options):
            options = {**(options or {}), "episode_seed": next(self.episode_seeds[i])}
        options, extra = self._select_world(i, options)
        seed = episode_seed(self._rngs[i], options)
        world = self.worlds[i]
        world.reset(seed)
        typed_args = [
            (self._args, tuple(world.run_args)),
            (self._view_args, tuple(world.view_args)),
        ]
        if self._tables_of[i] is not world:  # a first reset, or another map's world
            shared = world.shared_args
            typed_args += [(self._maps, shared.geometry), (self._beliefs, shared.belief)]
            self._tables_of[i] = world
            self._consts[i] = self.codecs[i].constants
        for typed, args in typed_args:
            typed.put(i, args)
        info: dict[str, Any] = {"episode_seed": seed}
        if self.choices_only:
            info["skipped_decisions"] = world.advance_to_choice(until=world.n_decisions - 1)[0]
        info["metrics"] = world.metrics()
        infos.update(info, **extra)

    def _build_worlds(
        self, num_envs: int, domain: Any, n_slots: int, config: Config
    ) -> tuple[list[GuidanceWorld], ObservationCodec]:
        """The worlds (one per env, of ``domain``'s map) and their observation encoding."""
        if domain is None:
            raise ConfigError(
                "no map given: pass domain='I', 'II', 'III' or the path of a map file, e.g. "
                "gym.make_vec('GuideInit-Custom-v1', num_envs=8, domain='my_map.json')"
            )
        first = build_world(domain, 1, n_slots, config)
        worlds = [first] + [
            GuidanceWorld(first.spec, first.geometry, first.config, 1, n_slots)
            for _ in range(num_envs - 1)
        ]
        return worlds, ObservationCodec(
            first.geometry, first.config, n_slots, n_waits=first.n_waits
        )

    def _select_world(self, i: int, options: dict | None) -> tuple[dict | None, dict[str, Any]]:
        """The world env ``i``'s next episode runs in (one map here: its own); returns the
        options left for the episode and what the reset's info adds."""
        return options, {}

    def _observe(self, infos: list[dict[str, Any]]) -> np.ndarray:
        """Every env's observation now, in one call; their masks go to ``infos`` as the
        single env's ``action_mask`` (int8) and are kept for :meth:`action_masks`."""
        obs = np.empty(self.observation_space.shape, dtype=np.float32)
        self.codec.encode_worlds(self.worlds, self._view_args.items, self._consts, obs, self._masks)
        as_int8 = self._masks.astype(np.int8)
        for info, mask in zip(infos, as_int8, strict=True):
            info["action_mask"] = mask
        return obs

    def _run(
        self, envs: list[int], actions: dict[int, int] | None
    ) -> dict[int, tuple[int, list[Outcome]]]:
        """One kernel call for ``envs``: each takes its action (``None``: keep course to a
        choice) and runs. Per env, the decisions run and the outcomes of the first and of the
        later ones with something in them (:meth:`GuidanceWorld.finish`)."""
        n = self.num_envs
        t0 = np.zeros(n, dtype=np.int64)
        limit = np.zeros(n, dtype=np.int64)
        seek = np.zeros(n, dtype=bool)
        final = np.zeros(n, dtype=bool)
        spd = stand = pause = 0
        for i in envs:
            world = self.worlds[i]
            most = world.n_decisions - world.decision if self.choices_only else 1
            keep = actions is None
            action = Action.keep() if keep else self.codec.decode(actions[i], world.slots)
            plan = world.begin([action], most)  # its world is this env's self._args[i]
            t0[i], limit[i], seek[i], final[i] = plan.t0, plan.max_decisions, plan.seek, plan.final
            spd, stand, pause = plan.n_steps, plan.stand_steps, plan.pause_steps  # one config:
            # the same for every world
        ran = np.zeros(n, dtype=np.int64)
        overflow = np.zeros(n, dtype=np.int64)
        params = self.worlds[0].shared_args.params  # one config: the same for every world
        with chunks_of(1):  # a world at a time (see advance_worlds)
            advance_worlds(
                self._maps.items,
                params,
                self._beliefs.items,
                self._args.items,
                t0,
                spd,
                limit,
                stand,
                pause,
                seek,
                final,
                ran,
                overflow,
            )
        out = {}
        for i in envs:
            first, later = self.worlds[i].finish(int(ran[i]), int(overflow[i]))
            out[i] = int(ran[i]), [first[0], *later]
        return out


def gather_infos(infos: list[dict[str, Any]]) -> dict[str, Any]:
    """Per-env info dicts as Gymnasium's vector envs batch them (``VectorEnv._add_info``): per
    key an array over the envs (its dtype the first value's; objects for other values, and for
    ``final_obs``), a bool ``_key`` array marking the envs that have it, nested dicts likewise."""
    n = len(infos)
    out: dict[str, Any] = {}
    keys = dict.fromkeys(k for info in infos for k in info)
    for key in keys:
        have = np.array([key in info for info in infos])
        values = [info[key] for info in infos if key in info]
        v0 = values[0]
        if isinstance(v0, dict) and key != "final_obs":
            out[key] = gather_infos([info.get(key, {}) for info in infos])
        elif key != "final_obs" and (type(v0) in (int, float, bool) or isinstance(v0, np.number)):
            out[key] = np.zeros(n, dtype=type(v0))
            out[key][have] = values
        elif key != "final_obs" and isinstance(v0, np.ndarray):
            out[key] = np.zeros((n, *v0.shape), dtype=v0.dtype)
            out[key][have] = values
        else:
            out[key] = np.full(n, None, dtype=object)
            for i in np.flatnonzero(have):
                out[key][i] = infos[i][key]
        out[f"_{key}"] = have
    return out


def make_vector_env(num_envs: int = 1, **kwargs: Any) -> GuidanceVectorEnv:
    """The registry's ``vector_entry_point``."""
    kwargs.pop("vectorization_mode", None)
    return GuidanceVectorEnv(num_envs=num_envs, **kwargs)
