"""Statistics across generated buildings: how a policy does over the maps of a kind.

A sweep over ``procedural:KIND:SEED`` maps runs every policy on the same maps and seeds. Per
kind and inflow, each policy's saved time and number guided are averaged over every (map, seed)
episode, with a two-level percentile bootstrap (maps resampled, then seeds within each map) for
the 95% interval, so the interval covers the spread between buildings as well as between
episodes; the difference from pi-Now is paired on (map, seed); and the share of maps on which the
policy's mean saved time beats pi-Now's says how often, building by building, it is ahead.
"""

from __future__ import annotations

from collections import defaultdict
from collections.abc import Sequence
from typing import Any

import numpy as np

from guide_env.domain import parse_domain
from harness.stats import BOOTSTRAP_SEED, LEVEL, N_RESAMPLES, summarise

REFERENCE = "now"  # the policy every other is compared with, map by map
METRICS = ("saved_time", "guided")


def building_kind(domain: str) -> str | None:
    """The kind of a generated map's domain name (``procedural:KIND:SEED``), else None."""
    parsed = parse_domain(domain)
    return None if parsed.is_family else parsed.kind


def nested_bootstrap(per_map: Sequence[np.ndarray]) -> tuple[float, float, float]:
    """Mean of every value and the percentile-bootstrap interval of it, resampling maps and
    then each drawn map's values (fixed rng seed: the same data give the same interval)."""
    values = np.concatenate(per_map)
    if np.all(values == values[0]):
        return float(values.mean()), float(values[0]), float(values[0])
    rng = np.random.default_rng(BOOTSTRAP_SEED)
    n_maps = len(per_map)
    picked = rng.integers(0, n_maps, size=(N_RESAMPLES, n_maps))
    sizes = {a.size for a in per_map}
    if len(sizes) == 1:  # every map ran the same seeds: all resamples at once
        table = np.stack(per_map)
        k = sizes.pop()
        seeds = rng.integers(0, k, size=(N_RESAMPLES, n_maps, k))
        means = table[picked[..., None], seeds].mean(axis=(1, 2))
    else:
        means = np.array(
            [
                np.mean([rng.choice(per_map[m], size=per_map[m].size).mean() for m in row])
                for row in picked
            ]
        )
    lo, hi = np.quantile(means, [(1.0 - LEVEL) / 2.0, (1.0 + LEVEL) / 2.0])
    return float(values.mean()), float(lo), float(hi)


def _stat(per_map: Sequence[np.ndarray]) -> dict[str, float]:
    mean, lo, hi = nested_bootstrap(per_map)
    return {"mean": mean, "ci_low": lo, "ci_high": hi, "n": int(sum(a.size for a in per_map))}


def summarise_sweep(
    records: Sequence[dict[str, Any]],
    policies: Sequence[str] | None = None,
    domains: Sequence[str] | None = None,
) -> dict[str, Any]:
    """:func:`harness.stats.summarise`, with ``buildings`` (:func:`across_buildings`) added
    when generated maps ran: what ``summary.json`` holds."""
    summary = summarise(records, policies, domains)
    rows = across_buildings(records, summary["policies"])
    if rows:
        summary["buildings"] = rows
    return summary


def across_buildings(
    records: Sequence[dict[str, Any]], policies: Sequence[str]
) -> list[dict[str, Any]]:
    """Rows per (kind, inflow) of generated maps: per policy, :data:`METRICS` over maps and
    seeds, and (with pi-Now in the sweep) ``minus_now`` (paired on map and seed) and
    ``beats_now`` (the share of maps whose mean saved time exceeds pi-Now's)."""
    runs: dict[tuple[str, float], dict[str, dict[str, dict[int, dict[str, float]]]]] = defaultdict(
        lambda: defaultdict(lambda: defaultdict(dict))
    )
    for r in records:
        kind = building_kind(r["domain"])
        if kind is not None:
            runs[(kind, float(r["inflow"]))][r["policy"]][r["domain"]][int(r["seed"])] = r
    rows = []
    for (kind, inflow), by_policy in sorted(runs.items()):
        maps = sorted({d for p in by_policy.values() for d in p})
        row: dict[str, Any] = {"kind": kind, "inflow": inflow, "maps": len(maps), "policies": {}}
        for p in [p for p in policies if p in by_policy]:
            episodes = by_policy[p]
            entry: dict[str, Any] = {
                m: _stat(
                    [
                        np.array([e[m] for _, e in sorted(episodes[d].items())])
                        for d in maps
                        if d in episodes
                    ]
                )
                for m in METRICS
            }
            ref = by_policy.get(REFERENCE)
            if ref is not None and p != REFERENCE:
                entry.update(_versus(episodes, ref, maps))
            row["policies"][p] = entry
        rows.append(row)
    return rows


def _versus(
    episodes: dict[str, dict[int, dict[str, float]]],
    ref: dict[str, dict[int, dict[str, float]]],
    maps: list[str],
) -> dict[str, Any]:
    """Saved time minus pi-Now's on the same (map, seed), and the share of maps ahead."""
    diffs, ahead = [], []
    for d in maps:
        seeds = sorted(set(episodes.get(d, {})) & set(ref.get(d, {})))
        if not seeds:
            continue
        a = np.array([episodes[d][s]["saved_time"] for s in seeds])
        b = np.array([ref[d][s]["saved_time"] for s in seeds])
        diffs.append(a - b)
        ahead.append(a.mean() > b.mean())
    if not diffs:
        return {}
    return {"minus_now": _stat(diffs), "beats_now": float(np.mean(ahead))}


def buildings_table(rows: list[dict[str, Any]], policies: Sequence[str]) -> tuple[list, list]:
    """Header and text rows: per (kind, inflow), each policy's saved time with its interval,
    [guided], and the share of maps on which it beats pi-Now."""
    header = ["kind", "inflow", "maps", *policies]
    out = []
    for row in rows:
        cells = [row["kind"], f"{row['inflow']:g}", str(row["maps"])]
        for p in policies:
            e = row["policies"].get(p)
            if e is None:
                cells.append("-")
                continue
            s, g = e["saved_time"], e["guided"]
            text = f"{s['mean']:.1f} ({s['ci_low']:.1f}, {s['ci_high']:.1f}) [{g['mean']:.1f}]"
            if "beats_now" in e:
                text += f" {e['beats_now']:.0%}"
            cells.append(text)
        out.append(cells)
    return header, out
