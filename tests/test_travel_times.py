"""python -m harness.travel_times: unguided statistics per domain, named as a command line
names them, beside the paper's row of a built-in domain."""

from __future__ import annotations

import json

import pytest

from harness import travel_times


def test_statistics_of_a_domain_named_in_any_spelling(capsys):
    assert travel_times.main(["--domain", "domain_i", "--pedestrians", "40", "--json"]) == 0
    stats = json.loads(capsys.readouterr().out)
    assert stats["domain"] == "I" and stats["pedestrians"] == 40
    assert 0 < stats["mean_s"] and 0 <= stats["censored_fraction"] <= 1
    assert stats["episode"]["arrivals"] >= stats["episode"]["arrived"]


def test_the_table_shows_the_papers_row(capsys):
    assert travel_times.main(["--domain", "II", "--pedestrians", "40"]) == 0
    row = capsys.readouterr().out.splitlines()[1]
    assert row.startswith("II ") and "53-91 / 56-150" in row


def test_a_bad_name_is_refused(capsys):
    with pytest.raises(SystemExit) as exc:
        travel_times.main(["--domain", "procedural:castle"])
    assert exc.value.code == 2 and "unknown building kind" in capsys.readouterr().err
    assert travel_times.main(["--domain", "missing.json", "--pedestrians", "5"]) == 2
    assert "neither a built-in domain" in capsys.readouterr().err
