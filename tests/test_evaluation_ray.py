"""The Ray sweep backend: same records as the local runner; a clear error without Ray."""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Any

import pytest

from guide_env.config import Config
from harness.local_backend import LocalBackend
from harness.ray_backend import RayBackend, run_with_ray
from harness.sweep import (
    SweepConfig,
    SweepError,
    record_key,
    run_sweep,
    strip_wall,
)

TINY = SweepConfig(
    policies=("now", "keep"), domains=("II",), inflows=(0.05,), seeds=2, world=Config(duration=60)
)


def test_missing_ray_is_a_clear_sweep_error(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setitem(sys.modules, "ray", None)  # makes ``import ray`` raise ImportError
    with pytest.raises(SweepError, match=r"ray backend needs Ray: pip install 'ray\[default\]'"):
        run_with_ray(TINY.keys(), TINY, lambda record: None)


def test_the_ray_backend_says_when_episodes_start_then_runs_them(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    from harness import ray_backend

    calls: list[Any] = []
    monkeypatch.setattr(ray_backend, "run_with_ray", lambda *args: calls.append(args))
    deliver = calls.append
    RayBackend("ray://head:10001")(TINY.keys(), TINY, deliver, lambda n: calls.append(n))
    assert calls == [len(TINY.keys()), (TINY.keys(), TINY, deliver, "ray://head:10001")]


@pytest.fixture(scope="module")
def local_ray() -> Any:
    ray = pytest.importorskip("ray")
    ray.init(num_cpus=2, include_dashboard=False)
    yield ray
    ray.shutdown()


def test_ray_backend_matches_local_runner(local_ray: Any, tmp_path: Path) -> None:
    local = run_sweep(TINY, tmp_path / "local", LocalBackend(1))

    records: list[dict[str, Any]] = []
    run_with_ray(TINY.keys(), TINY, records.append)

    assert len(records) == len(TINY.keys())
    assert all(r["wall_time"] >= 0 for r in records)
    got = sorted((strip_wall(r) for r in records), key=record_key)
    assert got == [strip_wall(r) for r in local]
    assert local_ray.is_initialized()  # a Ray instance it did not start is left running


def test_ray_backend_without_keys_does_nothing(local_ray: Any) -> None:
    records: list[dict[str, Any]] = []
    run_with_ray([], TINY, records.append)
    assert records == []


def test_the_ray_backend_runs_a_sweep_into_its_folder(local_ray: Any, tmp_path: Path) -> None:
    started: list[tuple[int, int]] = []
    records = run_sweep(
        TINY, tmp_path / "ray", RayBackend(), pending_hook=lambda *a: started.append(a)
    )
    assert started == [(0, len(TINY.keys()))]
    local = run_sweep(TINY, tmp_path / "local", LocalBackend(1))
    assert [strip_wall(r) for r in records] == [strip_wall(r) for r in local]
