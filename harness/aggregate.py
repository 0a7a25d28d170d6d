"""Aggregate metrics across a sweep's cells, as reinforcement-learning benchmarks now report them
(Agarwal et al., "Deep RL at the edge of the statistical precipice", NeurIPS 2021).

    python -m harness.aggregate OUT [OUT ...] [--reference now] [--plot profile.png] [--md f.md]

Every episode's saved time is normalised by the reference policy's mean in its cell (domain,
inflow): the reference scores 1 on average in every cell, the unguided crowd 0. Then, pooled over
the cells, per policy:

- the **interquartile mean** (IQM) of the normalised scores: the mean of their middle half,
  robust to the few extreme episodes that a mean follows;
- the **probability of improvement** over the reference: for each cell the chance that an
  episode of the policy saves more than an episode of the reference (ties count half), averaged
  over the cells;
- the **performance profile**: the share of the policy's episodes whose score exceeds each
  threshold.

The intervals are stratified percentile bootstraps (``scipy.stats.bootstrap`` with one sample
per cell, each resampled within itself), 95%, with a fixed seed.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
from scipy import stats

from harness.stats import BOOTSTRAP_SEED, LEVEL, N_RESAMPLES, RNG

Cells = list[np.ndarray]  # per cell (sorted by domain and inflow), one score per episode


def normalised_scores(
    records: Sequence[dict[str, Any]], reference: str = "now", metric: str = "saved_time"
) -> dict[str, Cells]:
    """Each policy's ``metric`` per cell, divided by the reference policy's mean in the cell;
    only the cells where the reference ran (and saved time on average) count."""
    by_cell: dict[tuple[str, float], dict[str, list[tuple[int, float]]]] = {}
    for r in records:
        cell = by_cell.setdefault((r["domain"], float(r["inflow"])), {})
        cell.setdefault(r["policy"], []).append((int(r["seed"]), float(r[metric])))
    if not any(reference in cell for cell in by_cell.values()):
        raise ValueError(f"the reference policy {reference!r} ran in no cell")
    scores: dict[str, Cells] = {}
    for key in sorted(by_cell):
        cell = by_cell[key]
        if reference not in cell:
            continue
        scale = float(np.mean([v for _, v in cell[reference]]))
        if not scale > 0:
            raise ValueError(f"the reference {reference!r} saves nothing on average in {key}")
        for policy, runs in cell.items():
            values = np.array([v for _, v in sorted(runs)]) / scale
            scores.setdefault(policy, []).append(values)
    return scores


def iqm(*cells: np.ndarray, axis: int = -1) -> np.ndarray:
    """The interquartile mean of the cells' scores pooled (along ``axis``)."""
    return stats.trim_mean(np.concatenate(cells, axis=axis), 0.25, axis=axis)


def probability_of_improvement(x: Cells, y: Cells) -> float:
    """P(X > Y) averaged over the cells: in each, the share of pairs of an episode of ``x`` and
    one of ``y`` in which ``x``'s is larger (ties: half)."""
    return float(_poi(*x, *y))


def _poi(*cells: np.ndarray, axis: int = -1) -> np.ndarray:
    """:func:`probability_of_improvement` of the first half of ``cells`` over the second."""
    k = len(cells) // 2
    per_cell = []
    for a, b in zip(cells[:k], cells[k:], strict=True):
        diff = np.moveaxis(a, axis, -1)[..., :, None] - np.moveaxis(b, axis, -1)[..., None, :]
        per_cell.append(((diff > 0) + 0.5 * (diff == 0)).mean(axis=(-2, -1)))
    return np.mean(per_cell, axis=0)


def stratified_ci(statistic: Any, cells: Cells, seed: int = BOOTSTRAP_SEED) -> tuple[float, float]:
    """The percentile interval of ``statistic(*cells, axis=-1)`` when each cell is resampled
    within itself (a stratified bootstrap)."""
    ci = stats.bootstrap(
        tuple(cells),
        statistic,
        n_resamples=N_RESAMPLES,
        confidence_level=LEVEL,
        method="percentile",
        vectorized=True,
        **{RNG: np.random.default_rng(seed)},
    ).confidence_interval
    return float(ci.low), float(ci.high)


