"""The world each of a training run's episodes runs in, for the steps that run episodes outside
the training environments (the warm start's demonstrations, the reference policies' returns):
the run's one map, or for a family of generated buildings the pool map the procedural
environments give that episode (:func:`guide_env.procedural.episode_map`), built as they build
it (:class:`guide_env.envs.generated.PoolWorlds`)."""

from __future__ import annotations

from agents.settings import TrainSettings
from guide_env.build import build_world
from guide_env.envs.codec import ObservationCodec
from guide_env.envs.generated import PoolWorlds, pool_of
from guide_env.procedural import episode_map
from guide_env.world import DEFAULT_SLOTS, GuidanceWorld


class EpisodeWorlds:
    """``worlds(episode)``: the world (reset by whoever runs the episode) and the observation
    encoding of the training environments for that episode seed; a world of ``robots`` robots
    (a fleet trains on one map)."""

    def __init__(self, settings: TrainSettings, robots: int = 1) -> None:
        self._pool: PoolWorlds | None = None
        if settings.family():
            specs, n_destinations = pool_of(
                settings.family(), settings.pool, settings.pool_seed, settings.world, False
            )
            self._pool = PoolWorlds(specs, settings.world, DEFAULT_SLOTS, n_destinations)
            self.map_hash: str | None = None  # a pool-trained model may run on any map
        else:
            world = build_world(settings.parsed_domain, robots, config=settings.world)
            self._one = (
                world,
                ObservationCodec(
                    world.geometry, world.config, world.n_slots, n_waits=world.n_waits
                ),
            )
            self.map_hash = world.spec.content_hash()  # checked when the model is used

    def __call__(self, episode: int) -> tuple[GuidanceWorld, ObservationCodec]:
        if self._pool is None:
            return self._one
        return self._pool(episode_map(episode, len(self._pool.specs)))
