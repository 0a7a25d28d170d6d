"""The ``guideinit`` command: its subcommands run the same code as the checkout's scripts, from
any folder, and name themselves in their messages."""

from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path

from test_replay import page_data

import evaluate
from harness.command import SUBCOMMANDS, main
from harness.sweep import load_records, strip_wall

SWEEP = ["--policy", "now", "--domain", "I", "--inflow", "0.1", "--seeds", "2"]
SWEEP += ["--duration", "60", "--workers", "1", "--no-plots"]


def _records(out: Path) -> list[dict]:
    return [strip_wall(r) for r in load_records(out / "episodes.jsonl")]


def test_usage_help_version_and_unknown_subcommands(capsys) -> None:
    assert main([]) == 2
    assert "usage: guideinit {evaluate,train,replay,dataset}" in capsys.readouterr().err
    assert main(["--help"]) == 0
    out = capsys.readouterr().out
    assert all(name in out for name in SUBCOMMANDS)
    assert main(["--version"]) == 0
    assert capsys.readouterr().out.startswith("guideinit ")
    assert main(["sweep"]) == 2
    assert "unknown subcommand 'sweep'" in capsys.readouterr().err


def test_evaluate_is_the_scripts_sweep_and_names_itself(tmp_path: Path, capsys) -> None:
    assert main(["evaluate", *SWEEP, "--out", str(tmp_path / "cmd")]) == 0
    assert evaluate.main([*SWEEP, "--out", str(tmp_path / "script")]) == 0
    assert _records(tmp_path / "cmd") == _records(tmp_path / "script")
    capsys.readouterr()
    assert main(["evaluate", *SWEEP, "--workers", "0"]) == 2
    assert capsys.readouterr().err.startswith("guideinit evaluate: error: argument --workers")
    assert evaluate.main([*SWEEP, "--workers", "0"]) == 2
    assert capsys.readouterr().err.startswith("evaluate.py: error: argument --workers")


def test_the_module_runs_from_another_folder(tmp_path: Path) -> None:
    """``python -m guideinit replay`` in a folder that is not the checkout writes its page
    there, in the world its options name."""
    page = tmp_path / "episode.html"
    argv = ["replay", "--policy", "now", "--domain", "II", "--duration", "60", "--out", page]
    argv += ["--robot-motion", "drive", "--waiting", "points"]
    proc = subprocess.run(
        [sys.executable, "-m", "guideinit", *map(str, argv)],
        cwd=tmp_path,
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert proc.returncode == 0, proc.stderr
    data = page_data(page.read_text())
    assert len(data["map"]["waiting"]) == 5 and data["robot_xy"] is not None


def test_the_console_script_is_installed(tmp_path: Path) -> None:
    """The README's install puts the command on the path (a wheel's install too: .ci/run)."""
    assert shutil.which("guideinit") is not None
    proc = subprocess.run(["guideinit", "--help"], cwd=tmp_path, capture_output=True, text=True)
    assert proc.returncode == 0 and "evaluate" in proc.stdout