def performance_profile(cells: Cells, thresholds: np.ndarray) -> np.ndarray:
    """The share of the pooled episodes whose score exceeds each threshold."""
    pooled = np.concatenate(cells)
    return (pooled[None, :] > np.asarray(thresholds)[:, None]).mean(axis=1)


def aggregate(scores: dict[str, Cells], reference: str = "now") -> dict[str, dict[str, Any]]:
    """Per policy: its IQM and the probability that it improves on the reference, each with
    its stratified interval, and the number of cells and episodes."""
    out = {}
    for policy, cells in scores.items():
        row: dict[str, Any] = {
            "cells": len(cells),
            "episodes": int(sum(len(c) for c in cells)),
            "iqm": float(iqm(*cells)),
            "iqm_ci": stratified_ci(iqm, cells),
        }
        if policy != reference:
            both = [*cells, *scores[reference]]
            row["poi"] = probability_of_improvement(cells, scores[reference])
            row["poi_ci"] = stratified_ci(_poi, both)
        out[policy] = row
    return out


def markdown(result: dict[str, dict[str, Any]], reference: str) -> str:
    """The aggregate as a markdown table."""
    lines = [
        f"| policy | IQM of saved time / {reference}'s | P(improves on {reference}) |",
        "|---|---|---|",
    ]
    for policy, row in result.items():
        lo, hi = row["iqm_ci"]
        poi = "-"
        if "poi" in row:
            plo, phi = row["poi_ci"]
            poi = f"{row['poi']:.2f} ({plo:.2f}, {phi:.2f})"
        lines.append(f"| {policy} | {row['iqm']:.2f} ({lo:.2f}, {hi:.2f}) | {poi} |")
    return "\n".join(lines) + "\n"


def plot_profiles(scores: dict[str, Cells], path: Path, reference: str = "now") -> Path:
    """The performance profiles of every policy (the share of episodes above each normalised
    score) in one figure, written to ``path``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    top = max(float(np.concatenate(c).max()) for c in scores.values())
    bottom = min(float(np.concatenate(c).min()) for c in scores.values())
    thresholds = np.linspace(min(bottom, 0.0), max(top, 2.0), 200)
    fig, ax = plt.subplots(figsize=(6.4, 4.0))
    for policy, cells in scores.items():
        ax.plot(thresholds, performance_profile(cells, thresholds), label=policy)
    ax.axvline(1.0, color="0.6", lw=0.8, ls="--")
    ax.set_xlabel(f"saved time / {reference}'s mean in the cell")
    ax.set_ylabel("share of episodes above")
    ax.set_title(f"Performance profiles over {len(next(iter(scores.values())))} cells")
    ax.legend(frameon=False)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def main(argv: list[str] | None = None) -> int:
    from harness.sweep import load_records

    parser = argparse.ArgumentParser(
        prog="python -m harness.aggregate", description=__doc__.splitlines()[0]
    )
    parser.add_argument("runs", nargs="+", type=Path, help="sweep folders (their episodes.jsonl)")
    parser.add_argument("--reference", default="now", help="the policy scores are scaled by")
    parser.add_argument("--plot", type=Path, help="write the performance profiles (PNG) here")
    parser.add_argument("--md", type=Path, help="also write the table to this markdown file")
    args = parser.parse_args(argv)
    try:
        records = [r for run in args.runs for r in load_records(run / "episodes.jsonl")]
        scores = normalised_scores(records, args.reference)
        table = markdown(aggregate(scores, args.reference), args.reference)
    except (OSError, ValueError) as exc:
        print(f"python -m harness.aggregate: error: {exc}", file=sys.stderr)
        return 2
    print(table, end="")
    if args.md is not None:
        args.md.write_text(table)
    if args.plot is not None:
        print(f"performance profiles: {plot_profiles(scores, args.plot, args.reference)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
