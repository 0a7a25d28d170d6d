"""evaluate.py and the harness: the CLI's files and tables, resuming without loss or
duplicates, worker-count invariance, argument errors (exit code 2) and the statistics."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from harness import bootstrap_ci, load_records, paired_differences, summarise
from harness import evaluate_command as evaluate
from harness.sweep import record_key, strip_wall

ROOT = Path(__file__).resolve().parents[1]
SCRIPT = ROOT / "evaluate.py"
BASE_ARGS = ["--policy", "now", "vt", "--domain", "II", "--inflow", "0.05", "--seeds", "3"]
BASE_ARGS += ["--duration", "100", "--workers", "1"]


def run_cli(*args: str | Path) -> subprocess.CompletedProcess[str]:
    """``python evaluate.py ARGS`` from the project root."""
    return subprocess.run(
        [sys.executable, str(SCRIPT), *map(str, args)],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=600,
    )


def comparable(out: Path) -> list[dict[str, Any]]:
    """A run's records sorted by key, without wall time: what must not depend on how it ran."""
    return [strip_wall(r) for r in sorted(load_records(out / "episodes.jsonl"), key=record_key)]


@pytest.fixture(scope="module")
def full_run(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, str]:
    out = tmp_path_factory.mktemp("eval") / "full"
    proc = run_cli(*BASE_ARGS, "--out", out)
    assert proc.returncode == 0, proc.stderr
    return out, proc.stdout


def test_cli_writes_files_and_prints_table_one(full_run: tuple[Path, str]) -> None:
    out, stdout = full_run
    assert "saved time [guided]" in stdout
    assert "undeployed time [attempted switches]" in stdout
    for name in ("config.json", "episodes.jsonl", "summary.json", "summary.md", "summary.csv"):
        assert (out / name).is_file(), name
    lines = (out / "episodes.jsonl").read_text().splitlines()
    assert len(lines) == 6
    records = [json.loads(line) for line in lines]
    assert {(r["policy"], r["seed"]) for r in records} == {
        (p, s) for p in ("now", "vt") for s in range(3)
    }
    for r in records:
        assert r["domain"] == "II" and r["inflow"] == 0.05
        assert {"saved_time", "guided", "attempted_switches", "undeployed_time"} <= set(r)
        assert r["wall_time"] > 0
    summary = json.loads((out / "summary.json").read_text())
    assert [row["domain"] for row in summary["table_1"]["rows"]] == ["II"]
    assert set(summary["table_1"]["rows"][0]["policies"]) == {"now", "vt"}
    config = json.loads((out / "config.json").read_text())
    assert config["policies"] == ["now", "vt"] and config["seeds"] == 3
    assert config["world_config"]["duration"] == 100.0
    assert "Table I" in (out / "summary.md").read_text()
    assert (out / "summary.csv").read_text().startswith("section,domain,inflow,metric")
    for png in ("saved_II.png", "tradeoff.png", "episode_vt_II_0.05_seed0.png"):
        assert (out / png).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n", png


def test_resume_after_interruption_loses_and_repeats_nothing(
    full_run: tuple[Path, str], tmp_path: Path
) -> None:
    full, _ = full_run
    out = tmp_path / "resumed"
    out.mkdir()
    shutil.copy(full / "config.json", out / "config.json")
    lines = (full / "episodes.jsonl").read_text().splitlines(keepends=True)
    # two finished episodes, then a write cut short by the interruption
    (out / "episodes.jsonl").write_text("".join(lines[:2]) + lines[2][:40])
    proc = run_cli(*BASE_ARGS, "--out", out)
    assert proc.returncode == 0, proc.stderr
    resumed = (out / "episodes.jsonl").read_text().splitlines(keepends=True)
    assert resumed[:2] == lines[:2]  # finished episodes kept as they were, not rerun
    assert len(resumed) == 6
    assert comparable(out) == comparable(full)
    assert (out / "summary.json").read_text() == (full / "summary.json").read_text()


