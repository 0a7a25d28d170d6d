"""The guidance environment over a pool of generated buildings of one kind.

``gym.make("GuideInit-Procedural-v1", kind="corridors", pool=200, seed=0)`` generates (or reads
from the cache) the calibrated maps of pool ``seed`` (:func:`guide_env.procedural.pool_maps`)
and draws one per episode at reset: from the env's own generator, or, for a reset given
``options={"episode_seed": e}``, the map that episode names
(:func:`guide_env.procedural.episode_map`), unless ``options={"map": k}`` picks map ``k``.
Observation and action spaces are the same for every map of the pool: beliefs are padded to
the most destinations a plan of the kind can have, and positions are scaled to each map's
extent, so one policy runs on any of them.
"""

from __future__ import annotations

from collections import OrderedDict
from collections.abc import Iterator, Sequence
from typing import Any

import numpy as np

from guide_env.build import world_config
from guide_env.config import Config, ConfigError
from guide_env.envs.codec import ObservationCodec
from guide_env.envs.single import GuidanceInitiationEnv
from guide_env.envs.vector import NEXT_STEP, GuidanceVectorEnv
from guide_env.geometry import get_geometry
from guide_env.maps.model import MapSpec
from guide_env.maps.procedural import kind_params
from guide_env.procedural import episode_map, pool_maps, pool_seeds
from guide_env.world import DEFAULT_SLOTS, GuidanceWorld

WORLDS_KEPT = 4  # worlds an env keeps for the maps it ran last (geometries are shared anyway)


class PoolWorlds:
    """One env's worlds of a pool's maps (a world holds one episode's state, so every env has
    its own), each with its padded observation encoding: ``worlds(k)`` for map ``k``, the last
    :data:`WORLDS_KEPT` used kept."""

    def __init__(self, specs: list[MapSpec], config: Config, n_slots: int, n_destinations: int):
        self.specs, self.config = specs, config
        self.n_slots, self.n_destinations = n_slots, n_destinations
        self._kept: OrderedDict[int, tuple[GuidanceWorld, ObservationCodec]] = OrderedDict()

    def __call__(self, k: int) -> tuple[GuidanceWorld, ObservationCodec]:
        if k not in self._kept:
            spec = self.specs[k]
            world = GuidanceWorld(
                spec, get_geometry(spec, self.config), self.config, 1, self.n_slots
            )
            codec = ObservationCodec(
                world.geometry, self.config, self.n_slots, self.n_destinations, world.n_waits
            )
            self._kept[k] = (world, codec)
            while len(self._kept) > WORLDS_KEPT:
                self._kept.popitem(last=False)
        self._kept.move_to_end(k)
        return self._kept[k]


def choose_map(
    rng: np.random.Generator, options: dict[str, Any] | None, pool: int
) -> tuple[int, dict[str, Any]]:
    """The pool map of the episode a reset begins: ``options["map"]``, else the one its
    ``options["episode_seed"]`` names, else one drawn from ``rng`` (drawn in every case, so
    later resets do not depend on which); returns it and the options without ``"map"``."""
    options = dict(options or {})
    drawn = int(rng.integers(pool))
    if "episode_seed" in options and isinstance(options["episode_seed"], int | np.integer):
        drawn = episode_map(options["episode_seed"], pool)
    k = options.pop("map", drawn)
    if isinstance(k, bool) or not isinstance(k, int | np.integer) or not 0 <= k < pool:
        raise ValueError(f"options['map'] must be an int in [0, {pool}), got {k!r}")
    return int(k), options


def pool_config(config: Config | None, overrides: dict[str, Any]) -> Config:
    """The world config of an env over a pool: ``config`` with ``overrides``, which cannot
    name a map."""
    if "domain" in overrides:
        raise ConfigError(
            "a procedural env draws its own maps: pass kind=, pool= and seed= instead of domain="
        )
    return world_config(config, **overrides)


def pool_of(
    kind: str, pool: int, seed: int, config: Config, progress: bool
) -> tuple[list[MapSpec], int]:
    """The maps of pool ``seed`` of ``pool`` maps of ``kind`` and their padded destinations."""
    destinations = kind_params(kind).destinations[1]
    return pool_maps(kind, pool_seeds(pool, seed), config, progress), destinations


