"""Counter-based random draws: a draw is a pure function of (stream key, counter, slot).

This is what makes common random numbers exact: a pedestrian's k-th exploration draw depends only on
the episode seed, the pedestrian's arrival index and k, never on what the robot did or on how many
pedestrians are stepped together. Mixing is SplitMix64's finaliser (Steele, Lea & Flood, 2014).
"""

from __future__ import annotations

import numba as nb
import numpy as np

_GOLDEN = np.uint64(0x9E3779B97F4A7C15)
_M1 = np.uint64(0xBF58476D1CE4E5B9)
_M2 = np.uint64(0x94D049BB133111EB)
_S30 = np.uint64(30)
_S27 = np.uint64(27)
_S31 = np.uint64(31)
_S11 = np.uint64(11)
_TWO_M53 = 1.0 / 9007199254740992.0

# Stream tags: distinct purposes never share draws.
TAG_PEDESTRIAN = 1  # a pedestrian's walking draws
TAG_ATTRIBUTES = 2  # its arrival gap, entrance and destination
TAG_AGENT = 3  # an agent's own forward-model samples
TAG_TRACKER = 4  # the robot's tracking noise for one pedestrian
TAG_ANSWER = 5  # whether a visitor accepts an offer


@nb.njit(cache=True)
def mix64(z: np.uint64) -> np.uint64:
    z = (z ^ (z >> _S30)) * _M1
    z = (z ^ (z >> _S27)) * _M2
    return z ^ (z >> _S31)


@nb.njit(cache=True)
def uniform(key: np.uint64, counter: np.int64, slot: np.int64) -> float:
    """A uniform draw in [0, 1) for (key, counter, slot); slots 0-3 per counter."""
    c = np.uint64(counter) * np.uint64(4) + np.uint64(slot) + np.uint64(1)
    return float(mix64(key + c * _GOLDEN) >> _S11) * _TWO_M53


@nb.njit(cache=True)
def derive_key(seed: np.uint64, tag: np.int64, index: np.int64) -> np.uint64:
    """The stream key of item ``index`` for purpose ``tag`` under ``seed``."""
    k = mix64(np.uint64(seed) * _GOLDEN + np.uint64(tag))
    return mix64(k ^ (np.uint64(index) * _M2 + _GOLDEN))


@nb.njit(cache=True)
def derive_keys(seed: np.uint64, tag: np.int64, start: np.int64, count: np.int64) -> np.ndarray:
    out = np.empty(count, dtype=np.uint64)
    for i in range(count):
        out[i] = derive_key(seed, tag, start + i)
    return out


def seed_to_u64(seed: int) -> np.uint64:
    """Any Python integer seed as a 64-bit key (negative and huge seeds are folded, not refused)."""
    return np.uint64(int(seed) % (1 << 64))


@nb.njit(cache=True)
def uniforms(keys: np.ndarray, counter: np.int64, slot: np.int64) -> np.ndarray:
    """:func:`uniform` of every key in ``keys`` for one (counter, slot)."""
    out = np.empty(keys.shape[0])
    for i in range(keys.shape[0]):
        out[i] = uniform(keys[i], counter, slot)
    return out
