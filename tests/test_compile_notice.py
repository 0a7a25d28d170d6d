"""The compile notice: said once while numba compiles, here or in a worker, with the time it
took; never when every kernel loads from the cache."""

from __future__ import annotations

import multiprocessing
import re

import numba as nb

from guide_env import jit


def test_the_compile_notice_speaks_once_and_only_when_numba_compiles() -> None:
    @nb.njit
    def twice(x: float) -> float:
        return 2.0 * x

    lines: list[str] = []
    with jit.compile_notice(lines.append):
        twice(1.0)  # compiles
        nb.njit(lambda x: x + 1)(1)  # so does this: still one notice
    assert lines[0] == jit.COMPILING and len(lines) == 2
    assert re.fullmatch(r"numba kernels compiled in \d+\.\d s", lines[1])

    quiet: list[str] = []
    with jit.compile_notice(quiet.append):
        twice(3.0)  # compiled already: nothing to say
    assert quiet == []


def test_compilations_in_workers_reach_the_parents_notice() -> None:
    ctx = multiprocessing.get_context("spawn")
    queue = ctx.SimpleQueue()
    lines: list[str] = []
    with jit.compile_notice(lines.append), jit.relay_compiles(queue):
        worker = ctx.Process(target=_compile_something, args=(queue,))
        worker.start()
        worker.join(timeout=120)
    assert worker.exitcode == 0
    assert lines[0] == jit.COMPILING and lines[1].startswith("numba kernels compiled in ")


def _compile_something(queue: object) -> None:
    jit.forward_compiles(queue)
    nb.njit(lambda x: x * 3)(2)
