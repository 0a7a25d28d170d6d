"""Statistics across generated buildings, and evaluate.py on a family of them."""

from __future__ import annotations

import io
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from harness.buildings import (
    across_buildings,
    building_kind,
    nested_bootstrap,
    summarise_sweep,
)
from harness.report import markdown, print_tables
from harness.sweep import SweepError, canonical_domains

ROOT = Path(__file__).resolve().parents[1]


def _records() -> list[dict]:
    """Two kinds x 3 maps x 2 seeds for now and vt, with known saved times: vt beats now on
    two of the three corridor maps and on none of the room maps."""
    out = []
    for kind, gains in (("corridors", (5.0, 3.0, -2.0)), ("rooms", (-1.0, -4.0, 0.0))):
        for m, gain in enumerate(gains):
            for seed in range(2):
                base = 100.0 * (m + 1) + seed
                for policy, saved in (("now", base), ("vt", base + gain)):
                    out.append(
                        {
                            "policy": policy,
                            "domain": f"procedural:{kind}:{m}",
                            "inflow": 0.05,
                            "seed": seed,
                            "saved_time": saved,
                            "guided": 10.0 + m,
                            "undeployed_time": 500.0,
                            "attempted_switches": 12.0,
                            "net_value": saved,
                            "wall_time": 0.1,
                        }
                    )
    return out


def test_across_buildings__means_paired_differences_and_shares():
    rows = across_buildings(_records(), ["now", "vt"])
    assert [(r["kind"], r["inflow"], r["maps"]) for r in rows] == [
        ("corridors", 0.05, 3),
        ("rooms", 0.05, 3),
    ]
    corridors, rooms = rows
    now, vt = corridors["policies"]["now"], corridors["policies"]["vt"]
    assert now["saved_time"]["mean"] == pytest.approx(np.mean([100, 101, 200, 201, 300, 301]))
    assert now["saved_time"]["n"] == 6 and "beats_now" not in now
    assert vt["minus_now"]["mean"] == pytest.approx(2.0)
    assert vt["beats_now"] == pytest.approx(2 / 3)
    assert rooms["policies"]["vt"]["beats_now"] == 0.0
    for stat in (now["saved_time"], vt["minus_now"], vt["guided"]):
        assert stat["ci_low"] <= stat["mean"] <= stat["ci_high"]
    # the interval spans the spread between maps, not only between seeds
    assert now["saved_time"]["ci_high"] - now["saved_time"]["ci_low"] > 50.0
    assert across_buildings(_records(), ["now", "vt"]) == rows  # deterministic


def test_nested_bootstrap__degenerate_and_uneven_maps():
    assert nested_bootstrap([np.array([3.0, 3.0]), np.array([3.0])]) == (3.0, 3.0, 3.0)
    mean, lo, hi = nested_bootstrap([np.array([1.0, 2.0]), np.array([10.0])])
    assert mean == pytest.approx(13 / 3) and lo < mean < hi


def test_summary_and_report_show_the_buildings_table_not_a_row_per_map():
    summary = summarise_sweep(_records(), ["now", "vt"])
    assert len(summary["buildings"]) == 2
    md = markdown(summary)
    assert "Across generated buildings" in md and "| corridors | 0.05 | 3 |" in md
    stream = io.StringIO()
    print_tables(summary, stream)
    text = stream.getvalue()
    assert "Across generated buildings" in text and "corridors" in text
    assert "procedural:corridors:0" not in text  # per-map rows stay in the files
    assert "procedural:corridors:0" in md
    assert "buildings" not in summarise_sweep([{**r, "domain": "II"} for r in _records()])


def test_domain_names_of_generated_buildings():
    assert building_kind("procedural:rooms") is None and building_kind("II") is None
    assert building_kind("procedural:open:12") == "open"
    names = [d.name for d in canonical_domains(["procedural:open", "II"], maps=2, pool=1)]
    assert names == ["procedural:open:1000000", "procedural:open:1000001", "II"]
    with pytest.raises(SweepError, match="unknown building kind"):
        canonical_domains(["procedural:castle"])


def test_evaluate_runs_a_family_of_generated_buildings(tmp_path):
    out = tmp_path / "eval"
    proc = subprocess.run(
        [
            sys.executable,
            "evaluate.py",
            "--policy",
            "now",
            "keep",
            "--domain",
            "procedural:corridors",
            "--maps",
            "2",
            "--seeds",
            "2",
            "--inflow",
            "0.1",
            "--duration",
            "120",
            "--workers",
            "1",
            "--no-plots",
            "--out",
            str(out),
        ],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=900,
    )
    assert proc.returncode == 0, proc.stderr
    assert "Across generated buildings" in proc.stdout
    summary = json.loads((out / "summary.json").read_text())
    assert summary["domains"] == ["procedural:corridors:0", "procedural:corridors:1"]
    (row,) = summary["buildings"]
    assert row["kind"] == "corridors" and row["maps"] == 2
    assert row["policies"]["keep"]["saved_time"]["mean"] == 0.0
    records = [json.loads(line) for line in (out / "episodes.jsonl").read_text().splitlines()]
    now = {
        d: np.mean([r["saved_time"] for r in records if r["policy"] == "now" and r["domain"] == d])
        for d in summary["domains"]
    }
    assert row["policies"]["keep"]["beats_now"] == np.mean([0.0 > v for v in now.values()])
    config = json.loads((out / "config.json").read_text())
    assert all(v.startswith("procedural:") for v in config["map_files"].values())


def test_plots_draw_one_figure_across_buildings_not_one_per_map(tmp_path):
    from harness import plots

    records = _records() + [{**r, "domain": "II"} for r in _records()[:8]]
    written = plots.write_plots(summarise_sweep(records, ["now", "vt"]), records, tmp_path)
    names = sorted(p.name for p in written)
    assert names == ["buildings.png", "saved_II.png", "tradeoff.png"]
    assert (tmp_path / "buildings.png").stat().st_size > 10_000
