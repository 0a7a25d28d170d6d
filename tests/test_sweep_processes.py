"""evaluate.py's processes: a killed sweep leaves no worker behind and resumes without loss; the
numba compile notice appears once on a cold cache and never on a warm one."""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from guide_env import jit
from guide_env.crowd.rng import derive_keys

ROOT = Path(__file__).resolve().parents[1]
ARGS = ["--policy", "now", "uncertainty", "--domain", "II", "--inflow", "0.05", "--no-plots"]


def evaluate(*args: str | Path, stderr: int = subprocess.PIPE, env: dict | None = None) -> Any:
    """``python evaluate.py ARGS`` started in the background (a ``subprocess.Popen``)."""
    return subprocess.Popen(
        [sys.executable, str(ROOT / "evaluate.py"), *map(str, args)],
        cwd=ROOT,
        stdout=subprocess.DEVNULL,
        stderr=stderr,
        text=True,
        env=env,
    )


def _stat(pid: int) -> list[str] | None:
    """The fields of /proc/PID/stat after the command name (state is [0], ppid [1], start
    time [19]), or None once the process is gone."""
    try:
        return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    except OSError:
        return None


def _cmdline(pid: int) -> bytes:
    try:
        return Path(f"/proc/{pid}/cmdline").read_bytes()
    except OSError:
        return b""


def descendants(pid: int) -> dict[int, str]:
    """Every living descendant of ``pid``, with its start time (against a reused pid)."""
    parents = {}
    for entry in os.listdir("/proc"):
        if entry.isdigit() and (fields := _stat(int(entry))) is not None:
            parents[int(entry)] = fields
    found: dict[int, str] = {}
    frontier = [pid]
    while frontier:
        parent = frontier.pop()
        for child, fields in parents.items():
            if int(fields[1]) == parent and child not in found:
                found[child] = fields[19]
                frontier.append(child)
    return found


def alive(processes: dict[int, str]) -> list[int]:
    """Those still running: neither gone, nor a zombie, nor a new process on a reused pid."""
    out = []
    for pid, started in processes.items():
        fields = _stat(pid)
        if fields is not None and fields[0] != "Z" and fields[19] == started:
            out.append(pid)
    return out


@pytest.mark.skipif(not Path("/proc/self/stat").exists(), reason="needs /proc")
def test_a_killed_sweep_leaves_no_process_and_resumes_without_loss(tmp_path: Path) -> None:
    out = tmp_path / "run"
    args = [*ARGS, "--seeds", "40", "--duration", "200", "--out", out]
    proc = evaluate(*args, "--workers", "2", stderr=subprocess.DEVNULL)
    episodes = out / "episodes.jsonl"
    deadline = time.monotonic() + 240
    workers: dict[int, str] = {}
    while time.monotonic() < deadline and proc.poll() is None:
        family = descendants(proc.pid)
        workers = {p: s for p, s in family.items() if b"spawn_main" in _cmdline(p)}
        if len(workers) == 2 and episodes.exists() and episodes.read_text().count("\n") >= 4:
            break  # the first episode of each policy ran in the parent, later ones in the pool:
            # its workers have started (a worker still importing has no parent watch yet)
        time.sleep(0.1)
    assert proc.poll() is None and len(workers) == 2, "the pool never started"
    family = descendants(proc.pid)  # the workers and multiprocessing's resource tracker
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    wait_until = time.monotonic() + 5
    while alive(family) and time.monotonic() < wait_until:
        time.sleep(0.1)
    left = alive(family)
    for pid in left:  # do not leave them to the next test
        os.kill(pid, signal.SIGKILL)
    assert not left, f"processes of the killed sweep still running: {left}"

    before = episodes.read_text().splitlines(keepends=True)
    complete = [line for line in before if line.endswith("\n")]
    resumed = evaluate(*args, "--workers", "1")
    _, err = resumed.communicate(timeout=600)
    assert resumed.returncode == 0, err
    after = episodes.read_text().splitlines(keepends=True)
    assert after[: len(complete)] == complete  # finished episodes kept, not rerun
    keys = [tuple(json.loads(line)[k] for k in ("policy", "seed")) for line in after]
    assert sorted(keys) == sorted((p, s) for p in ("now", "uncertainty") for s in range(40))


def test_a_cold_cache_is_announced_once_and_a_warm_one_not(tmp_path: Path) -> None:
    # This pass's cache without the random streams' kernels: the workers compile those (a
    # fraction of a second, where an empty cache would compile every kernel in each of them)
    # and the run says so once; run again, everything loads and nothing is said.
    derive_keys(np.uint64(1), 1, 0, 2)  # in this pass's cache, whatever ran before
    cache = tmp_path / "numba"
    shutil.copytree(os.environ["NUMBA_CACHE_DIR"], cache)
    dropped = list(cache.rglob("rng.*.nb[ic]"))
    assert dropped
    for f in dropped:
        f.unlink()
    env = {**os.environ, "NUMBA_CACHE_DIR": str(cache)}
    args = ["--policy", "now", "--domain", "II", "--inflow", "0.05", "--seeds", "3"]
    args += ["--duration", "30", "--workers", "2", "--no-plots"]
    for run in ("cold", "warm"):
        proc = evaluate(*args, "--out", tmp_path / run, env=env)
        _, err = proc.communicate(timeout=900)
        assert proc.returncode == 0, err
        if run == "cold":
            assert err.count(jit.COMPILING) == 1 and "numba kernels compiled in " in err, err
        else:
            assert jit.COMPILING not in err
    assert list(cache.rglob("rng.derive_keys-*.nbi"))  # compiled again and cached
