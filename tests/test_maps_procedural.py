"""Generated floor plans: valid by construction, deterministic, ordinary map files."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest
import shapely
from hypothesis import given, settings
from hypothesis import strategies as st

from guide_env.config import Config
from guide_env.geometry import build_geometry
from guide_env.maps import load_map, save_map, validate
from guide_env.maps.procedural import KINDS, REDRAWN, generate, kind_params
from guide_env.procedural import (
    calibrated_map,
    row_bounds,
    row_miss,
    sampled_travel_times,
    target_window,
)
from guide_env.viz.draw import main as draw_main
from harness.procedural_calibration import calibration


@pytest.mark.parametrize("kind", list(KINDS))
def test_procedural__a_hundred_maps_per_kind_are_valid_and_within_their_ranges(kind):
    params = kind_params(kind)
    for seed in range(100):
        spec = generate(kind, seed)  # map_from_dict validates; a failure raises MapError
        assert params.entrances[0] <= len(spec.entrances) <= params.entrances[1], seed
        assert 1 <= len(spec.destinations) <= params.destinations[1], seed
        assert spec.robot_home is not None
        assert spec.free_space.covers(shapely.Point(spec.robot_home))
        assert spec.source == f"procedural:{kind}:{seed}"
    # most plans get every destination they drew
    counts = [len(generate(kind, s).destinations) for s in range(30)]
    assert sum(c >= params.destinations[0] for c in counts) >= 25


@settings(max_examples=25, deadline=None)
@given(
    kind=st.sampled_from(list(KINDS)),
    seed=st.integers(0, 2**40),
    margin=st.sampled_from([0.25, 0.3, 0.35]),
)
def test_procedural__any_seed_gives_a_valid_map_under_the_model_config(kind, seed, margin):
    config = Config(body_margin=margin)
    spec = generate(kind, seed, config)
    validate(spec, config)


@pytest.mark.parametrize("kind", list(KINDS))
def test_procedural__same_seed_same_map_in_another_process_and_through_a_file(kind, tmp_path):
    spec = generate(kind, 12)
    assert generate(kind, 12).content_hash() == spec.content_hash()
    assert generate(kind, 13).content_hash() != spec.content_hash()
    code = (
        f"from guide_env.maps.procedural import generate; "
        f"print(generate({kind!r}, 12).content_hash())"
    )
    other = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert other.stdout.strip() == spec.content_hash()
    path = tmp_path / f"{kind}.json"
    save_map(spec, path)
    assert load_map(path).content_hash() == spec.content_hash()
    assert json.loads(path.read_text())["format"] == "guideinit-map/1"


def test_procedural__kinds_differ_in_shape():
    rooms, corridors, open_area = (generate(k, 0) for k in ("rooms", "corridors", "open"))
    assert len(rooms.free_space.interiors) >= 1  # the core
    assert not corridors.free_space.interiors  # corridors only
    assert len(open_area.free_space.interiors) >= 1  # partitions
    # corridors are narrow: their area is small for their extent
    x0, y0, x1, y1 = corridors.bounds
    assert corridors.free_space.area < 0.3 * (x1 - x0) * (y1 - y0)


def test_procedural__parameters_change_the_plan_and_bad_ones_are_named():
    small = generate("rooms", 3, room_width=(4.0, 4.0), room_depth=(4.0, 4.0))
    large = generate("rooms", 3, room_width=(6.0, 6.0), room_depth=(6.0, 6.0))
    assert large.free_space.area > 2.0 * small.free_space.area * 0.9
    wide = generate("rooms", 3, columns=(4, 4), rows=(4, 4))
    assert len(wide.free_space.interiors) == 1 and wide.free_space.area > small.free_space.area
    assert len(generate("corridors", 1, crossings=(2, 2), t_chance=0.0).entrances) >= 2
    with pytest.raises(ValueError, match="unknown building kind 'hall'"):
        generate("hall", 0)
    with pytest.raises(ValueError, match=r"unknown rooms parameter.*'width'"):
        generate("rooms", 0, width=(1, 2))
    with pytest.raises(ValueError, match=r"'room_width' must be a pair.*got \(5.0, 4.0\)"):
        generate("rooms", 0, room_width=(5.0, 4.0))
    with pytest.raises(ValueError, match="'columns' must be a pair of integers"):
        generate("rooms", 0, columns=(2, 3))
    with pytest.raises(ValueError, match="'entrances' allows at most 3"):
        generate("open", 0, entrances=(2, 4))
    with pytest.raises(ValueError, match="seed must be a non-negative integer"):
        generate("open", -1)


def test_procedural__a_generated_map_draws_with_the_drawing_command(tmp_path):
    path = tmp_path / "corridors.json"
    save_map(generate("corridors", 5), path)
    out = tmp_path / "corridors.png"
    assert draw_main(["--domain", str(path), "--pedestrians", "3", "--out", str(out)]) == 0
    assert out.stat().st_size > 1000


def test_procedural__calibrated_plans_are_stretched_to_their_target_mean():
    config = Config()
    for seed in range(3):
        spec = calibrated_map("corridors", seed, config, target_mean=(60.0, 60.0))
        times = sampled_travel_times(build_geometry(spec, config), config, 999, 4000)
        assert abs(times.mean() - 60.0) < 6.0
        again = calibrated_map("corridors", seed, config, target_mean=(60.0, 60.0))
        assert spec.content_hash() == again.content_hash()
    longer = calibrated_map("corridors", 0, config, target_mean=(75.0, 75.0))
    shorter = calibrated_map("corridors", 0, config, target_mean=(60.0, 60.0))
    assert longer.name == shorter.name  # the same layout (both fit the row), stretched more
    assert longer.free_space.area > shorter.free_space.area
    # at 85 s this layout's spread would leave the row (above 147 s): another layout
    assert REDRAWN in calibrated_map("corridors", 0, config, target_mean=(85.0, 85.0)).name
    with pytest.raises(ValueError, match="target_mean"):
        calibrated_map("rooms", 0, config, target_mean=(50.0, 40.0))


def test_procedural__calibration_reports_shares_over_maps():
    r = calibration("corridors", 4, Config(), 200, progress=False)
    assert r["maps"] == 4 and r["paper_row"] == "II"
    assert 0.0 <= r["inside_share"] <= min(r["mean_inside_share"], r["std_inside_share"]) <= 1.0
    assert r["mean_s_p10_p50_p90"] == sorted(r["mean_s_p10_p50_p90"])
    assert all(v > 0 for v in r["std_s_p10_p50_p90"])


def test_procedural__a_redraw_is_another_layout_of_the_same_seed():
    first, again = generate("rooms", 4), generate("rooms", 4, draw=0)
    other = generate("rooms", 4, draw=2)
    assert first.content_hash() == again.content_hash() != other.content_hash()
    assert REDRAWN not in first.name and other.name == f"procedural rooms 4, {REDRAWN} 2"
    assert generate("rooms", 4, draw=2).content_hash() == other.content_hash()
    with pytest.raises(ValueError, match="draw must be a non-negative integer"):
        generate("rooms", 4, draw=-1)


def test_procedural__targets_keep_the_spread_in_the_row_or_redraw():
    """A layout's target mean is where its spread-to-mean ratio puts both in the row (2% in);
    with no such mean the layout is redrawn. Rooms' row: mean 38-45 s, std 34-40 s."""
    m_lo, m_hi, s_lo, s_hi = row_bounds("rooms")
    assert (m_lo, m_hi, s_lo, s_hi) == pytest.approx((38.76, 44.1, 34.68, 39.2))

    def times(mean: float, ratio: float) -> np.ndarray:  # two values: that mean and std
        return np.array([mean * (1 - ratio), mean * (1 + ratio)])

    mid = target_window("rooms", (39.0, 44.0), times(40.0, 0.9))
    assert mid == pytest.approx((39.0, 39.2 / 0.9))
    low = target_window("rooms", (39.0, 44.0), times(30.0, 0.82))  # needs a longer mean
    assert low == pytest.approx((34.68 / 0.82, 44.0))
    assert target_window("rooms", (39.0, 44.0), times(40.0, 1.1)) is None  # spread too wide
    assert row_miss("rooms", times(40.0, 0.95)) == 0.0
    assert row_miss("rooms", times(40.0, 1.05)) == pytest.approx((42.0 - 39.2) / 42.0)
    assert row_miss("rooms", times(50.0, 0.75)) > 0.0  # mean above the row
