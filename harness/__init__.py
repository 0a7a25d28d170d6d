"""Benchmark evaluation: sweeps of scripted agents over domains, inflows and seeds.

``sweep`` runs the episodes (resumable, identical for any number of worker processes),
``stats`` turns their records into the paper's Table I / II shaped summaries with bootstrap
confidence intervals and paired differences, and ``report`` writes and prints them. The
``guideinit`` command (:mod:`harness.command`; ``python evaluate.py`` and ``python train.py`` in a
checkout) is the command-line front end.

The names below are imported when first used, so that ``python -m harness.replay`` (or any other
module run as a script) is imported once.
"""

from __future__ import annotations

import importlib
from typing import Any

_NAMES = {
    "bootstrap_ci": "harness.stats",
    "paired_differences": "harness.stats",
    "summarise": "harness.stats",
    "DEFAULT_POLICIES": "harness.sweep",
    "EpisodeKey": "harness.sweep",
    "SweepConfig": "harness.sweep",
    "SweepError": "harness.sweep",
    "load_records": "harness.sweep",
    "run_episode_key": "harness.sweep",
    "run_sweep": "harness.sweep",
    "validate": "harness.sweep",
}

__all__ = sorted(_NAMES)


def __getattr__(name: str) -> Any:
    if name not in _NAMES:
        raise AttributeError(f"module 'harness' has no attribute {name!r}")
    return getattr(importlib.import_module(_NAMES[name]), name)
