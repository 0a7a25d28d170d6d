"""The paper's Tables I and II beside a sweep's, and paired differences across sweeps.

``python -m harness.paper_tables OUT [OUT ...]`` reads the records of one or more
``evaluate.py`` runs on the same world (a scripted sweep and a learned one, say: a record depends
only on its policy, domain, inflow and seed, so their seeds pair) and prints Markdown:

- Table I: saved time [guided] per policy and cell, ours (mean and 95% interval over seeds) beside
  the paper's single runs, and our guided count over the paper's;
- Table II: undeployed time [attempted switches], and the robot seconds per attempt and per
  guided visitor, beside the same read off the paper's tables (its deployed time is 1000 s minus
  the undeployed; ours is the recorded deployed time, services carried past the end included);
- ``--pairs vt-now ppo-vt``: each named policy's mean saved time [guided] (``--metric
  net_value``: net value) and the paired differences, bold where the interval excludes 0.

The paper's figures are its Tables I and II (1000 s runs, the robot's own belief filter).
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from harness.report import md_table
from harness.stats import paired_differences, summarise
from harness.sweep import CONFIG_FILE, EPISODES_FILE, load_records, record_key

INFLOWS = (0.025, 0.05, 0.1)
# Table I: saved pedestrian travel time [s] and [guided], per policy, domain and inflow
PAPER_TABLE_I: dict[str, dict[str, tuple[tuple[float, int], ...]]] = {
    "now": {
        "I": ((27, 17), (79, 26), (132, 36)),
        "II": ((46, 14), (135, 26), (168, 32)),
        "III": ((169, 20), (546, 28), (353, 31)),
    },
    "uncertainty": {
        "I": ((85, 13), (175, 22), (306, 24)),
        "II": ((121, 5), (204, 19), (254, 11)),
        "III": ((198, 14), (551, 22), (397, 17)),
    },
    "v0": {
        "I": ((78, 14), (233, 24), (270, 27)),
        "II": ((90, 8), (325, 17), (515, 19)),
        "III": ((240, 15), (597, 25), (878, 19)),
    },
    "vt": {
        "I": ((149, 10), (261, 19), (510, 20)),
        "II": ((247, 6), (394, 16), (780, 12)),
        "III": ((289, 10), (641, 19), (916, 19)),
    },
}
# Table II, domain III: undeployed robot time [s] and [attempted task switches]
PAPER_TABLE_II: dict[str, tuple[tuple[float, int], ...]] = {
    "now": ((346, 34), (308, 46), (44, 50)),
    "uncertainty": ((716, 25), (696, 27), (505, 31)),
    "v0": ((546, 45), (503, 44), (324, 43)),
    "vt": ((726, 29), (706, 35), (505, 35)),
}
PAPER_DURATION = 1000.0  # [s] each of the paper's runs


def merged_records(outs: Sequence[Path]) -> list[dict[str, Any]]:
    """The records of every run folder, checked to share one world (each record once)."""
    worlds, records, seen = {}, [], set()
    for out in outs:
        config = json.loads((out / CONFIG_FILE).read_text())
        worlds[str(out)] = config["world_config"]
        for r in load_records(out / EPISODES_FILE):
            if record_key(r) not in seen:
                seen.add(record_key(r))
                records.append(r)
    if len({json.dumps(w, sort_keys=True) for w in worlds.values()}) > 1:
        raise ValueError(f"the runs' worlds differ ({', '.join(worlds)}): their seeds do not pair")
    return records


def _cells(summary: dict[str, Any]) -> dict[tuple[str, float, str], dict[str, Any]]:
    return {(c["domain"], c["inflow"], c["policy"]): c["metrics"] for c in summary["cells"]}


def _mean(cell: dict[str, Any], metric: str) -> float:
    return cell[metric]["mean"]


def _interval(stat: dict[str, float]) -> str:
    return f"{stat['mean']:.0f} ({stat['ci_low']:.0f}, {stat['ci_high']:.0f})"


def table_one(summary: dict[str, Any]) -> str:
    """Saved time (interval) [guided], ours beside the paper's, per cell and policy."""
    cells = _cells(summary)
    pols = [p for p in summary["policies"] if p in PAPER_TABLE_I]
    head = ["domain", "inflow"] + [f"{p}: ours / paper / guided ratio" for p in pols]
    rows = []
    for d in (d for d in ("I", "II", "III") if d in summary["domains"]):
        for k, f in enumerate(INFLOWS):
            row = [d, f"{f}"]
            for p in pols:
                c = cells.get((d, f, p))
                if c is None:
                    row.append("")
                    continue
                saved, guided = PAPER_TABLE_I[p][d][k]
                ours = f"{_interval(c['saved_time'])} [{_mean(c, 'guided'):.1f}]"
                ratio = _mean(c, "guided") / guided
                row.append(f"{ours} / {saved:.0f} [{guided}] / {ratio:.2f}")
            rows.append(row)
    return md_table(head, rows)


