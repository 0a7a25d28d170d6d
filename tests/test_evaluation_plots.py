"""Figures of a sweep (``write_plots``) and of one episode (``plot_episode``)."""

from __future__ import annotations

import struct
from pathlib import Path

import numpy as np
import pytest

import baselines
from guide_env.build import build_world
from harness.plots import plot_episode, record_episode, safe_name, write_plots
from harness.stats import summarise

pytest.importorskip("matplotlib")

PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
MAP_DOMAIN = "maps/my hall (v2).json"


def png_size(path: Path) -> tuple[int, int]:
    head = path.read_bytes()[:24]
    assert head[:8] == PNG_SIGNATURE, f"{path} is not a PNG"
    assert head[12:16] == b"IHDR"
    return struct.unpack(">II", head[16:24])


def fake_records() -> list[dict]:
    rng = np.random.default_rng(0)
    records = []
    for domain in ("II", MAP_DOMAIN):
        for inflow in (0.05, 0.1):
            for p, policy in enumerate(("now", "keep", "value")):
                for seed in range(4):
                    guided = 0 if policy == "keep" else int(rng.integers(3, 10))
                    records.append(
                        {
                            "policy": policy,
                            "domain": domain,
                            "inflow": inflow,
                            "seed": seed,
                            "saved_time": 0.0 if policy == "keep" else rng.normal(30 * p, 20),
                            "guided": guided,
                            "undeployed_time": 600.0 - 40.0 * guided + rng.normal(0, 5),
                            "attempted_switches": guided + int(rng.integers(0, 3)),
                            "net_value": 0.0,
                            "wall_time": 0.1,
                        }
                    )
    return records


def test_safe_name() -> None:
    assert safe_name("II") == "II"
    assert safe_name("domain_iii") == "III"
    name = safe_name(MAP_DOMAIN)
    assert name == "my_hall_v2"
    assert "/" not in name and " " not in name


def test_write_plots(tmp_path: Path) -> None:
    records = fake_records()
    summary = summarise(records, policies=["now", "keep", "value"], domains=["II", MAP_DOMAIN])
    paths = write_plots(summary, records, tmp_path / "plots")
    names = sorted(p.name for p in paths)
    assert names == ["saved_II.png", "saved_my_hall_v2.png", "tradeoff.png"]
    for p in paths:
        assert p.parent == tmp_path / "plots"
        assert p.stat().st_size > 10_000, p
        w, h = png_size(p)
        assert 300 <= w <= 3000 and 300 <= h <= 3000
    assert not list((tmp_path / "plots").glob(".*tmp"))  # no temporary files left behind
    # Also from plain JSON data with no per-episode records (as read back from summary.json).
    paths2 = write_plots(summary, [], tmp_path / "again")
    assert len(paths2) == 3 and all(p.stat().st_size > 10_000 for p in paths2)


def test_write_plots_on_evaluate_output(tmp_path: Path) -> None:
    """The real summary of a tiny sweep, built as ``evaluate.py`` would."""
    world = build_world("II", 1, duration=60.0, inflow=0.05)
    records = []
    for policy in ("now", "keep"):
        for seed in range(2):
            metrics = baselines.run_episode(world, [baselines.make(policy, world)], seed)
            records.append(
                {**metrics, "policy": policy, "domain": "II", "inflow": 0.05, "seed": seed}
            )
    summary = summarise(records, policies=["now", "keep"], domains=["II"])
    paths = write_plots(summary, records, tmp_path)
    assert sorted(p.name for p in paths) == ["saved_II.png", "tradeoff.png"]
    assert all(p.stat().st_size > 10_000 for p in paths)


def test_plot_episode(tmp_path: Path) -> None:
    world = build_world("II", 1, duration=60.0, inflow=0.1)
    agent = baselines.make("now", world)
    rec = record_episode(world, agent, 1)
    tracks, steps = rec["tracks"], rec["steps"]
    assert tracks.ndim == 3 and tracks.shape[2] == 2 and tracks.shape[1] == len(steps) > 0
    assert np.all(np.diff(steps) > 0)
    assert np.isfinite(tracks).any()
    for sv in rec["services"]:
        assert 0 <= sv["target"] < tracks.shape[0]
        assert sv["guide_step"] == -1 or sv["guide_step"] >= sv["start_step"]

    declining = build_world("II", 1, duration=120.0, inflow=0.1, acceptance=0.0)
    refusals = record_episode(declining, baselines.make("now", declining), 1)["services"]
    assert {sv["outcome"] for sv in refusals} <= {"refused", "failed", "switching"}
    assert any(sv["outcome"] == "refused" for sv in refusals)
    drawn = plot_episode(declining, baselines.make("now", declining), 1, tmp_path / "no.png")
    assert drawn.stat().st_size > 10_000

    out = plot_episode(world, agent, 1, tmp_path / "sub" / "episode.png")
    assert out == tmp_path / "sub" / "episode.png"
    assert out.stat().st_size > 10_000
    w, h = png_size(out)
    assert w == 1200 and h > 100
