"""The paper's tables beside a run's: the figures, the robot seconds, merging runs, pairing."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from harness import paper_tables
from harness.stats import summarise
from harness.sweep import CONFIG_FILE, EPISODES_FILE


def _record(policy: str, domain: str, inflow: float, seed: int, **metrics: float) -> dict:
    base = {"saved_time": 100.0, "guided": 20, "deployed_time": 500.0, "net_value": 100.0}
    base |= {"undeployed_time": 500.0, "attempted_switches": 25}
    return {"policy": policy, "domain": domain, "inflow": inflow, "seed": seed, **base, **metrics}


def _run(folder: Path, records: list[dict], world: dict | None = None) -> Path:
    folder.mkdir()
    (folder / CONFIG_FILE).write_text(json.dumps({"world_config": world or {"kappa": 0.0}}))
    (folder / EPISODES_FILE).write_text("".join(json.dumps(r) + "\n" for r in records))
    return folder


def test_the_papers_figures_are_its_tables():
    assert paper_tables.PAPER_TABLE_I["now"]["I"][2] == (132, 36)
    assert paper_tables.PAPER_TABLE_I["vt"]["III"][2] == (916, 19)
    assert paper_tables.PAPER_TABLE_II["v0"][0] == (546, 45)
    for table in paper_tables.PAPER_TABLE_I.values():
        assert set(table) == {"I", "II", "III"} and all(len(v) == 3 for v in table.values())


def test_robot_seconds_per_attempt_and_per_guided_visitor():
    assert paper_tables.robot_seconds(600.0, 30, 20) == (20.0, 30.0)
    # the paper's pi-Now at 0.05/s in domain III: 1000 - 308 s deployed, 46 attempts, 28 guided
    per_attempt, per_guided = paper_tables.robot_seconds(1000 - 308, 46, 28)
    assert round(per_attempt, 1) == 15.0 and round(per_guided, 1) == 24.7


def test_table_two_sets_ours_beside_the_papers():
    records = [_record("now", "III", 0.05, s, deployed_time=400.0 + 40 * s) for s in range(3)]
    text = paper_tables.table_two(summarise(records))
    row = next(line for line in text.splitlines() if line.startswith("| now | 0.05"))
    cells = [c.strip() for c in row.strip("|").split("|")]
    # ours: 440 s deployed over 25 attempts and 20 guided; the paper's: 692 s, 46 and 28
    assert cells[2:] == ["500 [25.0]", "17.6", "22.0", "308 [46]", "15.0", "24.7"]


def test_table_one_gives_the_guided_ratio():
    records = [_record("now", "I", 0.1, s, guided=18) for s in range(4)]
    text = paper_tables.table_one(summarise(records))
    assert "/ 132 [36] / 0.50" in text


def test_runs_merge_when_their_worlds_agree_and_pair_on_seed(tmp_path):
    a = _run(tmp_path / "a", [_record("now", "II", 0.05, s, saved_time=10.0 * s) for s in range(5)])
    b = _run(
        tmp_path / "b", [_record("vt", "II", 0.05, s, saved_time=10.0 * s + 7) for s in range(5)]
    )
    records = paper_tables.merged_records([a, b, a])  # a run given twice counts once
    assert len(records) == 10
    text = paper_tables.paired_table(records, ["vt-now"])
    assert "| II | 0.05 | 27 [20.0] | 20 [20.0] | **+7 (+7, +7)** |" in text
    c = _run(tmp_path / "c", [_record("v0", "II", 0.05, 0)], world={"kappa": 0.5})
    with pytest.raises(ValueError, match="worlds differ"):
        paper_tables.merged_records([a, c])


def test_the_command_prints_the_tables_and_refuses_a_missing_run(tmp_path, capsys):
    run = _run(
        tmp_path / "a", [_record(p, "III", 0.05, s) for p in ("now", "vt") for s in range(3)]
    )
    assert paper_tables.main([str(run), "--pairs", "vt-now"]) == 0
    out = capsys.readouterr().out
    assert "Table I" in out and "Table II" in out and "vt - now" in out
    assert paper_tables.main([str(tmp_path / "missing")]) == 2
    assert "error" in capsys.readouterr().err
