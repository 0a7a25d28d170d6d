"""What the compiled code shares: the per-element kernels' compile options and their stack work
space, calls into a kernel's machine code without numba's dispatch, typed lists filled through
cached functions, parallel loops' scheduling, and the notice the command-line tools give while
numba compiles.

Per-step functions run without numba's reference counting: they allocate nothing, and NRT's atomic
increments on every array passed or read cost about ten times the model's own work.
"""

from __future__ import annotations

import sys
import threading
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from typing import Any

import numba as nb
import numpy as np
from numba import types
from numba.core import cgutils, event
from numba.extending import intrinsic

hot = nb.njit(cache=True, _nrt=False)


def stack_floats(capacity: int) -> Callable[[], Any]:
    """A compiled function's work space of ``capacity`` float64 on its own stack, as a pointer
    (``p[i]`` reads and writes element i): a per-call buffer where no array may be allocated
    (:data:`hot` functions run without numba's reference counting, and they run in parallel
    loops). Its contents start undefined, and it lives until the calling function returns."""

    @intrinsic
    def floats(typingctx: Any) -> tuple:
        def codegen(context: Any, builder: Any, signature: Any, args: Any) -> Any:
            size = context.get_constant(types.intp, capacity)
            return cgutils.alloca_once(builder, context.get_value_type(types.float64), size=size)

        return types.CPointer(types.float64)(), codegen

    return floats


def compiled_for(kernel: Any, *args: Any) -> Callable[..., Any]:
    """``kernel``'s machine code for the types of ``args`` (compiled or loaded from the cache
    now if need be), to call directly with arguments of exactly those types. A compiled
    function's own dispatch types every argument at every call, which for the episode kernel's
    tuples of arrays costs as much as a decision's work; a world whose arrays keep their types
    for an episode resolves it once. Resolved entries are kept by the arguments' layout
    (:func:`type_key`): numba's typing of some fifty arrays in nested tuples takes milliseconds,
    about half of a world's reset, and the next episode's arrays have the same types."""
    key = (kernel, type_key(args))
    entry = _entries.get(key)
    if entry is None:
        entry = _entries[key] = kernel.compile(tuple(kernel.typeof_pyval(a) for a in args))
    return entry


_entries: dict[tuple, Callable[..., Any]] = {}


def type_key(value: Any) -> Any:
    """What numba's type of ``value`` depends on, cheaply: for an array its class, dtype,
    dimensions, layout, alignment and writability; tuples item by item; an int whether it fits
    int64 (numba types it as int64, else as uint64); a float, bool or NumPy scalar its type
    and dtype. Anything else is keyed by numba's own type of it."""
    if isinstance(value, np.ndarray):
        f = value.flags
        flags = (f.c_contiguous, f.f_contiguous, f.writeable, f.aligned)
        return (type(value), value.dtype, value.ndim, *flags)
    if isinstance(value, tuple):
        return (type(value), *(type_key(v) for v in value))
    if type(value) is int:
        return int, -(2**63) <= value < 2**63
    if type(value) in (float, bool):
        return type(value)
    if isinstance(value, np.generic):
        return type(value), value.dtype
    return nb.typeof(value)


@contextmanager
def chunks_of(size: int) -> Iterator[None]:
    """Within this block, numba's parallel loops hand their threads ``size`` iterations at a
    time as each finishes (dynamic scheduling) instead of one equal block each: rows whose work
    varies widely (a world's run to its next choice) then keep both cores busy to the end. The
    results are the same either way."""
    before = nb.set_parallel_chunksize(size)
    try:
        yield
    finally:
        nb.set_parallel_chunksize(before)


COMPILING = "compiling numba kernels (first run only; cached for later runs)..."
COMPILED = "numba kernels compiled in"  # the notice's closing line begins so