def test_resume_refuses_a_different_configuration(
    full_run: tuple[Path, str], tmp_path: Path
) -> None:
    full, _ = full_run
    out = tmp_path / "other"
    shutil.copytree(full, out)
    args = [*BASE_ARGS]
    args[args.index("--seeds") + 1] = "4"
    proc = run_cli(*args, "--out", out)
    assert proc.returncode == 2
    assert "refusing to resume" in proc.stderr and "seeds" in proc.stderr
    assert (out / "episodes.jsonl").read_text() == (full / "episodes.jsonl").read_text()


def test_resume_reads_the_config_json_of_earlier_sweeps(
    full_run: tuple[Path, str], tmp_path: Path
) -> None:
    """Earlier sweeps listed the command line's world fields as ``overrides`` even at their
    defaults: the same world, so the same sweep."""
    full, _ = full_run
    out = tmp_path / "earlier"
    shutil.copytree(full, out)
    config = json.loads((out / "config.json").read_text())
    assert config["overrides"] == {}
    config["overrides"] = {"observation_model": "model"}
    del config["world_config"]["inflow_max"]  # a field added later: they ran at its default
    (out / "config.json").write_text(json.dumps(config, indent=2, sort_keys=True) + "\n")
    proc = run_cli(*BASE_ARGS, "--no-plots", "--out", out)
    assert proc.returncode == 0, proc.stderr
    assert (out / "episodes.jsonl").read_text() == (full / "episodes.jsonl").read_text()


def test_config_differences_name_the_world_field() -> None:
    from guide_env.config import Config
    from harness.sweep import SweepConfig, config_differences

    base = SweepConfig(policies=("now",), domains=("II",), world=Config(duration=100.0))
    saved = base.to_dict()
    assert config_differences(saved, base.to_dict()) == []
    other = SweepConfig(policies=("now",), domains=("II",), world=Config(duration=100.0, kappa=1))
    assert config_differences(saved, other.to_dict()) == ["world_config.kappa"]
    assert config_differences({**saved, "seeds": 3}, base.to_dict()) == ["seeds"]


def test_a_sweep_saved_before_the_robot_time_field_ran_as_v0() -> None:
    """A config.json without ``robot_occupancy`` is the first release's: the robot stayed through
    each guidance. It resumes as ``--env-version v0``, never as the new default."""
    from guide_env.config import Config
    from harness.sweep import SweepConfig, config_differences

    old = SweepConfig(policies=("now",), world=Config(robot_occupancy="switch_and_guide"))
    saved = old.to_dict()
    del saved["world_config"]["robot_occupancy"]
    assert config_differences(saved, old.to_dict()) == []
    new = SweepConfig(policies=("now",), world=Config())
    assert config_differences(saved, new.to_dict()) == ["world_config.robot_occupancy"]


def test_env_version_sets_the_worlds_fields(tmp_path: Path) -> None:
    for version, occupancy in (("v0", "switch_and_guide"), ("v1", "switch")):
        args = evaluate.parse_args(["--env-version", version, "--policy", "now"])
        config = evaluate.sweep_config(args, tmp_path / version)
        assert config.world.robot_occupancy == occupancy
    assert evaluate.parse_args([]).env_version == "v1"
    proc = run_cli("--env-version", "v9", "--out", tmp_path / "bad")
    assert proc.returncode == 2 and "--env-version" in proc.stderr


def test_validation_runs_held_out_seeds(tmp_path: Path) -> None:
    """--validation runs seeds from 2**31 (apart from the benchmark's and training's); config.json
    records the first seed only then, so the configs of earlier sweeps still compare equal."""
    config = evaluate.sweep_config(evaluate.parse_args(["--seeds", "3"]), tmp_path / "a")
    assert "first_seed" not in config.to_dict()
    out = tmp_path / "validation"
    args = ["--policy", "now", "vt:horizon=1", "--domain", "II", "--inflow", "0.05"]
    proc = run_cli(*args, "--seeds", "2", "--duration", "60", "--validation", "--out", out)
    assert proc.returncode == 0, proc.stderr
    seeds = {(r["policy"], r["seed"]) for r in comparable(out)}
    assert seeds == {(p, 2**31 + s) for p in ("now", "vt:horizon=1") for s in (0, 1)}
    assert json.loads((out / "config.json").read_text())["first_seed"] == 2**31


