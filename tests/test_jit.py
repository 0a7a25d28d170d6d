"""The compile helpers: typed lists filled through cached functions, and what they spare."""

from __future__ import annotations

import subprocess
import sys

import numba as nb
import numpy as np
import pytest

from guide_env.envs.vector import GuidanceVectorEnv
from guide_env.jit import CompiledList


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