class _Notice:
    """Counts compilations under way in this process and in workers that report to it; says
    :data:`COMPILING` when the first starts and keeps the wall time while any is under way."""

    def __init__(self, write: Callable[[str], None]) -> None:
        self.write = write
        self.lock = threading.Lock()
        self.active = 0
        self.since = 0.0
        self.seconds = 0.0
        self.announced = False

    def started(self) -> None:
        with self.lock:
            if self.active == 0:
                self.since = time.perf_counter()
            self.active += 1
            first, self.announced = not self.announced, True
        if first:
            self.write(COMPILING)

    def ended(self) -> None:
        with self.lock:
            self.active -= 1
            if self.active == 0:
                self.seconds += time.perf_counter() - self.since


class _Listener(event.Listener):
    """Calls ``started``/``ended`` around each outermost compilation (a kernel compiles the
    kernels it calls inside its own). Numba announces real compilations only, not cache loads."""

    def __init__(self, started: Callable[[], None], ended: Callable[[], None]) -> None:
        self.started, self.ended = started, ended
        self.depth = 0

    def on_start(self, _event: event.Event) -> None:
        self.depth += 1
        if self.depth == 1:
            self.started()

    def on_end(self, _event: event.Event) -> None:
        self.depth -= 1
        if self.depth == 0:
            self.ended()


_active: list[_Notice] = []


def _stderr_line(text: str) -> None:
    from tqdm import tqdm  # writes above a progress bar rather than through it

    tqdm.write(text, file=sys.stderr)


@contextmanager
def compile_notice(write: Callable[[str], None] = _stderr_line) -> Iterator[None]:
    """For command-line tools: within this block, the first numba compilation here or in a
    worker that :func:`forward_compiles` (a cold cache: the first run on a machine, or after
    the source changed) writes :data:`COMPILING`, once, and the block's end the time spent
    compiling. A run whose kernels all load from the cache writes nothing."""
    notice = _Notice(write)
    _active.append(notice)
    try:
        with event.install_listener("numba:compile", _Listener(notice.started, notice.ended)):
            yield
    finally:
        _active.remove(notice)
        if notice.announced:
            write(f"{COMPILED} {notice.seconds:.1f} s")


def forward_compiles(queue: Any) -> None:
    """In a worker process: report each compilation to the parent's :func:`relay_compiles`."""
    listener = _Listener(lambda: queue.put("started"), lambda: queue.put("ended"))
    event.register("numba:compile", listener)


@contextmanager
def relay_compiles(queue: Any) -> Iterator[None]:
    """In the parent: pass its workers' compilations (see :func:`forward_compiles`) on to the
    open :func:`compile_notice`, if any, until the block ends."""

    def relay() -> None:
        while (message := queue.get()) is not None:
            for notice in _active:
                getattr(notice, message)()

    thread = threading.Thread(target=relay, daemon=True, name="compile-relay")
    thread.start()
    try:
        yield
    finally:
        queue.put(None)
        thread.join()


class CompiledList:
    """A numba typed list filled only through cached compiled functions (``items`` is the typed
    list, for compiled calls; None while empty). Numba compiles its typed lists' own methods
    anew in every process when Python calls them, some seconds per item type, so an env would
    pay them at every start; these load from the cache."""

    def __init__(self) -> None:
        self.items: Any = None

    def put(self, i: int, item: Any) -> None:
        """Item ``i`` becomes ``item``; ``i`` at the end appends it."""
        if self.items is None:
            if i != 0:
                raise IndexError(f"item {i} of an empty list")
            self.items = _list_of(item)
        else:
            _put(self.items, i, item)


@nb.njit(cache=True)
def _list_of(item: Any) -> Any:
    out = nb.typed.List()
    out.append(item)
    return out


@nb.njit(cache=True)
def _put(items: Any, i: int, item: Any) -> None:
    if i < len(items):
        items[i] = item
    elif i == len(items):
        items.append(item)
    else:
        raise IndexError("a typed list grows one item at a time")
