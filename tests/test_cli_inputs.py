"""Bad command-line inputs of evaluate.py and train.py: exit code 2, one line naming the argument
(or config field) and its value, and nothing written. All are refused before any map is read or
kernel compiled, so these tests stay cheap."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
from pathlib import Path

import gymnasium as gym
import pytest
from scenarios import error_lines

import evaluate
import guide_env  # noqa: F401  (registers the environments)
from guide_env.config import ConfigError
from harness import cli
from harness.sweep import SweepConfig, validate

ROOT = Path(__file__).resolve().parents[1]
SWEEP = ["--policy", "now", "--domain", "II", "--inflow", "0.05", "--seeds", "1", "--workers", "1"]


def tree(root: Path) -> list[str]:
    """Every path below ``root``: what a refused run must leave as it was."""
    return sorted(str(p.relative_to(root)) for p in root.rglob("*"))


def one_line(err: str, script: str) -> str:
    lines = error_lines(err)
    assert len(lines) == 1, err
    assert lines[0].startswith(f"{script}: error: ")
    return lines[0]


def refused(capsys: pytest.CaptureFixture[str], code: int, script: str) -> str:
    assert code == 2
    return one_line(capsys.readouterr().err, script)


def run(
    script: str, *args: str | Path, prefix: tuple[str, ...] = ()
) -> subprocess.CompletedProcess:
    return subprocess.run(
        [*prefix, sys.executable, str(ROOT / script), *map(str, args)],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=300,
    )


# --- --out --------------------------------------------------------------------------------


def _read_only_mount(tmp_path: Path) -> tuple[str, ...]:
    """A command prefix that runs in a private mount namespace with a read-only tmpfs on
    ``tmp_path / "ro"`` (root's permission bits cannot fake one); skipped where refused."""
    if shutil.which("unshare") is None:
        pytest.skip("no unshare")
    ro = tmp_path / "ro"
    ro.mkdir()
    probe = subprocess.run(
        ["unshare", "-m", "sh", "-c", f"mount -t tmpfs -o ro none {ro} && ! touch {ro}/x"],
        capture_output=True,
    )
    if probe.returncode != 0:
        pytest.skip(f"cannot mount a read-only file system here: {probe.stderr!r}")
    return ("unshare", "-m", "sh", "-c", f'mount -t tmpfs -o ro none {ro} && exec "$@"', "sh")


@pytest.mark.parametrize("script", ["evaluate.py", "train.py"])
def test_out_on_a_read_only_file_system_is_refused_up_front(tmp_path: Path, script: str) -> None:
    if script == "train.py":
        pytest.importorskip("sb3_contrib")
    prefix = _read_only_mount(tmp_path)
    out = tmp_path / "ro" / "run"
    proc = run(script, "--out", out, prefix=prefix)
    assert proc.returncode == 2, proc.stderr
    line = one_line(proc.stderr, script)
    assert f"argument --out: cannot create {out}" in line and "Read-only file system" in line
    assert tree(tmp_path) == ["ro"]


@pytest.mark.parametrize("below", [False, True])
def test_evaluate_out_that_is_a_file_or_lies_below_one(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], below: bool
) -> None:
    existing = tmp_path / "results.txt"
    existing.write_text("mine\n")
    out = existing / "run" if below else existing
    line = refused(capsys, evaluate.main([*SWEEP, "--out", str(out)]), "evaluate.py")
    assert f"argument --out: {'cannot create ' if below else ''}{out}" in line
    assert "not a folder" in line
    assert tree(tmp_path) == ["results.txt"] and existing.read_text() == "mine\n"


def test_check_out_tries_a_write_so_permission_bits_and_root_do_not_matter(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    cli.check_out(tmp_path / "a" / "b")  # creatable: accepted, and nothing is left
    assert tree(tmp_path) == []

    def refuse(**_kwargs: object) -> str:
        raise PermissionError(13, "Permission denied")

    monkeypatch.setattr(cli.tempfile, "mkdtemp", refuse)
    with pytest.raises(cli.ArgumentError, match=r"nothing can be created in .* \(Permission"):
        cli.check_out(tmp_path / "a")


# --- world fields -------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("args", "argument", "shown"),
    [
        (["--duration", "1e12"], "--duration", "1000000000000.0"),
        (["--duration", "nan"], "--duration", "nan"),
        (["--duration", "0"], "--duration", "0.0"),
        (["--inflow", "inf"], "--inflow", "inf"),
        (["--inflow", "-0.05"], "--inflow", "-0.05"),
        (["--kappa", "-1"], "--kappa", "-1.0"),
        (["--inflow", "150"], "--inflow/--duration", "150.0"),
        (["--seeds", "10001"], "--seeds", "10001"),
    ],
)
def test_evaluate_refuses_bad_sizes_and_world_fields(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], args: list[str], argument: str, shown: str
) -> None:
    argv = [*SWEEP, *args, "--out", str(tmp_path / "run")]  # the last value given counts
    line = refused(capsys, evaluate.main(argv), "evaluate.py")
    assert f"argument {argument}: " in line and shown in line
    assert tree(tmp_path) == []


