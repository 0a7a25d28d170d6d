"""What a reset runs: the episode an adapter's ``reset(seed=..., options=...)`` names."""

from __future__ import annotations

import numpy as np


def episode_seed(rng: np.random.Generator, options: dict | None) -> int:
    """The episode a reset runs: ``options["episode_seed"]`` if given (evaluate.py's seed ``s``
    is episode ``s``), else one drawn from the environment's generator."""
    drawn = int(rng.integers(0, 2**63 - 1))  # drawn either way: later resets do not depend on it
    if not options or "episode_seed" not in options:
        return drawn
    seed = options["episode_seed"]
    if isinstance(seed, bool) or not isinstance(seed, int | np.integer) or not 0 <= seed < 2**63:
        raise ValueError(f"options['episode_seed'] must be an int in [0, 2**63), got {seed!r}")
    return int(seed)
