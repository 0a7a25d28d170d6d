"""Fleets in the benchmark: ``--robots N`` sweeps, and their table side by side."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from harness.command import main as guideinit
from harness.fleet import FleetError, fleet_markdown, fleet_rows, read_fleets
from harness.stats import paired_differences
from harness.sweep import SweepConfig, SweepError, load_records, validate

SWEEP = ["--policy", "now", "vt", "--domain", "II", "--inflow", "0.1", "--seeds", "3"]
SWEEP += ["--duration", "150", "--workers", "1", "--no-plots"]


@pytest.fixture(scope="module")
def fleets(tmp_path_factory: pytest.TempPathFactory) -> list[Path]:
    root = tmp_path_factory.mktemp("fleets")
    folders = []
    for n in (1, 2, 3):
        out = root / f"fleet-{n}"
        assert guideinit(["evaluate", *SWEEP, "--robots", str(n), "--out", str(out)]) == 0
        folders.append(out)
    return folders


def test_a_fleet_sweep_runs_every_robot_and_says_so(fleets: list[Path]) -> None:
    one, two, _ = fleets
    assert "robots" not in json.loads((one / "config.json").read_text())  # as before fleets
    assert json.loads((two / "config.json").read_text())["robots"] == 2
    solo, pair = (load_records(f / "episodes.jsonl") for f in (one, two))
    assert [r["seed"] for r in solo] == [r["seed"] for r in pair]
    # two robots serve more of the same visitors
    assert sum(r["guided"] for r in pair) > sum(r["guided"] for r in solo)
    assert sum(r["attempted_switches"] for r in pair) > sum(r["attempted_switches"] for r in solo)
    # each robot is idle at most the episode's 150 s; two are idle longer than one in all
    assert all(r["undeployed_time"] <= 2 * 150.0 for r in pair)
    assert sum(r["undeployed_time"] for r in pair) > sum(r["undeployed_time"] for r in solo)


def test_the_fleet_table_pairs_each_size_with_the_next_smaller(fleets: list[Path]) -> None:
    rows = fleet_rows(read_fleets(list(reversed(fleets))))  # any order of folders
    assert [(r["policy"], r["robots"]) for r in rows] == [
        (p, n) for p in ("now", "vt") for n in (1, 2, 3)
    ]
    records = {
        n: load_records(f / "episodes.jsonl") for n, f in zip((1, 2, 3), fleets, strict=True)
    }

    def saved(n: int, policy: str) -> dict[int, float]:
        return {r["seed"]: r["saved_time"] for r in records[n] if r["policy"] == policy}

    for row in rows:
        n, policy = row["robots"], row["policy"]
        if n == 1:
            assert row["marginal_saved_time"] is None
            continue
        expected = paired_differences(saved(n, policy), saved(n - 1, policy))
        assert row["marginal_saved_time"] == expected and row["marginal_over"] == n - 1
        undeployed = [r["undeployed_time"] / n for r in records[n] if r["policy"] == policy]
        assert row["undeployed_per_robot"]["mean"] == pytest.approx(sum(undeployed) / 3)
    table = fleet_markdown(rows)
    assert table.count("\n") == 2 + len(rows) and "| II, 0.1 | now | 3 |" in table


def test_sweeps_that_differ_are_refused(fleets: list[Path], tmp_path: Path) -> None:
    with pytest.raises(FleetError, match="repeats episodes of another sweep of 1 robot"):
        read_fleets([fleets[0], fleets[0]])
    other = tmp_path / "other"
    assert (
        guideinit(["evaluate", *SWEEP, "--seeds", "2", "--robots", "4", "--out", str(other)]) == 0
    )
    with pytest.raises(FleetError, match="seeds differs"):
        read_fleets([fleets[0], other])
    with pytest.raises(SweepError, match=r"--robots: must be in \[1, 8\]"):
        validate(SweepConfig(policies=("now",), domains=("II",), robots=0))


def test_sweeps_of_one_size_with_other_policies_are_pooled(fleets: list[Path], tmp_path: Path):
    extra = tmp_path / "uncertainty-2"
    argv = ["evaluate", *SWEEP, "--policy", "uncertainty", "--robots", "2", "--out", str(extra)]
    assert guideinit(argv) == 0
    pooled = read_fleets([fleets[1], extra])[2]
    assert {r["policy"] for r in pooled} == {"now", "vt", "uncertainty"} and len(pooled) == 9
