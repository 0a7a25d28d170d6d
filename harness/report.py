"""Writers for a sweep's summary (Markdown, CSV, JSON; each written atomically) and the
terminal table (rich if installed, plain text otherwise)."""

from __future__ import annotations

import csv
import io
import json
import sys
from pathlib import Path
from typing import Any, TextIO

from harness.buildings import building_kind, buildings_table
from harness.stats import TABLES
from harness.sweep import write_atomic

BUILDINGS_TITLE = "Across generated buildings: saved time [guided], share of maps beating pi-Now"
BUILDINGS_NOTE = (
    "Per kind, the mean over maps and seeds with a 95% interval that resamples maps, then "
    "seeds; the percentage is the share of maps on which the policy's mean saved time beats "
    "pi-Now's."
)
CSV_FIELDS = (
    "section",
    "domain",
    "inflow",
    "metric",
    "policy",
    "versus",
    "n",
    "mean",
    "ci_low",
    "ci_high",
)


def _fmt(stat: dict[str, float], digits: int = 1) -> str:
    """``mean (low, high)``."""
    return f"{stat['mean']:.{digits}f} ({stat['ci_low']:.{digits}f}, {stat['ci_high']:.{digits}f})"


def table_rows(
    summary: dict[str, Any], table: str, generated: bool = True
) -> tuple[list[str], list[list[str]]]:
    """Header and text rows of a table of the summary (``table_1``, ...): one row per (domain,
    inflow), one column per policy, each cell ``main (CI) [bracket (CI)]`` as in the paper's
    tables; with ``generated=False`` without the rows of generated maps (the buildings table
    sums them)."""
    spec = summary[table]
    header = ["domain", "inflow", *summary["policies"]]
    rows = []
    for row in spec["rows"]:
        if not generated and building_kind(row["domain"]) is not None:
            continue
        cells = [row["domain"], f"{row['inflow']:g}"]
        for p in summary["policies"]:
            e = row["policies"].get(p)
            cells.append(
                "-" if e is None else f"{_fmt(e[spec['main']])} [{_fmt(e[spec['bracket']])}]"
            )
        rows.append(cells)
    return header, rows


def paired_rows(summary: dict[str, Any], metric: str) -> tuple[list[str], list[list[str]]]:
    """Header and text rows of the paired differences ``a - b`` of one metric."""
    header = ["domain", "inflow", "a - b", "n", "mean diff (95% CI)"]
    rows = [
        [
            p["domain"],
            f"{p['inflow']:g}",
            f"{p['policy_a']} - {p['policy_b']}",
            str(p["n"]),
            _fmt(p),
        ]
        for p in summary["paired"]
        if p["metric"] == metric
    ]
    return header, rows


def md_table(header: list[str], rows: list[list[str]]) -> str:
    """A Markdown table of these columns and rows."""
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(r) + " |" for r in rows]
    return "\n".join(lines)


def markdown(summary: dict[str, Any]) -> str:
    """The summary as Markdown: Tables I and II, then the paired differences of their main
    metrics. Cells are ``mean (95% CI)`` over seeds."""
    boot = summary["bootstrap"]
    parts = [
        "# Evaluation summary",
        "",
        f"Mean over seeds with {boot['level']:.0%} percentile-bootstrap confidence intervals "
        f"({boot['n_resamples']} resamples, rng seed {boot['seed']}).",
    ]
    for table in (t for t in TABLES if t in summary):
        parts += ["", f"## {summary[table]['title']}", "", md_table(*table_rows(summary, table))]
    if "buildings" in summary:
        table = md_table(*buildings_table(summary["buildings"], summary["policies"]))
        parts += ["", f"## {BUILDINGS_TITLE}", "", BUILDINGS_NOTE, "", table]
    for metric in ("saved_time", "undeployed_time"):
        header, rows = paired_rows(summary, metric)
        if rows:
            parts += ["", f"## Paired differences: {metric}", "", md_table(header, rows)]
    return "\n".join(parts) + "\n"


def csv_text(summary: dict[str, Any]) -> str:
    """The summary in long CSV form: ``section`` is ``cell`` (a policy's metric in a domain and
    inflow) or ``paired`` (``policy`` minus ``versus`` on the same seeds)."""
    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=CSV_FIELDS, lineterminator="\n")
    writer.writeheader()
    for c in summary["cells"]:
        for metric, s in c["metrics"].items():
            writer.writerow(
                {
                    "section": "cell",
                    "domain": c["domain"],
                    "inflow": c["inflow"],
                    "metric": metric,
                    "policy": c["policy"],
                    "versus": "",
                    **s,
                }
            )
    for p in summary["paired"]:
        writer.writerow(
            {
                "section": "paired",
                "domain": p["domain"],
                "inflow": p["inflow"],
                "metric": p["metric"],
                "policy": p["policy_a"],
                "versus": p["policy_b"],
                "n": p["n"],
                "mean": p["mean"],
                "ci_low": p["ci_low"],
                "ci_high": p["ci_high"],
            }
        )
    return buf.getvalue()


def write_summary(summary: dict[str, Any], out: Path) -> dict[str, Path]:
    """Write ``summary.md``, ``summary.csv`` and ``summary.json`` into ``out``, each atomically
    (temporary file + ``os.replace``); return their paths."""
    paths = {
        "md": out / "summary.md",
        "csv": out / "summary.csv",
        "json": out / "summary.json",
    }
    write_atomic(paths["md"], markdown(summary))
    write_atomic(paths["csv"], csv_text(summary))
    write_atomic(paths["json"], json.dumps(summary, indent=2, sort_keys=True) + "\n")
    return paths


def _plain(title: str, header: list[str], rows: list[list[str]], stream: TextIO) -> None:
    widths = [max(len(x) for x in col) for col in zip(header, *rows, strict=True)]
    print(title, file=stream)
    for r in [header, ["-" * w for w in widths], *rows]:
        print("  ".join(x.ljust(w) for x, w in zip(r, widths, strict=True)).rstrip(), file=stream)
    print(file=stream)


def print_tables(summary: dict[str, Any], stream: TextIO | None = None) -> None:
    """Print Tables I and II to the terminal (generated maps summed up in the table across
    buildings instead of a row each): a rich table when rich is installed, aligned plain text
    otherwise."""
    stream = sys.stdout if stream is None else stream
    tables = [
        (summary[t]["title"], *table_rows(summary, t, generated=False))
        for t in TABLES
        if t in summary
    ]
    if "buildings" in summary:
        tables.append(
            (BUILDINGS_TITLE, *buildings_table(summary["buildings"], summary["policies"]))
        )
    tables = [t for t in tables if t[2]]
    try:
        from rich.console import Console
        from rich.markup import escape
        from rich.table import Table
    except ImportError:
        for title, header, rows in tables:
            _plain(title, header, rows, stream)
        return
    width = None if stream.isatty() else 200
    console = Console(file=stream, width=width)
    for title, header, rows in tables:
        table = Table(title=escape(title))
        for h in header:
            table.add_column(escape(h))
        for r in rows:
            table.add_row(*(escape(x) for x in r))
        console.print(table)
