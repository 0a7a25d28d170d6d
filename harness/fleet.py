"""Fleets: sweeps of the same cells with 1, 2, ... robots side by side.

    python -m harness.fleet out/fleet-1 out/fleet-2 out/fleet-3 out/fleet-4 [--md fleet.md]

reads the sweeps' records (``evaluate.py --robots N --out ...``, each of one N; the same world and
seeds) and prints, per domain, inflow, policy and fleet size: the saved time and guided
visitors (means over seeds with 95% bootstrap intervals), the undeployed time per robot, and the
marginal saved time of the N-th robot: the paired difference, seed by seed, between the fleet of
N robots and the fleet of N - 1.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

from harness.stats import describe, paired_differences
from harness.sweep import load_records, record_key

# the sweeps' settings that must agree for their fleets to be compared
SAME = ("world_config", "seeds", "first_seed", "agent_seed")


class FleetError(ValueError):
    """Sweeps that cannot be set side by side; the message names the folder and the field."""


def read_fleets(folders: list[Path]) -> dict[int, list[dict[str, Any]]]:
    """The sweeps' records by fleet size (``robots`` in each ``config.json``, 1 if absent); the
    sweeps must agree on :data:`SAME`, and those of one size run different episodes (other
    policies, say)."""
    fleets: dict[int, list[dict[str, Any]]] = {}
    first: dict[str, Any] | None = None
    for folder in folders:
        path = folder / "config.json"
        try:
            config = json.loads(path.read_text())
        except (OSError, json.JSONDecodeError) as exc:
            raise FleetError(f"{path}: cannot read the sweep's configuration: {exc}") from exc
        robots = int(config.get("robots", 1))
        first = first or config
        for name in SAME:
            if config.get(name) != first.get(name):
                raise FleetError(f"{folder}: {name} differs from {folders[0]}'s")
        records = fleets.setdefault(robots, [])
        keys = {record_key(r) for r in records}
        more = load_records(folder / "episodes.jsonl")
        if any(record_key(r) in keys for r in more):
            raise FleetError(f"{folder}: repeats episodes of another sweep of {robots} robot(s)")
        records.extend(more)
    return dict(sorted(fleets.items()))


def fleet_rows(fleets: dict[int, list[dict[str, Any]]]) -> list[dict[str, Any]]:
    """One row per (domain, inflow, policy, fleet size): saved time and guided (described over
    seeds), undeployed time per robot, and the marginal saved time of the fleet's last robot
    against the next smaller fleet given (None for the smallest)."""
    cells: dict[tuple[str, float, str, int], dict[int, dict[str, Any]]] = {}
    for robots, records in fleets.items():
        for r in records:
            cells.setdefault((r["domain"], r["inflow"], r["policy"], robots), {})[r["seed"]] = r
    sizes = list(fleets)
    rows = []
    for (domain, inflow, policy, robots), by_seed in sorted(cells.items()):
        smaller = sizes[sizes.index(robots) - 1] if sizes.index(robots) else None
        before = cells.get((domain, inflow, policy, smaller), {}) if smaller else {}
        saved = {s: r["saved_time"] for s, r in by_seed.items()}
        rows.append(
            {
                "domain": domain,
                "inflow": inflow,
                "policy": policy,
                "robots": robots,
                "saved_time": describe(list(saved.values())),
                "guided": describe([r["guided"] for r in by_seed.values()]),
                "undeployed_per_robot": describe(
                    [r["undeployed_time"] / robots for r in by_seed.values()]
                ),
                "marginal_saved_time": paired_differences(
                    saved, {s: r["saved_time"] for s, r in before.items()}
                )
                if before
                else None,
                "marginal_over": smaller,
            }
        )
    return rows


def _ci(d: dict[str, float] | None, digits: int = 0) -> str:
    if d is None:
        return "-"
    return f"{d['mean']:.{digits}f} ({d['ci_low']:.{digits}f}, {d['ci_high']:.{digits}f})"


def fleet_markdown(rows: list[dict[str, Any]]) -> str:
    """The rows as a markdown table."""
    lines = [
        "| domain, inflow | policy | robots | saved time (s) [guided] | undeployed per robot (s) "
        "| marginal saved time of the last robot (s) |",
        "|---|---|---|---|---|---|",
    ]
    for r in rows:
        saved = f"{_ci(r['saved_time'])} [{r['guided']['mean']:.1f}]"
        lines.append(
            f"| {r['domain']}, {r['inflow']:g} | {r['policy']} | {r['robots']} | {saved} "
            f"| {r['undeployed_per_robot']['mean']:.0f} | {_ci(r['marginal_saved_time'])} |"
        )
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m harness.fleet", description=__doc__.splitlines()[0]
    )
    parser.add_argument("runs", nargs="+", type=Path, help="sweep folders, one fleet size each")
    parser.add_argument("--md", type=Path, help="also write the table to this markdown file")
    args = parser.parse_args(argv)
    try:
        table = fleet_markdown(fleet_rows(read_fleets(args.runs)))
    except (FleetError, OSError, ValueError) as exc:
        print(f"python -m harness.fleet: error: {exc}", file=sys.stderr)
        return 2
    print(table, end="")
    if args.md is not None:
        args.md.write_text(table)
    return 0


if __name__ == "__main__":
    sys.exit(main())
