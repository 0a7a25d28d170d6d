"""Generated buildings whose unguided travel times are those of the paper's domain of their kind.

A plan's layout (rooms, doors, corridors, partitions, entrances, destinations) is drawn by
:func:`guide_env.maps.procedural.generate`; here its lengths are then stretched until the mean
unguided travel time of sampled pedestrians is a target drawn for the plan from
:data:`TARGET_MEAN` (inside the paper's row for the kind, where the spread that comes with such
a mean falls in the row too). The spread is not fitted: whether it lands in the row is the test
of the family (``python -m guide_env.procedural_calibration``).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from guide_env.config import Config
from guide_env.crowd.population import sample_arrivals, unguided_travel_times
from guide_env.geometry import build_geometry
from guide_env.maps.model import MapError, MapSpec
from guide_env.maps.procedural import generate

# [s] the range each kind's per-plan target mean is drawn from: inside the paper's row (rooms
# 38-45, corridors 53-91, open 53-70), where the spread of a typical plan of the kind is too
TARGET_MEAN = {"rooms": (38.5, 41.0), "corridors": (58.0, 85.0), "open": (55.0, 66.0)}
SCALE_RANGE = (0.6, 1.6)  # how far a plan's lengths may be stretched
PEDESTRIANS = 6000  # sampled for each estimate of a plan's mean (the same ones each time)
STEPS = 2  # stretches after the first estimate
ELASTICITY = 3.0  # first guess of d log(mean) / d log(scale)
_TARGET_STREAM, _SAMPLE_STREAM = 101, 102


def unguided_mean(spec: MapSpec, config: Config, seed: int, pedestrians: int) -> float:
    """[s] Mean unguided travel time of ``pedestrians`` sampled in ``spec`` (stream ``seed``)."""
    geometry = build_geometry(spec, config)
    arrivals = sample_arrivals(geometry, config, seed, count=pedestrians)
    return float(unguided_travel_times(geometry, config, arrivals)[0].mean())


def calibrated_map(
    kind: str,
    seed: int,
    config: Config | None = None,
    target_mean: tuple[float, float] | None = None,
    **overrides: Any,
) -> MapSpec:
    """Plan ``seed`` of ``kind`` stretched so that its unguided mean travel time is near a
    target drawn from ``target_mean`` (default :data:`TARGET_MEAN`); ``overrides`` go to the
    generator. The stretch stays in :data:`SCALE_RANGE` (a plan that needs more is left at the
    bound). The same arguments give the same map in any process."""
    config = config if config is not None else Config()
    lo, hi = TARGET_MEAN[kind] if target_mean is None else target_mean
    if not 0.0 < lo <= hi:
        raise ValueError(f"target_mean must be (lo, hi) with 0 < lo <= hi, got {target_mean!r}")
    rng = np.random.default_rng(np.random.SeedSequence([int(seed), _TARGET_STREAM]))
    target = float(rng.uniform(lo, hi))
    sample = int(np.random.SeedSequence([int(seed), _SAMPLE_STREAM]).generate_state(1)[0])
    # the mean grows much faster than the lengths (a fixed labelling range sees less of a
    # larger plan): fit log(mean) = a + e log(scale) through the estimates, e first guessed
    scale, spec = 1.0, generate(kind, seed, config, 1.0, **overrides)
    points: list[tuple[float, float]] = []
    best = (np.inf, spec)  # the estimate nearest the target, and its plan
    for _ in range(STEPS + 1):
        points.append((np.log(scale), np.log(unguided_mean(spec, config, sample, PEDESTRIANS))))
        best = min(best, (abs(points[-1][1] - np.log(target)), spec), key=lambda b: b[0])
        if len(points) == STEPS + 1:
            break
        (x0, y0), (x1, y1) = points[-2:] if len(points) > 1 else (points[0], points[0])
        slope = (y1 - y0) / (x1 - x0) if x1 != x0 and y1 != y0 else ELASTICITY
        wanted = float(np.clip(round(np.exp(x1 + (np.log(target) - y1) / max(slope, 0.5)), 3),
                               *SCALE_RANGE))  # fmt: skip
        if wanted == scale:
            break
        try:
            spec = generate(kind, seed, config, wanted, **overrides)
        except MapError:
            raise  # a plan the generator should never make
        except ValueError:  # stretched past what the kind's parameters allow: keep the last
            break
        scale = wanted
    return best[1]
