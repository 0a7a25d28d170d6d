"""Generated buildings whose unguided travel times are those of the paper's domain of their kind.

A plan's layout (rooms, doors, corridors, partitions, entrances, destinations) is drawn by
:func:`guide_env.maps.procedural.generate`; here its lengths are then stretched until the mean
unguided travel time of sampled pedestrians is a target chosen for the plan. The target lies in
:data:`TARGET_MEAN` (inside the paper's row for the kind) where the layout's spread, which
grows with its mean, falls in the row as well. A layout with no such target, or that misses the
row once stretched, is drawn again. Whether fresh pedestrians land in the row is the test of
the family (``python -m harness.procedural_calibration``).
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
from pathlib import Path
from typing import Any

import numpy as np
from tqdm import tqdm

from guide_env.config import Config
from guide_env.crowd.population import sample_arrivals, unguided_travel_times
from guide_env.geometry import Geometry, build_geometry, geometry_path, get_geometry
from guide_env.maps import load_map, save_map
from guide_env.maps.builtin import UNGUIDED_ROWS
from guide_env.maps.model import MapError, MapSpec
from guide_env.maps.procedural import KINDS, generate, kind_params
from guide_env.paths import cache_dir

PAPER_ROW = {"rooms": "I", "corridors": "II", "open": "III"}  # the built-in domain of each kind
# [s] the range each kind's target means lie in: inside the paper's row (UNGUIDED_ROWS: rooms
# 38-45, corridors 53-91, open 53-70) by MARGIN at least
TARGET_MEAN = {"rooms": (39.0, 44.0), "corridors": (58.0, 85.0), "open": (55.0, 66.0)}
MARGIN = 0.02  # [-] how far inside the row's bounds a calibrated plan must be (sampling noise)
DRAWS = 8  # layouts tried for one seed
SCALE_RANGE = (0.6, 1.6)  # how far a plan's lengths may be stretched
PEDESTRIANS = 6000  # sampled for each estimate of a plan's mean (the same ones each time)
STEPS = 2  # stretches after the first estimate
ELASTICITY = 3.0  # first guess of d log(mean) / d log(scale)
_TARGET_STREAM, _SAMPLE_STREAM, _MAP_STREAM = 101, 102, 103
POOL_STRIDE = 1_000_000  # pool s holds map seeds s * POOL_STRIDE + i: pools never share a map
VERSION = 2  # of the generators and the calibration: cached maps of another are not used
MODEL_FIELDS = (
    "dt",
    "max_travel_time",
    "speed",
    "label_radius",
    "fov",
    "look_rate",
    "arrival_radius",
    "body_margin",
    "cell_size",
    "n_directions",
    "isovist_tolerance",
    "max_cells",
)


def sampled_travel_times(
    geometry: Geometry, config: Config, seed: int, pedestrians: int
) -> np.ndarray:
    """[s] Unguided travel times of ``pedestrians`` sampled in a map (stream ``seed``)."""
    arrivals = sample_arrivals(geometry, config, seed, count=pedestrians)
    return unguided_travel_times(geometry, config, arrivals)[0]


def calibrated_map(
    kind: str,
    seed: int,
    config: Config | None = None,
    target_mean: tuple[float, float] | None = None,
    **overrides: Any,
) -> MapSpec:
    """Plan ``seed`` of ``kind``, stretched so that its unguided mean travel time is a target
    from ``target_mean`` (default :data:`TARGET_MEAN`) at which its spread lies in the kind's
    row too; a layout with no such target, or that misses the row once stretched, is drawn
    again (at most :data:`DRAWS` layouts, then the nearest miss is kept). ``overrides`` go to
    the generator. The same arguments give the same map in any process."""
    config = config if config is not None else Config()
    lo, hi = TARGET_MEAN[kind] if target_mean is None else target_mean
    if not 0.0 < lo <= hi:
        raise ValueError(f"target_mean must be (lo, hi) with 0 < lo <= hi, got {target_mean!r}")
    rng = np.random.default_rng(np.random.SeedSequence([int(seed), _TARGET_STREAM]))
    where = float(rng.uniform())  # how far into its window a layout's target lies
    sample = int(np.random.SeedSequence([int(seed), _SAMPLE_STREAM]).generate_state(1)[0])
    nearest: tuple[float, MapSpec] | None = None
    for draw in range(DRAWS):
        spec = generate(kind, seed, config, 1.0, draw, **overrides)
        times = _travel_times(spec, config, sample)
        window = target_window(kind, (lo, hi), times)
        if window is not None:
            target = window[0] + where * (window[1] - window[0])
            spec, times = _stretched(
                kind, seed, draw, config, target, (spec, times), sample, overrides
            )
            if row_miss(kind, times) == 0.0:
                return spec
        if nearest is None or row_miss(kind, times) < nearest[0]:
            nearest = (row_miss(kind, times), spec)
    assert nearest is not None
    return nearest[1]


def row_bounds(kind: str) -> tuple[float, float, float, float]:
    """[s] The paper's row for ``kind`` (mean lo, hi, std lo, hi), :data:`MARGIN` inside."""
    m_lo, m_hi, s_lo, s_hi = UNGUIDED_ROWS[PAPER_ROW[kind]]
    inner = 1.0 + MARGIN, 1.0 - MARGIN
    return m_lo * inner[0], m_hi * inner[1], s_lo * inner[0], s_hi * inner[1]


