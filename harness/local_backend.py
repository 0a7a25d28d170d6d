"""Run sweep episodes on this machine: in this process, or in a pool of worker processes that
end with it.

Episodes are pure functions of their key and the sweep configuration, so the records equal
every other backend's (except ``wall_time``) for any number of workers.
"""

from __future__ import annotations

import concurrent.futures as cf
import ctypes
import multiprocessing
import os
import signal
import sys
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numba

from guide_env.jit import forward_compiles, relay_compiles
from harness.sweep import EpisodeKey, SweepConfig, SweepError, run_episode_key

_PR_SET_PDEATHSIG = 1  # from <linux/prctl.h>
_WATCH_PERIOD = 0.5  # [s] how often a worker without that signal looks for its parent


@dataclass(frozen=True)
class LocalBackend:
    """Runs the first pending episode of each policy in this process, so that its kernels
    compile (or load from numba's cache) once rather than in every worker at the same time,
    then ``workers > 1`` episodes at once in a ``ProcessPoolExecutor`` (spawn start method)
    whose workers end with this process."""

    workers: int = 1

    def __post_init__(self) -> None:
        if self.workers < 1:
            raise SweepError(f"--workers must be >= 1, got {self.workers}")

    def __call__(
        self,
        keys: list[EpisodeKey],
        config: SweepConfig,
        deliver: Callable[[dict[str, Any]], None],
        starting: Callable[[int], None],
    ) -> None:
        """Run every key's episode, ``deliver`` each record as it finishes; ``starting(n)``
        tells when the last ``n`` episodes start (after the first of each policy)."""
        first: dict[str, EpisodeKey] = {}
        for key in keys:
            first.setdefault(key.policy, key)
        for key in first.values():
            deliver(run_episode_key(key, config))
        rest = [k for k in keys if first[k.policy] != k]
        starting(len(rest))
        if self.workers == 1 or len(rest) <= 1:
            for key in rest:
                deliver(run_episode_key(key, config))
            return
        ctx = multiprocessing.get_context("spawn")
        compiles = ctx.SimpleQueue()
        n = min(self.workers, len(rest))
        threads = max(1, (os.cpu_count() or 1) // n)  # the cores shared out among the workers
        with (
            relay_compiles(compiles),
            cf.ProcessPoolExecutor(
                n,
                mp_context=ctx,
                initializer=start_worker,
                initargs=(os.getpid(), compiles, threads),
            ) as pool,
        ):
            futures = [pool.submit(run_episode_key, key, config) for key in rest]
            try:
                for future in cf.as_completed(futures):
                    deliver(future.result())
            except BaseException:
                for future in futures:
                    future.cancel()
                raise


def start_worker(parent: int, compiles: Any, threads: int) -> None:
    """Pool worker initializer: report numba compilations to the parent (which says so on a
    cold cache), run the parallel kernels on at most ``threads`` threads (every worker running
    one per core slows them all several times over; results do not depend on it) and end with
    the parent."""
    numba.set_num_threads(min(threads, numba.config.NUMBA_NUM_THREADS))
    forward_compiles(compiles)
    end_with_parent(parent)


def end_with_parent(parent: int) -> None:
    """End this process when ``parent``, the process that started it, dies. A killed sweep
    (SIGKILL) cannot shut its pool down, and a worker blocked on the task queue would
    otherwise wait for ever, orphaned. On Linux the kernel sends SIGKILL at the parent's death
    (``PR_SET_PDEATHSIG``); elsewhere, and should that be refused, a thread watches
    ``os.getppid()``."""
    if sys.platform.startswith("linux"):
        try:
            libc = ctypes.CDLL(None, use_errno=True)
            libc.prctl(_PR_SET_PDEATHSIG, signal.SIGKILL, 0, 0, 0)
        except (OSError, AttributeError):
            pass  # the watching thread below still ends the worker
    if os.getppid() != parent:  # the parent died before the request took effect
        os._exit(1)
    threading.Thread(target=_watch_parent, args=(parent,), daemon=True).start()


def _watch_parent(parent: int) -> None:
    while os.getppid() == parent:
        time.sleep(_WATCH_PERIOD)
    os._exit(1)
