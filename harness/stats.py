"""Summary statistics of a sweep: means over seeds with percentile-bootstrap 95% confidence
intervals, paired differences between policies on the same seeds (common random numbers make
these far tighter than the difference of two intervals), and the paper's table shapes:
Table I "saved time [guided]" and Table II "undeployed time [attempted switches]".

Everything here is deterministic: records are sorted by key first and every bootstrap uses the
same fixed rng seed, so a summary depends only on the records, not on their order.
"""

from __future__ import annotations

import inspect
from collections import defaultdict
from collections.abc import Sequence
from itertools import combinations
from typing import Any

import numpy as np
from scipy import stats

# scipy's name for the bootstrap's generator: rng from 1.15, random_state before
RNG = "rng" if "rng" in inspect.signature(stats.bootstrap).parameters else "random_state"
N_RESAMPLES = 2000
LEVEL = 0.95
BOOTSTRAP_SEED = 20240601
TABLE_METRICS: dict[str, tuple[str, str, str]] = {
    "table_1": ("Table I: saved time [guided]", "saved_time", "guided"),
    "table_2": (
        "Table II: undeployed time [attempted switches]",
        "undeployed_time",
        "attempted_switches",
    ),
}
OPTION_TABLES: dict[str, tuple[str, str, str]] = {
    "table_3": ("Declined offers [attempted switches]", "refused_offers", "attempted_switches"),
    "table_4": (
        "Distance driven, m [approach time median, s]",
        "distance_driven",
        "approach_time_median",
    ),
}
"""The tables a sweep's summary adds where an option of the world shows: where some visitor
declined an offer (``acceptance`` < 1), where the robot drove (``robot_motion="drive"``); each
where some record's main metric is not 0."""
TABLES = ("table_1", "table_2", *OPTION_TABLES)  # in the order they are shown, where present
PAIRED_METRICS: tuple[str, ...] = (
    "saved_time",
    "guided",
    "undeployed_time",
    "attempted_switches",
    "net_value",
)
NON_METRICS = frozenset({"policy", "domain", "inflow", "seed", "wall_time"})


def bootstrap_ci(
    values: Sequence[float] | np.ndarray,
    n_resamples: int = N_RESAMPLES,
    level: float = LEVEL,
    seed: int = BOOTSTRAP_SEED,
) -> tuple[float, float]:
    """Percentile-bootstrap confidence interval of the mean of ``values``
    (``scipy.stats.bootstrap``): ``n_resamples`` resamples with replacement (fixed ``seed``: the
    same values always give the same interval), the ``(1 - level) / 2`` and ``(1 + level) / 2``
    quantiles of their means. A single value (or all equal) gives the degenerate interval
    ``(v, v)``."""
    x = np.asarray(values, dtype=float)
    if x.size == 0:
        raise ValueError("bootstrap_ci needs at least one value")
    if x.size == 1 or np.all(x == x[0]):
        return float(x[0]), float(x[0])
    ci = stats.bootstrap(
        (x,),
        np.mean,
        n_resamples=n_resamples,
        confidence_level=level,
        method="percentile",
        **{RNG: np.random.default_rng(seed)},
    ).confidence_interval
    return float(ci.low), float(ci.high)


def describe(values: Sequence[float] | np.ndarray) -> dict[str, float]:
    """Mean, bootstrap CI and count of ``values``."""
    x = np.asarray(values, dtype=float)
    lo, hi = bootstrap_ci(x)
    return {"mean": float(x.mean()), "ci_low": lo, "ci_high": hi, "n": int(x.size)}


def _sorted(records: Sequence[dict[str, Any]]) -> list[dict[str, Any]]:
    return sorted(
        records, key=lambda r: (r["policy"], r["domain"], float(r["inflow"]), int(r["seed"]))
    )


def paired_differences(a: dict[int, float], b: dict[int, float]) -> dict[str, float] | None:
    """Mean and bootstrap CI of ``a[s] - b[s]`` over the seeds both have (None if none):
    each seed's difference is taken first, so the shared pedestrians cancel out."""
    seeds = sorted(set(a) & set(b))
    if not seeds:
        return None
    return describe([a[s] - b[s] for s in seeds])


def _order(values: list[Any], preferred: Sequence[Any] | None) -> list[Any]:
    if preferred is None:
        return sorted(values)
    return [p for p in preferred if p in values] + sorted(v for v in values if v not in preferred)


