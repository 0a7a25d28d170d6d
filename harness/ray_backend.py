"""Run sweep episodes as Ray tasks: the same ``run_episode_key`` as the local process pool,
spread over a local Ray instance or an existing Ray cluster.

Ray is an optional dependency (``pip install 'ray[default]'``), imported only when this
backend is used. Episodes are pure functions of their key and the sweep configuration, so the
records equal the local runner's (except ``wall_time``) however Ray schedules them.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from harness.sweep import EpisodeKey, SweepConfig, SweepError, run_episode_key

RAY_MISSING = "the ray backend needs Ray: pip install 'ray[default]'"


def _import_ray() -> Any:
    try:
        import ray
    except ImportError as exc:
        raise SweepError(RAY_MISSING) from exc
    return ray


def run_with_ray(
    keys: list[EpisodeKey],
    config: SweepConfig,
    on_record: Callable[[dict[str, Any]], None],
    address: str | None = None,
) -> None:
    """Run ``run_episode_key(key, config)`` for every key as a Ray remote task and call
    ``on_record(record)`` in the driver as each task finishes (in completion order).

    If Ray is already initialised in this process it is used as is and left running.
    Otherwise ``ray.init(address=address)`` connects to a cluster, or with no ``address`` a
    local Ray instance is started; either is shut down (for a cluster: disconnected) on return.
    If a task fails, or ``on_record`` raises, the tasks not yet finished are cancelled and the
    error propagates. Raises :class:`SweepError` if Ray is not installed.
    """
    ray = _import_ray()
    if not keys:
        return
    started = False
    if not ray.is_initialized():
        if address:
            ray.init(address=address)
        else:
            ray.init()
        started = True
    try:
        remote_episode = ray.remote(run_episode_key)
        config_ref = ray.put(config)
        pending = [remote_episode.remote(key, config_ref) for key in keys]
        try:
            while pending:
                ready, pending = ray.wait(pending, num_returns=1)
                for ref in ready:
                    on_record(ray.get(ref))
        except BaseException:
            for ref in pending:
                ray.cancel(ref, force=True)
            raise
    finally:
        if started:
            ray.shutdown()


@dataclass(frozen=True)
class RayBackend:
    """The sweep backend of :func:`run_with_ray` (``address``: a Ray cluster's, or None for a
    local Ray instance)."""

    address: str | None = None

    def __call__(
        self,
        keys: list[EpisodeKey],
        config: SweepConfig,
        deliver: Callable[[dict[str, Any]], None],
        starting: Callable[[int], None],
    ) -> None:
        starting(len(keys))
        run_with_ray(keys, config, deliver, self.address)
