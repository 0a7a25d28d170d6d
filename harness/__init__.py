"""Benchmark evaluation: sweeps of scripted agents over domains, inflows and seeds.

``sweep`` runs the episodes (resumable, identical for any number of worker processes),
``stats`` turns their records into the paper's Table I / II shaped summaries with bootstrap
confidence intervals and paired differences, and ``report`` writes and prints them.
``python evaluate.py`` is the command-line front end.
"""

from __future__ import annotations

from harness.stats import bootstrap_ci, paired_differences, summarise
from harness.sweep import (
    DEFAULT_POLICIES,
    EpisodeKey,
    SweepConfig,
    SweepError,
    load_records,
    run_episode_key,
    run_sweep,
    validate,
)

__all__ = [
    "DEFAULT_POLICIES",
    "EpisodeKey",
    "SweepConfig",
    "SweepError",
    "bootstrap_ci",
    "load_records",
    "paired_differences",
    "run_episode_key",
    "run_sweep",
    "summarise",
    "validate",
]