def robot_seconds(deployed: float, attempts: float, guided: float) -> tuple[float, float]:
    """[s] robot time per attempted switch and per guided visitor."""
    return deployed / max(attempts, 1e-9), deployed / max(guided, 1e-9)


def table_two(summary: dict[str, Any], domain: str = "III") -> str:
    """Undeployed [attempts], s per attempt, s per guided, ours beside the paper's."""
    cells = _cells(summary)
    head = ["policy", "inflow", "ours: undeployed [attempts]", "ours: s / attempt"]
    head += ["ours: s / guided", "paper: undeployed [attempts]", "paper: s / attempt"]
    head += ["paper: s / guided"]
    rows = []
    for p in (p for p in summary["policies"] if p in PAPER_TABLE_II):
        for k, f in enumerate(INFLOWS):
            c = cells.get((domain, f, p))
            if c is None:
                continue
            per_attempt, per_guided = robot_seconds(
                _mean(c, "deployed_time"), _mean(c, "attempted_switches"), _mean(c, "guided")
            )
            undeployed, attempts = PAPER_TABLE_II[p][k]
            guided = PAPER_TABLE_I[p][domain][k][1]
            paper = robot_seconds(PAPER_DURATION - undeployed, attempts, guided)
            ours = f"{_mean(c, 'undeployed_time'):.0f} [{_mean(c, 'attempted_switches'):.1f}]"
            rows.append([p, f"{f}", ours, f"{per_attempt:.1f}", f"{per_guided:.1f}"])
            rows[-1] += [f"{undeployed:.0f} [{attempts}]", f"{paper[0]:.1f}", f"{paper[1]:.1f}"]
    return md_table(head, rows)


def paired_table(
    records: list[dict[str, Any]], pairs: Sequence[str], metric: str = "saved_time"
) -> str:
    """Per cell: the mean of ``metric`` [guided] of every policy the pairs name, then ``a - b``
    paired on seed for each pair ``"a-b"`` (bold where the interval excludes 0)."""
    by_cell: dict[tuple[str, float, str], dict[int, dict[str, Any]]] = {}
    for r in records:
        by_cell.setdefault((r["domain"], float(r["inflow"]), r["policy"]), {})[int(r["seed"])] = r
    split = [pair.split("-", 1) for pair in pairs]
    named = list(dict.fromkeys(p for pair in split for p in pair))
    grid = sorted({(d, f) for d, f, _ in by_cell}, key=lambda x: (len(x[0]), x[0], x[1]))
    rows = []
    for d, f in grid:
        cells = {p: by_cell.get((d, f, p), {}) for p in named}
        row = [d, f"{f}"]
        for p in named:
            runs = list(cells[p].values())
            mean = sum(float(r[metric]) for r in runs) / max(len(runs), 1)
            guided = sum(r["guided"] for r in runs) / max(len(runs), 1)
            row.append(f"{mean:.0f} [{guided:.1f}]" if runs else "")
        for a, b in split:
            of = {p: {s: float(r[metric]) for s, r in cells[p].items()} for p in (a, b)}
            diff = paired_differences(of[a], of[b])
            if diff is None:
                row.append("")
                continue
            text = f"{diff['mean']:+.0f} ({diff['ci_low']:+.0f}, {diff['ci_high']:+.0f})"
            row.append(f"**{text}**" if diff["ci_low"] > 0 or diff["ci_high"] < 0 else text)
        rows.append(row)
    head = ["domain", "inflow", *named, *(f"{a} - {b}" for a, b in split)]
    return md_table(head, rows)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m harness.paper_tables", description=__doc__.splitlines()[0]
    )
    parser.add_argument("outs", nargs="+", type=Path, help="evaluate.py run folders")
    parser.add_argument("--pairs", nargs="*", default=[], help="paired differences, e.g. vt-now")
    parser.add_argument("--metric", default="saved_time", help="of the pairs (or net_value, ...)")
    args = parser.parse_args(argv)
    try:
        records = merged_records(args.outs)
    except (OSError, ValueError, KeyError) as exc:
        print(f"python -m harness.paper_tables: error: {exc}", file=sys.stderr)
        return 2
    summary = summarise(records)
    print("## Table I: saved time [guided], ours beside the paper's\n\n" + table_one(summary))
    if "III" in summary["domains"]:
        print(
            "\n## Table II, domain III: robot time, ours beside the paper's\n\n"
            + table_two(summary)
        )
    if args.pairs:
        table = paired_table(records, args.pairs, args.metric)
        print(f"\n## {args.metric} [guided] and paired differences\n\n{table}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