def row_miss(kind: str, times: np.ndarray) -> float:
    """How far (relative, summed over mean and spread) ``times`` lie outside the kind's row as
    :func:`row_bounds` gives it: 0 inside."""
    m_lo, m_hi, s_lo, s_hi = row_bounds(kind)
    mean, std = float(times.mean()), float(times.std())
    return max(0.0, m_lo - mean, mean - m_hi) / mean + max(0.0, s_lo - std, std - s_hi) / std


def target_window(
    kind: str, means: tuple[float, float], times: np.ndarray
) -> tuple[float, float] | None:
    """The target means in ``means`` at which a layout with the spread-to-mean ratio of
    ``times`` has its spread in the row; None if there are none. (The ratio is the unstretched
    layout's: the check after stretching catches a layout whose ratio moved.)"""
    _, _, s_lo, s_hi = row_bounds(kind)
    ratio = float(times.std() / times.mean())
    lo, hi = max(means[0], s_lo / ratio), min(means[1], s_hi / ratio)
    return (lo, hi) if lo <= hi else None


def _travel_times(spec: MapSpec, config: Config, sample: int) -> np.ndarray:
    return sampled_travel_times(build_geometry(spec, config), config, sample, PEDESTRIANS)


def _stretched(
    kind: str,
    seed: int,
    draw: int,
    config: Config,
    target: float,
    first: tuple[MapSpec, np.ndarray],
    sample: int,
    overrides: dict[str, Any],
) -> tuple[MapSpec, np.ndarray]:
    """Layout ``draw`` of plan ``seed`` stretched towards the target mean, from its unstretched
    ``first`` plan and travel times: the estimated plan nearest the target, and its times.
    The stretch stays in :data:`SCALE_RANGE` (a plan that needs more is left at the bound)."""
    # the mean grows much faster than the lengths (a fixed labelling range sees less of a
    # larger plan): fit log(mean) = a + e log(scale) through the estimates, e first guessed
    scale, (spec, times) = 1.0, first
    points: list[tuple[float, float]] = []
    best = (np.inf, spec, times)  # the estimate nearest the target
    for _ in range(STEPS + 1):
        points.append((np.log(scale), np.log(times.mean())))
        if abs(points[-1][1] - np.log(target)) < best[0]:
            best = (abs(points[-1][1] - np.log(target)), spec, times)
        if len(points) == STEPS + 1:
            break
        (x0, y0), (x1, y1) = points[-2:] if len(points) > 1 else (points[0], points[0])
        slope = (y1 - y0) / (x1 - x0) if x1 != x0 and y1 != y0 else ELASTICITY
        wanted = float(
            np.clip(round(np.exp(x1 + (np.log(target) - y1) / max(slope, 0.5)), 3), *SCALE_RANGE)
        )
        if wanted == scale:
            break
        try:
            spec = generate(kind, seed, config, wanted, draw, **overrides)
        except MapError:
            raise  # a plan the generator should never make
        except ValueError:  # stretched past what the kind's parameters allow: keep the last
            break
        scale, times = wanted, _travel_times(spec, config, sample)
    return best[1], best[2]