class ProceduralGuidanceEnv(GuidanceInitiationEnv):
    """:class:`~guide_env.envs.single.GuidanceInitiationEnv` over a pool of generated maps (see the
    module). ``info["map"]`` at a reset holds the pool index of the episode's map, and
    :attr:`map_specs` the pool's maps in order."""

    def __init__(
        self,
        kind: str = "corridors",
        pool: int = 200,
        seed: int = 0,
        render_mode: str | None = None,
        n_slots: int = DEFAULT_SLOTS,
        choices_only: bool = False,
        progress: bool = False,
        config: Config | None = None,
        **overrides: Any,
    ) -> None:
        cfg = pool_config(config, overrides)
        self.map_specs, self.n_destinations = pool_of(kind, pool, seed, cfg, progress)
        self.kind, self.pool_seed = kind, seed
        self._pool = PoolWorlds(self.map_specs, cfg, n_slots, self.n_destinations)
        super().__init__(self.map_specs[0], render_mode, n_slots, choices_only, cfg)
        self.world, self.codec = self._pool(0)
        self.observation_space = self.codec.observation_space
        self.map_index = 0

    def _select_world(self, options: dict[str, Any] | None) -> dict[str, Any] | None:
        """Make the world of this episode's map (:func:`choose_map`) the env's; returns the
        options without ``"map"``."""
        k, options = choose_map(self.np_random, options, len(self.map_specs))
        world, codec = self._pool(k)  # the env's display follows it to its map, watchers too
        world.watchers = self.world.watchers
        self.world, self.codec, self.map_index = world, codec, k
        return options

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        obs, info = super().reset(seed=seed, options=options)
        info["map"] = self.map_index
        return obs, info


class ProceduralVectorEnv(GuidanceVectorEnv):
    """The native vector env over a pool of generated maps (``gym.make_vec(
    "GuideInit-Procedural-v1", num_envs=16, kind=..., pool=..., seed=...)``): env ``i`` runs
    exactly the episodes, maps included, of a :class:`ProceduralGuidanceEnv` seeded as it is,
    every world of every map in one compiled call per decision. ``info["map"]`` at a reset holds
    each env's map (and ``map_index`` the maps now)."""

    def __init__(
        self,
        num_envs: int = 1,
        kind: str = "corridors",
        pool: int = 200,
        seed: int = 0,
        render_mode: str | None = None,
        n_slots: int = DEFAULT_SLOTS,
        choices_only: bool = False,
        autoreset_mode: Any = NEXT_STEP,
        episode_seeds: Sequence[Iterator[int]] | None = None,
        progress: bool = False,
        config: Config | None = None,
        **overrides: Any,
    ) -> None:
        self._cfg = pool_config(config, overrides)
        self.map_specs, self.n_destinations = pool_of(kind, pool, seed, self._cfg, progress)
        self.kind, self.pool_seed = kind, seed
        super().__init__(
            num_envs,
            None,
            render_mode,
            n_slots,
            choices_only,
            autoreset_mode,
            episode_seeds,
            self._cfg,
        )
        self.map_index = np.zeros(self.num_envs, dtype=np.int64)

    def _build_worlds(
        self, num_envs: int, domain: Any, n_slots: int, config: Config
    ) -> tuple[list[GuidanceWorld], ObservationCodec]:
        self._pools = [
            PoolWorlds(self.map_specs, self._cfg, n_slots, self.n_destinations)
            for _ in range(num_envs)
        ]
        firsts = [pool(0) for pool in self._pools]
        return [world for world, _ in firsts], firsts[0][1]

    def _select_world(self, i: int, options: dict | None) -> tuple[dict | None, dict[str, Any]]:
        k, options = choose_map(self._rngs[i], options, len(self.map_specs))
        world, codec = self._pools[i](k)
        world.watchers = self.worlds[i].watchers  # watchers follow env i to its next map
        self.worlds[i], self.codecs[i] = world, codec
        self.map_index[i] = k
        return options, {"map": k}


def make_procedural_vector_env(num_envs: int = 1, **kwargs: Any) -> ProceduralVectorEnv:
    """The registry's ``vector_entry_point`` for ``GuideInit-Procedural-v*``."""
    kwargs.pop("vectorization_mode", None)
    return ProceduralVectorEnv(num_envs=num_envs, **kwargs)
