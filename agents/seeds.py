"""Episode seeds for learning, in three disjoint ranges.

- benchmark seeds ``[0, 2**31)``: the seeds ``evaluate.py`` reports (seed ``s`` is episode
  ``s``), never trained or validated on;
- validation seeds ``[2**31, 2**32)``: the held-out episodes the periodic evaluation during
  training runs (the same ones at every evaluation, so the curve compares like with like);
- training seeds ``[2**32, 2**63)``: drawn afresh for every training episode.
"""

from __future__ import annotations

from collections.abc import Iterator

import numpy as np

BENCHMARK_END = 2**31
VALIDATION_START, VALIDATION_END = 2**31, 2**32
TRAINING_START, TRAINING_END = 2**32, 2**63


def validation_seeds(n: int) -> list[int]:
    """The first ``n`` held-out validation episodes."""
    if not 0 < n <= VALIDATION_END - VALIDATION_START:
        raise ValueError(f"the number of validation episodes must be >= 1, got {n}")
    return [VALIDATION_START + i for i in range(n)]


def training_seeds(seed: int, rank: int, start_step: int = 0) -> Iterator[int]:
    """An endless stream of training episode seeds for environment ``rank`` of a run seeded
    ``seed``; a run resumed at ``start_step`` draws a fresh stream instead of replaying the
    episodes it has already trained on."""
    entropy = [int(seed) % 2**63, int(rank), int(start_step)]
    rng = np.random.default_rng(np.random.SeedSequence(entropy))
    while True:
        yield int(rng.integers(TRAINING_START, TRAINING_END))
