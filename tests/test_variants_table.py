"""Variants side by side: paired differences against the references, undeployed, attempts."""

from __future__ import annotations

from test_paper_tables import _record, _run

from harness import variants


def _cells(text: str, policy: str) -> list[str]:
    row = next(line for line in text.splitlines() if line.startswith(f"| `{policy}`"))
    return [c.strip() for c in row.strip("|").split("|")]


def test_each_variant_is_paired_on_seed_against_each_reference(tmp_path, capsys):
    records = []
    for s in range(6):
        records.append(_record("now", "II", 0.05, s, saved_time=100.0 + 10 * s))
        records.append(_record("v0", "II", 0.05, s, saved_time=110.0 + 10 * s))
        # the variant beats pi-Now by 5 s on every seed, whatever the seed's own level
        records.append(
            _record("vt:k=5", "II", 0.05, s, saved_time=105.0 + 10 * s, undeployed_time=300.0)
        )
    base = _run(tmp_path / "base", [r for r in records if r["policy"] != "vt:k=5"])
    more = _run(tmp_path / "more", [r for r in records if r["policy"] == "vt:k=5"])
    text = variants.variants_table(records, 0.05, ["now", "v0"], "saved_time")
    assert _cells(text, "vt:k=5") == [
        "`vt:k=5`",
        "**+5 (+5, +5)**",
        "**-5 (-5, -5)**",
        "300.0",
        "25.0",
    ]
    assert _cells(text, "now")[1] == ""  # a reference against itself
    assert variants.main([str(base), str(more), "--against", "now"]) == 0
    out = capsys.readouterr().out
    assert "0.05/s, 6 seeds" in out and "**+5 (+5, +5)**" in out
    assert variants.main([str(base), "--metric", "nosuch"]) == 2
    assert "no metric 'nosuch'" in capsys.readouterr().err
