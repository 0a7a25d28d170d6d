"""The guidance environment over a pool of generated buildings of one kind.

``gym.make("GuideInit-Procedural-v0", kind="corridors", pool=200, seed=0)`` generates (or reads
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
from typing import Any

import numpy as np

from guide_env.config import ConfigError
from guide_env.encoding import ObservationCodec
from guide_env.env import GuidanceInitiationEnv
from guide_env.geometry import get_geometry
from guide_env.maps.model import MapSpec
from guide_env.maps.procedural import kind_params
from guide_env.procedural import episode_map, pool_maps, pool_seeds
from guide_env.world import DEFAULT_SLOTS, GuidanceWorld, world_config

WORLDS_KEPT = 4  # worlds (with their geometry) kept in memory; others are reloaded from disk


class ProceduralGuidanceEnv(GuidanceInitiationEnv):
    """:class:`~guide_env.env.GuidanceInitiationEnv` over a pool of generated maps (see the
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
        **config: Any,
    ) -> None:
        if "domain" in config:
            raise ConfigError("a procedural env draws its own maps: pass kind=, pool= and seed= "
                              "instead of domain=")  # fmt: skip
        cfg = world_config(**config)
        self.kind, self.pool_seed = kind, seed
        self.map_specs: list[MapSpec] = pool_maps(kind, pool_seeds(pool, seed), cfg, progress)
        self.n_destinations = kind_params(kind).destinations[1]
        self._n_slots = n_slots
        self._worlds: OrderedDict[int, tuple[GuidanceWorld, ObservationCodec]] = OrderedDict()
        super().__init__(self.map_specs[0], render_mode, n_slots, choices_only, **config)
        self._worlds[0] = (self.world, self._padded(self.world))
        self.codec = self._worlds[0][1]
        self.observation_space = self.codec.observation_space
        self.map_index = 0

    def _padded(self, world: GuidanceWorld) -> ObservationCodec:
        return ObservationCodec(world.geometry, world.config, self._n_slots, self.n_destinations)

    def _select_world(self, options: dict[str, Any] | None) -> dict[str, Any] | None:
        """Draw (or take from the episode seed or ``options["map"]``) this episode's map and
        make its world the env's; returns the options without ``"map"``."""
        options = dict(options or {})
        drawn = int(self.np_random.integers(len(self.map_specs)))  # drawn either way
        if "episode_seed" in options and isinstance(options["episode_seed"], int | np.integer):
            drawn = episode_map(options["episode_seed"], len(self.map_specs))
        k = options.pop("map", drawn)
        if (
            isinstance(k, bool)
            or not isinstance(k, int | np.integer)
            or not (0 <= k < len(self.map_specs))
        ):
            raise ValueError(f"options['map'] must be an int in [0, {len(self.map_specs)}), "
                             f"got {k!r}")  # fmt: skip
        k = int(k)
        world, codec = self.pool_world(k)
        if world is not self.world:
            self.close()  # a renderer draws one map
        self.world, self.codec, self.map_index = world, codec, k
        return options

    def pool_world(self, k: int) -> tuple[GuidanceWorld, ObservationCodec]:
        """The world of pool map ``k`` and its (padded) observation encoding: the env's own
        (its episode is the env's, if it is running one), kept for the next :data:`WORLDS_KEPT`
        other maps' episodes."""
        if k not in self._worlds:
            spec = self.map_specs[k]
            world = GuidanceWorld(spec, get_geometry(spec, self.config), self.config, 1,
                                  self._n_slots)  # fmt: skip
            self._worlds[k] = (world, self._padded(world))
            while len(self._worlds) > WORLDS_KEPT:
                self._worlds.popitem(last=False)
        self._worlds.move_to_end(k)
        return self._worlds[k]

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        obs, info = super().reset(seed=seed, options=options)
        info["map"] = self.map_index
        return obs, info
