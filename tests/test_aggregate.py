"""Aggregate metrics across cells: normalised scores, the interquartile mean, the probability of
improvement, their stratified intervals and the performance profiles."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from harness.aggregate import (
    aggregate,
    iqm,
    main,
    normalised_scores,
    performance_profile,
    probability_of_improvement,
    stratified_ci,
)


def _records(shift: float = 0.0, seeds: int = 10) -> list[dict]:
    """Two cells, three policies: ``better`` saves ``1 + shift`` times what ``now`` saves."""
    rng = np.random.default_rng(0)
    out = []
    for domain, scale in (("I", 100.0), ("II", 1500.0)):
        base = rng.normal(scale, scale / 4, seeds)
        for policy, factor in (("now", 1.0), ("better", 1.0 + shift), ("keep", 0.0)):
            for s in range(seeds):
                value = factor * base[s] + (rng.normal(0, scale / 20) if factor else 0.0)
                out.append({"policy": policy, "domain": domain, "inflow": 0.05, "seed": s})
                out[-1]["saved_time"] = value
    return out


def test_scores_are_scaled_by_the_references_mean_in_each_cell() -> None:
    scores = normalised_scores(_records())
    assert len(scores["now"]) == 2
    for cell in scores["now"]:
        assert cell.mean() == pytest.approx(1.0)
    assert all(not c.any() for c in scores["keep"])
    with pytest.raises(ValueError, match="reference policy 'vt' ran in no cell"):
        normalised_scores(_records(), reference="vt")


def test_the_iqm_is_the_mean_of_the_middle_half() -> None:
    assert iqm(np.array([1.0, 2.0, 100.0, 3.0]), np.array([4.0, -50.0, 5.0, 6.0])) == 3.5


@settings(max_examples=50, deadline=None)
@given(
    x=st.lists(st.lists(st.integers(-5, 5), min_size=1, max_size=8), min_size=1, max_size=4),
    y=st.lists(st.lists(st.integers(-5, 5), min_size=1, max_size=8), min_size=1, max_size=4),
)
def test_improvement_of_x_over_y_and_of_y_over_x_make_one(x, y) -> None:
    k = min(len(x), len(y))
    xs, ys = [np.array(c, float) for c in x[:k]], [np.array(c, float) for c in y[:k]]
    p = probability_of_improvement(xs, ys)
    assert 0.0 <= p <= 1.0
    assert p + probability_of_improvement(ys, xs) == pytest.approx(1.0)
    assert probability_of_improvement(xs, xs) == pytest.approx(0.5)


def test_a_clear_improvement_has_an_interval_above_a_half() -> None:
    result = aggregate(normalised_scores(_records(shift=0.5)))
    better, now = result["better"], result["now"]
    assert better["poi_ci"][0] > 0.5 and better["iqm_ci"][0] > now["iqm_ci"][1]
    assert now["iqm_ci"][0] <= now["iqm"] <= now["iqm_ci"][1] and "poi" not in now
    assert result["keep"]["iqm"] == 0.0 and result["keep"]["episodes"] == 20
    same = aggregate(normalised_scores(_records(shift=0.0)))["better"]
    assert same["poi_ci"][0] < 0.5 < same["poi_ci"][1]


def test_the_bootstrap_resamples_each_cell_within_itself() -> None:
    """A cell of equal scores stays equal in every resample (cells are not mixed): beside a
    cell that varies the interval is wide, and two steady cells give no spread at all."""
    steady, varying = np.full(8, 2.0), np.array([0.0, 1.0, 3.0, 4.0, 5.0, 6.0, 7.0, 9.0])
    lo, hi = stratified_ci(iqm, [steady, varying])
    assert lo < hi and stratified_ci(iqm, [steady, varying]) == (lo, hi)
    # two steady cells: every resample is the same pool, whose middle half is four 2s, four 3s
    assert stratified_ci(iqm, [steady, steady + 1.0]) == (2.5, 2.5)


def test_the_profile_falls_from_one_to_zero() -> None:
    cells = normalised_scores(_records())["now"]
    profile = performance_profile(cells, np.linspace(-5, 5, 50))
    assert profile[0] == 1.0 and profile[-1] == 0.0 and np.all(np.diff(profile) <= 0)


def test_the_command_writes_its_table_and_plot(tmp_path: Path, capsys) -> None:
    run = tmp_path / "run"
    run.mkdir()
    (run / "episodes.jsonl").write_text("".join(json.dumps(r) + "\n" for r in _records(0.5)))
    md, png = tmp_path / "agg.md", tmp_path / "profile.png"
    assert main([str(run), "--md", str(md), "--plot", str(png)]) == 0
    assert "| better |" in md.read_text() and png.stat().st_size > 1000
    assert main([str(run), "--reference", "vt"]) == 2
    assert "ran in no cell" in capsys.readouterr().err