def test_workers_do_not_change_results(tmp_path: Path) -> None:
    args = ["--policy", "now", "uncertainty", "--domain", "II", "--inflow", "0.05", "0.1"]
    args += ["--seeds", "2", "--duration", "60"]
    one, two = tmp_path / "w1", tmp_path / "w2"
    for out, workers in ((one, "1"), (two, "2")):
        proc = run_cli(*args, "--workers", workers, "--out", out)
        assert proc.returncode == 0, proc.stderr
    assert len(comparable(one)) == 8
    assert comparable(one) == comparable(two)
    assert (one / "summary.json").read_text() == (two / "summary.json").read_text()


@pytest.mark.parametrize(
    ("args", "named"),
    [
        (["--policy", "nosuch"], "nosuch"),
        (["--policy", "vt:k=abc"], "k must be int"),
        (["--domain", "IV"], "IV"),
        (["--inflow", "-0.05"], "inflow"),
        (["--seeds", "0"], "seeds"),
        (["--domain", "MAPFILE"], "broken.json"),
        (["--domain", "missing.json"], "missing.json"),
        (["--domain", "procedural:tower"], "unknown building kind 'tower'"),
        (["--domain", "procedural:rooms:x1"], "map seed must be a non-negative integer"),
        (["--domain", "procedural:rooms", "--maps", "0"], "--maps"),
        (["--domain", "procedural:rooms", "--pool", "-1"], "--pool"),
    ],
)
def test_bad_arguments_exit_2_before_running(
    args: list[str], named: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    broken = tmp_path / "broken.json"
    broken.write_text("{not a map")
    args = [str(broken) if a == "MAPFILE" else a for a in args]
    out = tmp_path / "out"
    code = evaluate.main([*args, "--duration", "60", "--out", str(out)])
    assert code == 2
    err = capsys.readouterr().err
    assert "error" in err and named in err
    assert not (out / "episodes.jsonl").exists()


def test_bad_argument_exit_code_from_the_command_line(tmp_path: Path) -> None:
    proc = run_cli("--policy", "nosuch", "--out", tmp_path / "x")
    assert proc.returncode == 2
    assert "unknown agent 'nosuch'" in proc.stderr


def test_bootstrap_ci_contains_the_mean_and_is_deterministic() -> None:
    rng = np.random.default_rng(3)
    for n in (2, 3, 10, 40):
        x = rng.exponential(100.0, n)
        lo, hi = bootstrap_ci(x)
        assert lo <= x.mean() <= hi
        assert lo < hi
        assert bootstrap_ci(x) == (lo, hi)
        assert bootstrap_ci(list(x)) == (lo, hi)
    assert bootstrap_ci([5.0]) == (5.0, 5.0)
    assert bootstrap_ci([2.0, 2.0, 2.0]) == (2.0, 2.0)
    with pytest.raises(ValueError):
        bootstrap_ci([])


def _percentile_bootstrap(x: np.ndarray, n: int, level: float, seed: int) -> tuple[float, float]:
    """The percentile bootstrap written out: n resamples of len(x) indices drawn at once."""
    idx = np.random.default_rng(seed).integers(0, x.size, size=(n, x.size))
    lo, hi = np.quantile(x[idx].mean(axis=1), [(1 - level) / 2, (1 + level) / 2])
    return float(lo), float(hi)


@settings(max_examples=60, deadline=None)
@given(
    values=st.lists(st.floats(-1e4, 1e4), min_size=2, max_size=60),
    seed=st.integers(0, 2**32 - 1),
)
def test_scipys_bootstrap_gives_the_written_out_figures(values: list[float], seed: int) -> None:
    """The summaries' intervals come from scipy.stats.bootstrap; they are the figures of the
    percentile bootstrap written out with the same generator, so earlier tables still hold."""
    x = np.array(values)
    if np.all(x == x[0]):
        return
    expected = _percentile_bootstrap(x, 2000, 0.95, seed)
    assert bootstrap_ci(x, seed=seed) == pytest.approx(expected, rel=1e-12, abs=1e-9)


def test_paired_differences_are_the_mean_of_per_seed_differences() -> None:
    rng = np.random.default_rng(7)
    records = []
    for policy in ("a", "b"):
        for seed in range(5):
            records.append(
                {
                    "policy": policy,
                    "domain": "II",
                    "inflow": 0.05,
                    "seed": seed,
                    "saved_time": float(rng.normal(100, 30)),
                    "guided": int(rng.integers(0, 9)),
                    "undeployed_time": float(rng.uniform(0, 900)),
                    "attempted_switches": int(rng.integers(0, 20)),
                    "net_value": float(rng.normal(0, 10)),
                    "wall_time": float(rng.uniform()),
                }
            )
    summary = summarise(list(reversed(records)), policies=["a", "b"])
    assert summary == summarise(records, policies=["a", "b"])  # order of records is irrelevant
    by = {(r["policy"], r["seed"]): r for r in records}
    for entry in summary["paired"]:
        diffs = [by[("a", s)][entry["metric"]] - by[("b", s)][entry["metric"]] for s in range(5)]
        assert entry["policy_a"] == "a" and entry["policy_b"] == "b" and entry["n"] == 5
        assert entry["mean"] == float(np.mean(diffs))
        assert entry["ci_low"] <= entry["mean"] <= entry["ci_high"]
    assert {e["metric"] for e in summary["paired"]} >= {"saved_time", "undeployed_time"}
    assert "wall_time" not in summary["cells"][0]["metrics"]
    # seeds only one policy ran are left out of the pairing
    assert paired_differences({0: 1.0, 1: 5.0}, {1: 2.0, 2: 9.0}) == {
        "mean": 3.0,
        "ci_low": 3.0,
        "ci_high": 3.0,
        "n": 1,
    }


def test_load_records_cuts_a_truncated_last_line(tmp_path: Path) -> None:
    path = tmp_path / "episodes.jsonl"
    good = {"policy": "now", "domain": "II", "inflow": 0.05, "seed": 0, "saved_time": 1.0}
    path.write_text(json.dumps(good) + "\n" + json.dumps({**good, "seed": 1})[:-3])
    assert load_records(path) == [good]
    assert path.read_text() == json.dumps(good) + "\n"
    path.write_text("garbage\n" + json.dumps(good) + "\n")
    with pytest.raises(ValueError, match="line 1"):
        load_records(path)


def test_observation_model_and_belief_quality_options(tmp_path: Path, capsys) -> None:
    """--observation-model reaches every episode (and config.json); --belief-quality scores
    each cell's belief on the sweep's seeds: the paper's windows rule truths out, the model's
    does not."""
    reports = {}
    for model in ("paper", "model", "oracle"):
        out = tmp_path / model
        args = ["--policy", "now", "--domain", "II", "--inflow", "0.1", "--seeds", "2"]
        args += ["--duration", "150", "--workers", "1", "--no-plots", "--out", str(out)]
        code = evaluate.main([*args, "--observation-model", model, "--belief-quality"])
        assert code == 0
        assert "information gain over the even prior" in capsys.readouterr().out
        config = json.loads((out / "config.json").read_text())
        assert config["world_config"]["observation_model"] == model
        assert config["overrides"] == ({} if model == "model" else {"observation_model": model})
        reports[model] = json.loads((out / "belief_quality.json").read_text())["II 0.1"]
        assert not (out / "belief_quality.png").exists()  # --no-plots
    assert reports["paper"]["rows"] == reports["model"]["rows"] > 100
    assert reports["model"]["ruled_out"] < 0.01 < reports["paper"]["ruled_out"]
    assert reports["model"]["gain_over_uniform"] > reports["paper"]["gain_over_uniform"]
    # the diagnostic's belief is the truth: nothing ruled out, more gained than any perception
    assert reports["oracle"]["ruled_out"] == 0
    assert reports["oracle"]["gain_over_uniform"] > reports["model"]["gain_over_uniform"]