def test_evaluate_names_a_map_file_with_a_duplicated_key(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    from scenarios import CROSSING

    path = tmp_path / "dup.json"
    path.write_text('{"name": "first", ' + json.dumps(CROSSING)[1:])
    code = evaluate.main([*SWEEP, "--domain", str(path), "--out", str(tmp_path / "run")])
    line = refused(capsys, code, "evaluate.py")
    assert str(path) in line and "duplicate key 'name'" in line
    assert tree(tmp_path) == ["dup.json"]


def test_an_inflow_of_zero_is_accepted_by_the_cli_as_by_gym_make(tmp_path: Path) -> None:
    gym.make("GuideInit-DomainII-v1", inflow=0.0).close()
    validate(SweepConfig(policies=("now",), domains=("II",), inflows=(0.0,), seeds=1))
    out = tmp_path / "run"
    argv = [*SWEEP, "--inflow", "0", "--duration", "3", "--no-plots", "--out", str(out)]
    assert evaluate.main(argv) == 0
    (record,) = [json.loads(line) for line in (out / "episodes.jsonl").read_text().splitlines()]
    assert record["arrivals"] == 0 and record["inflow"] == 0.0


def test_the_cli_and_gym_make_refuse_a_negative_inflow_with_the_same_words() -> None:
    with pytest.raises(ConfigError) as made:
        gym.make("GuideInit-DomainII-v1", inflow=-0.05)
    with pytest.raises(cli.ArgumentError) as argued:
        cli.check_world(inflow=-0.05)
    assert str(argued.value) == f"argument --inflow: {made.value}"


# --- train.py -----------------------------------------------------------------------------


@pytest.mark.parametrize("seed", ["-1", "4294967296"])
def test_train_refuses_a_seed_out_of_range_before_any_work(tmp_path: Path, seed: str) -> None:
    pytest.importorskip("sb3_contrib")
    out = tmp_path / "run"
    proc = run("train.py", "--seed", seed, "--out", out)
    assert proc.returncode == 2, proc.stderr
    line = one_line(proc.stderr, "train.py")
    assert f"argument --seed: must be an integer in [0, 2**32 - 1], got {seed}" in line
    assert tree(tmp_path) == []


@pytest.mark.parametrize(
    ("args", "argument", "shown"),
    [
        (["--seed", "-1"], "--seed", "must be an integer in [0, 2**32 - 1], got -1"),
        (
            ["--seed", "4294967296"],
            "--seed",
            "must be an integer in [0, 2**32 - 1], got 4294967296",
        ),
        (["--duration", "1e12"], "--duration", "1000000000000.0"),
        (["--inflow", "nan"], "--inflow", "nan"),
        (["--kappa", "-0.5"], "--kappa", "-0.5"),
        (["--out", "FILE"], "--out", "not a folder"),
        (["--out", "FILE/run"], "--out", "not a folder"),
        (["--domain", "procedural:castle"], "--domain", "unknown building kind 'castle'"),
        (["--domain", "procedural:rooms:x"], "--domain", "got 'x'"),
    ],
)
def test_train_refuses_bad_arguments_in_one_line(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], args: list[str], argument: str, shown: str
) -> None:
    pytest.importorskip("sb3_contrib")
    import train

    (tmp_path / "file").write_text("")
    args = [a.replace("FILE", str(tmp_path / "file")) for a in args]
    line = refused(capsys, train.main(["--out", str(tmp_path / "run"), *args]), "train.py")
    assert f"argument {argument}: " in line and shown in line
    assert tree(tmp_path) == ["file"]


# --- the analysis tools ---------------------------------------------------------------------


@pytest.mark.parametrize(
    ("names", "shown"),
    [
        (["procedural:rooms"], "'procedural:rooms' is a family of generated buildings"),
        (["II", "procedural:castle"], "unknown building kind 'castle'"),
    ],
)
def test_the_single_map_tools_refuse_a_family_or_a_malformed_name(names, shown) -> None:
    with pytest.raises(cli.ArgumentError, match="argument --domain: ") as refused_:
        cli.check_maps(names)
    assert shown in str(refused_.value)


def test_the_single_map_tools_read_all_and_any_spelling() -> None:
    names = [d.name for d in cli.check_maps(["all", "domain_ii", "procedural:open:3"])]
    assert names == ["I", "II", "III", "procedural:open:3"]
