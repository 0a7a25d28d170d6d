"""The compile helpers: typed lists filled through cached functions, and what they spare."""

from __future__ import annotations

import subprocess
import sys

import numba as nb
import numpy as np
import pytest

from guide_env.envs.vector import GuidanceVectorEnv
from guide_env.jit import CompiledList, compiled_for, type_key


@nb.njit(cache=True)
def _firsts(items: nb.typed.List) -> np.ndarray:  # (int, float) tuples
    out = np.empty(len(items))
    for k in range(len(items)):
        out[k] = items[k][0] + items[k][1]
    return out


def test_a_compiled_list_replaces_items_in_place_and_grows_at_its_end() -> None:
    items = CompiledList()
    assert items.items is None
    with pytest.raises(IndexError, match="empty"):
        items.put(1, (1, 0.5))
    items.put(0, (1, 0.5))
    items.put(1, (2, 0.25))
    items.put(0, (3, 0.0))
    assert _firsts(items.items).tolist() == [3.0, 2.25]
    with pytest.raises(IndexError, match="one item at a time"):
        items.put(3, (4, 0.0))


STEP_A_VECTOR_ENV = """
from numba.core import event
compiled = []
class Listener(event.Listener):
    def on_start(self, ev):
        compiled.append(ev.data["dispatcher"].py_func.__qualname__)
    def on_end(self, ev):
        pass
event.register("numba:compile", Listener())
import numpy as np
from guide_env.envs.vector import GuidanceVectorEnv
env = GuidanceVectorEnv(2, "II", duration=30.0)
env.reset(seed=0)
for _ in range(5):
    env.step(np.zeros(2, dtype=np.int64))
print(compiled)
"""


def test_a_vector_env_compiles_nothing_in_a_new_process_once_cached() -> None:
    # the worlds' arguments reach the kernels in typed lists: numba's own typed-list methods
    # would compile anew in every process (seconds each), the helpers load from the cache
    env = GuidanceVectorEnv(2, "II", duration=30.0)
    env.reset(seed=0)
    env.step(np.zeros(2, dtype=np.int64))  # whatever this pass has not compiled yet
    out = subprocess.run(
        [sys.executable, "-c", STEP_A_VECTOR_ENV], capture_output=True, text=True, check=True
    )
    assert out.stdout.strip() == "[]", out.stdout


@nb.njit(cache=True)
def _total(pair: tuple) -> float:
    return pair[0].sum() + pair[1]


def test_type_keys_tell_apart_what_numba_types_apart() -> None:
    a = np.zeros((3, 2))
    same = (np.ones((5, 4)), 7)
    assert type_key((a, 1)) == type_key(same) and nb.typeof((a, 1)) == nb.typeof(same)
    read_only = a.copy()
    read_only.flags.writeable = False
    others = [(a.astype(np.float32), 1), (a[0], 1), (a.T, 1), (a[:, 0], 1), (read_only, 1)]
    others += [(a,), (a, 1.0), (a, 2**63), (a, np.int32(1))]
    others += [(a, np.datetime64(1, "s")), (a, nb.typed.List([1.0]))]
    for other in others:  # each is typed otherwise by numba, and keyed otherwise
        assert nb.typeof(other) != nb.typeof((a, 1)), other
        assert type_key(other) != type_key((a, 1)), other
    assert type_key(nb.typed.List([1])) != type_key(nb.typed.List([1.0]))
    assert type_key(np.datetime64(1, "s")) != type_key(np.datetime64(1, "ms"))


def test_compiled_for_resolves_each_layout_of_arguments_once() -> None:
    first = compiled_for(_total, (np.zeros(3), 1.0))
    assert compiled_for(_total, (np.ones(5), 2.0)) is first  # the same types: kept
    other = compiled_for(_total, (np.ones(5, dtype=np.float32), 2.0))
    assert other is not first
    assert other((np.ones(5, dtype=np.float32), 2.0)) == 7.0
    assert first((np.arange(3.0), 0.5)) == 3.5
