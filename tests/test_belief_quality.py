"""Belief quality against the hidden truth: the scores, the CLI, and the two observation models."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from scenarios import CROSSING

from harness.belief_quality import BeliefRows, belief_quality, main, score


def _rows(p_truth, p_uncertain, searching, n_g=3) -> BeliefRows:
    n = len(p_truth)
    return BeliefRows(
        p_truth=np.asarray(p_truth, float),
        p_uncertain=np.asarray(p_uncertain, float),
        searching=np.asarray(searching, bool),
        p_destination=np.full(n, 0.5),
        age=np.linspace(0.0, 100.0, n),
        n_destinations=n_g,
    )


def test_score__the_even_prior_gains_nothing_and_the_truth_gains_log_2g():
    searching = np.r_[np.ones(30, bool), np.zeros(10, bool)]
    even = score(_rows(np.full(40, 1 / 6), np.full(40, 0.5), searching))
    assert even.gain_over_uniform == pytest.approx(0.0)
    assert even.share_searching == pytest.approx(0.75)
    assert even.brier_share == pytest.approx(0.75 * 0.25)
    truth = score(_rows(np.ones(40), searching.astype(float), searching))
    assert truth.gain_over_uniform == pytest.approx(math.log(6))
    assert truth.brier == 0.0 and truth.ruled_out == 0.0
    # the share belief puts 0.75 / 3 on a searcher's truth and 0.25 / 3 on a walker's
    share = 0.75 * math.log(0.25) + 0.25 * math.log(0.25 / 3)
    assert truth.gain_over_share == pytest.approx(-share)


def test_score__reliability_bins_and_ruled_out_rows():
    p_u = np.r_[np.full(50, 0.05), np.full(50, 0.95)]
    searching = np.r_[np.zeros(45, bool), np.ones(5, bool), np.ones(50, bool)]
    q = score(_rows(np.r_[np.full(99, 0.5), 1e-9], p_u, searching))
    low, high = q.reliability[0], q.reliability[-1]
    assert low["rows"] == 50
    assert (low["predicted"], low["observed"]) == pytest.approx((0.05, 0.1))
    assert (high["rows"], high["observed"]) == (50, 1.0)
    assert q.ruled_out == pytest.approx(0.01)
    assert q.certain_but_searching == pytest.approx(0.1)
    assert q.calibrated(min_rows=50, tolerance=0.06)
    assert not q.calibrated(min_rows=50, tolerance=0.04)


@pytest.fixture(scope="module")
def crossing_map(tmp_path_factory):
    path = tmp_path_factory.mktemp("maps") / "crossing.json"
    path.write_text(json.dumps(CROSSING))
    return str(path)


def test_model_belief_knows_more_than_the_prior_where_the_papers_knows_less(crossing_map):
    """Crossing corridors, where searchers walk straight along routes: the model's belief gains
    at least 0.8 nats per row over the even prior and rules no truth out; the paper's windows
    lose against the prior (measured +1.3 against -11.9 nats) and rule out a fifth of them."""
    short = {"inflow": 0.1, "duration": 300.0}
    model, rows = belief_quality(crossing_map, 4, observation_model="model", **short)
    paper, _ = belief_quality(crossing_map, 4, observation_model="paper", **short)
    assert model.rows == paper.rows == rows.p_truth.size > 3000
    assert model.gain_over_uniform > 0.8 and model.gain_over_share > 0.3
    assert model.ruled_out <= 0.001
    assert paper.gain_over_uniform < 0.0
    assert paper.ruled_out > 0.05


@pytest.mark.slow
def test_model_belief_is_reliable_in_the_corridors_domain_and_the_papers_is_not():
    """Domain II at 0.05/s, 6 episodes: every decile of P(uncertain) holding 200 rows is
    within 0.1 of the share of searchers for the model; not for the paper's windows."""
    model, _ = belief_quality("II", 6, observation_model="model")
    paper, _ = belief_quality("II", 6, observation_model="paper")
    assert model.calibrated(min_rows=200, tolerance=0.1), model.reliability
    assert not paper.calibrated(min_rows=200, tolerance=0.1)
    assert model.gain_over_uniform >= 0.8 and model.ruled_out <= 0.001


def test_cli_prints_the_report_and_writes_json_and_plot(crossing_map, tmp_path, capsys):
    out = tmp_path / "q"
    argv = [
        "--domain",
        crossing_map,
        "--seeds",
        "1",
        "--inflow",
        "0.1",
        "--observation-model",
        "model",
        "paper",
        "--out",
        str(out),
    ]
    assert main(argv) == 0
    text = capsys.readouterr().out
    assert "information gain over the even prior" in text and "reliability" in text
    data = json.loads((out / "quality.json").read_text())
    assert set(data) == {f"{crossing_map} model", f"{crossing_map} paper"}
    assert data[f"{crossing_map} model"]["rows"] > 0
    assert (out / "belief_quality.png").stat().st_size > 10_000