def pool_seeds(pool: int, seed: int) -> list[int]:
    """The map seeds of pool ``seed`` of ``pool`` maps (disjoint from every other pool's)."""
    if isinstance(pool, bool) or not isinstance(pool, int) or not 1 <= pool < POOL_STRIDE:
        raise ValueError(f"pool must be an integer in [1, {POOL_STRIDE}), got {pool!r}")
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise ValueError(f"the pool's seed must be a non-negative integer, got {seed!r}")
    return [seed * POOL_STRIDE + i for i in range(pool)]


def episode_map(episode: int, pool: int) -> int:
    """The index of the map that episode ``episode`` runs in, in a pool of ``pool`` maps: a
    given episode seed names one map and one crowd, in any process (training's and validation's
    episodes, and a learner's warm start, agree on it)."""
    rng = np.random.default_rng(np.random.SeedSequence([int(episode), _MAP_STREAM]))
    return int(rng.integers(pool))


def pool_maps(
    kind: str,
    seeds: list[int],
    config: Config | None = None,
    progress: bool = False,
    **overrides: Any,
) -> list[MapSpec]:
    """The calibrated maps of ``seeds`` (:func:`calibrated_map`), each cached on disk with its
    geometry once made, so a pool is built once per machine."""
    if kind not in KINDS:
        raise ValueError(f"unknown building kind {kind!r}; valid ones: {', '.join(KINDS)}")
    config = config if config is not None else Config()
    folder = cache_dir() / "procedural"
    maps = []
    for seed in tqdm(seeds, desc=f"{kind} maps", disable=not progress, leave=False):
        path = folder / f"{kind}-{_map_key(kind, seed, config, overrides)}.json"
        spec = _cached(path, config)
        if spec is None:
            spec = calibrated_map(kind, seed, config, **overrides)
            folder.mkdir(parents=True, exist_ok=True)
            tmp = path.with_suffix(".tmp.json")
            save_map(spec, tmp)
            tmp.replace(path)
        if not geometry_path(spec, config).exists():  # built now rather than at first use
            get_geometry(spec, config)
        maps.append(spec)
    return maps


def _map_key(kind: str, seed: int, config: Config, overrides: dict[str, Any]) -> str:
    """What a calibrated map depends on: the kind's parameters and target, the pedestrian model
    and its discretisation; not the episode (inflow, duration), the robot or its perception."""
    model = {f: getattr(config, f) for f in MODEL_FIELDS}
    target = overrides.get("target_mean", TARGET_MEAN[kind])
    params = dataclasses.asdict(
        kind_params(kind, **{k: v for k, v in overrides.items() if k != "target_mean"})
    )
    method = [SCALE_RANGE, PEDESTRIANS, STEPS, ELASTICITY, MARGIN, DRAWS]
    blob = json.dumps(
        [VERSION, kind, seed, params, target, model, method], sort_keys=True, default=str
    )
    return hashlib.sha256(blob.encode()).hexdigest()[:20]


def _cached(path: Path, config: Config) -> MapSpec | None:
    try:
        return load_map(path, config)
    except (OSError, MapError):
        return None  # missing or damaged: made again
