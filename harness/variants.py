"""Agent variants side by side, paired against reference policies: for choosing settings.

``python -m harness.variants OUT [OUT ...] --against now v0`` reads the records of one or more
``evaluate.py`` runs on the same world (typically ``--validation`` runs of ``vt:key=value``
variants beside ``now`` and ``v0``) and prints, per inflow, one Markdown table: a row per
policy and, per domain, its saved time minus each reference's, paired on seed (mean and 95%
interval, bold where the interval excludes 0), its undeployed time and its attempted switches.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from harness.paper_tables import merged_records
from harness.report import md_table
from harness.stats import paired_differences

_Runs = dict[tuple[str, float, str], dict[int, dict[str, Any]]]  # (domain, inflow, policy): seed


def _by_cell(records: Sequence[dict[str, Any]]) -> _Runs:
    out: _Runs = {}
    for r in records:
        out.setdefault((r["domain"], float(r["inflow"]), r["policy"]), {})[int(r["seed"])] = r
    return out


def _difference(a: dict[int, dict[str, Any]], b: dict[int, dict[str, Any]], metric: str) -> str:
    diff = paired_differences(
        {s: float(r[metric]) for s, r in a.items()}, {s: float(r[metric]) for s, r in b.items()}
    )
    if diff is None:
        return ""
    text = f"{diff['mean']:+.0f} ({diff['ci_low']:+.0f}, {diff['ci_high']:+.0f})"
    return f"**{text}**" if diff["ci_low"] > 0 or diff["ci_high"] < 0 else text


def _mean(runs: dict[int, dict[str, Any]], metric: str) -> str:
    if not runs:
        return ""
    return f"{sum(float(r[metric]) for r in runs.values()) / len(runs):.1f}"


def variants_table(
    records: Sequence[dict[str, Any]], inflow: float, against: Sequence[str], metric: str
) -> str:
    """One inflow's table: a row per policy, per domain the paired differences of ``metric``
    against each of ``against``, the mean undeployed time [s] and attempted switches."""
    runs = _by_cell(records)
    domains = sorted({d for d, f, _ in runs if f == inflow}, key=lambda d: (len(d), d))
    policies = list(dict.fromkeys(p for _, f, p in runs if f == inflow))
    head = ["policy"]
    for d in domains:
        head += [*(f"{d}: - {ref}" for ref in against), f"{d}: undeployed", f"{d}: attempts"]
    rows = []
    for p in policies:
        row = [f"`{p}`"]
        for d in domains:
            mine = runs.get((d, inflow, p), {})
            for ref in against:
                row.append(
                    "" if ref == p else _difference(mine, runs.get((d, inflow, ref), {}), metric)
                )
            row += [_mean(mine, "undeployed_time"), _mean(mine, "attempted_switches")]
        rows.append(row)
    return md_table(head, rows)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m harness.variants", description=__doc__.splitlines()[0]
    )
    parser.add_argument("outs", nargs="+", type=Path, help="evaluate.py run folders")
    parser.add_argument("--against", nargs="+", default=["now", "v0"], help="reference policies")
    parser.add_argument("--metric", default="saved_time", help="of the differences")
    args = parser.parse_args(argv)
    try:
        records = merged_records(args.outs)
        if records and args.metric not in records[0]:
            raise ValueError(f"argument --metric: no metric {args.metric!r} in the records")
    except (OSError, ValueError, KeyError) as exc:
        print(f"python -m harness.variants: error: {exc}", file=sys.stderr)
        return 2
    for inflow in sorted({float(r["inflow"]) for r in records}):
        seeds = len({int(r["seed"]) for r in records if float(r["inflow"]) == inflow})
        print(f"\n## {args.metric} minus the references', paired: {inflow}/s, {seeds} seeds\n")
        print(variants_table(records, inflow, args.against, args.metric))
    return 0


if __name__ == "__main__":
    sys.exit(main())