_Cells = dict[tuple[str, float, str], list[dict[str, Any]]]  # (domain, inflow, policy): records


def summarise(
    records: Sequence[dict[str, Any]],
    policies: Sequence[str] | None = None,
    domains: Sequence[str] | None = None,
) -> dict[str, Any]:
    """The sweep's summary as plain data (what ``summary.json`` holds):

    - ``cells``: per (domain, inflow, policy), every metric's mean, CI and count over seeds;
    - ``table_1`` / ``table_2``: rows (domain, inflow) x columns (policies) of the two metrics
      the paper's tables show, each as mean and CI; ``table_3`` likewise of the declined
      offers, where some visitor declined one, and ``table_4`` of the distance driven and the
      approach times, where the robot drove (:data:`OPTION_TABLES`);
    - ``paired``: per (domain, inflow, metric) and pair of policies (a, b), the paired
      difference a - b over the seeds both ran.

    ``policies`` and ``domains`` fix the column and row order (the command line's order).
    """
    recs = _sorted(records)
    by_cell: _Cells = defaultdict(list)
    for r in recs:
        by_cell[(r["domain"], float(r["inflow"]), r["policy"])].append(r)
    pols = _order(sorted({r["policy"] for r in recs}), policies)
    doms = _order(sorted({r["domain"] for r in recs}), domains)
    inflows = sorted({float(r["inflow"]) for r in recs})
    metrics = sorted({k for r in recs for k in r if k not in NON_METRICS})
    grid = [(d, f) for d in doms for f in inflows]  # the tables' rows, in order

    cells = _cell_stats(by_cell, grid, pols, metrics)
    summary: dict[str, Any] = {
        "policies": pols,
        "domains": doms,
        "inflows": inflows,
        "bootstrap": {"n_resamples": N_RESAMPLES, "level": LEVEL, "seed": BOOTSTRAP_SEED},
        "cells": cells,
    }
    cell_of = {(c["domain"], c["inflow"], c["policy"]): c for c in cells}
    tables = dict(TABLE_METRICS)
    for name, shape in OPTION_TABLES.items():
        if any(r.get(shape[1], 0) for r in recs):
            tables[name] = shape
    for name, (title, main, bracket) in tables.items():
        rows = _table_rows(cell_of, grid, pols, main, bracket)
        summary[name] = {"title": title, "main": main, "bracket": bracket, "rows": rows}
    summary["paired"] = _paired(by_cell, grid, pols)
    return summary


def _cell_stats(
    by_cell: _Cells, grid: list[tuple[str, float]], pols: list[str], metrics: list[str]
) -> list[dict[str, Any]]:
    """Every metric's mean, CI and count over seeds, per cell that ran."""
    cells = []
    for d, f in grid:
        for p in pols:
            rows = by_cell.get((d, f, p))
            if not rows:
                continue
            stats = {m: describe([r[m] for r in rows]) for m in metrics if m in rows[0]}
            cells.append({"domain": d, "inflow": f, "policy": p, "n": len(rows), "metrics": stats})
    return cells


def _table_rows(
    cell_of: dict[tuple[str, float, str], dict[str, Any]],
    grid: list[tuple[str, float]],
    pols: list[str],
    main: str,
    bracket: str,
) -> list[dict[str, Any]]:
    """A table's rows: per (domain, inflow) that ran, each policy's two metrics."""
    rows = []
    for d, f in grid:
        entries: dict[str, Any] = {}
        for p in pols:
            c = cell_of.get((d, f, p))
            if c is not None:
                entries[p] = {"n": c["n"], main: c["metrics"][main], bracket: c["metrics"][bracket]}
        if entries:
            rows.append({"domain": d, "inflow": f, "policies": entries})
    return rows


def _paired(
    by_cell: _Cells, grid: list[tuple[str, float]], pols: list[str]
) -> list[dict[str, Any]]:
    """Paired differences per (domain, inflow, metric) and pair of policies."""
    paired = []
    for d, f in grid:
        for m in PAIRED_METRICS:
            per_policy = {
                p: {int(r["seed"]): float(r[m]) for r in by_cell.get((d, f, p), [])} for p in pols
            }
            for a, b in combinations(pols, 2):
                diff = paired_differences(per_policy[a], per_policy[b])
                if diff is not None:
                    pair = {"domain": d, "inflow": f, "metric": m, "policy_a": a, "policy_b": b}
                    paired.append({**pair, **diff})
    return paired
