"""How generated buildings compare with the paper's rows of unguided travel times.

``python -m harness.procedural_calibration --kind rooms corridors open --maps 100`` generates
maps ``0 .. maps - 1`` of each kind (the first maps of evaluation pool 0) as the procedural
environments do (:func:`guide_env.procedural.calibrated_map`, cached), samples fresh unguided
pedestrians in each, and reports the share of maps whose travel-time mean and standard
deviation both fall in the row of the paper's domain of that kind (rooms: I, corridors: II,
open: III), with the spread over maps. The last line is one JSON object.
"""

from __future__ import annotations

import argparse
import json
import sys
import time

import numpy as np
from tqdm import tqdm

from guide_env.config import Config
from guide_env.geometry import get_geometry
from guide_env.maps.builtin import UNGUIDED_ROWS
from guide_env.maps.procedural import KINDS, REDRAWN
from guide_env.procedural import PAPER_ROW, pool_maps, sampled_travel_times


def map_statistics(
    kind: str, seed: int, config: Config, pedestrians: int
) -> tuple[float, float, bool]:
    """Mean and standard deviation [s] of ``pedestrians`` unguided travel times in map ``seed``,
    and whether the calibration drew its layout again."""
    (spec,) = pool_maps(kind, [seed], config)  # cached: an evaluation of these maps reuses them
    times = sampled_travel_times(get_geometry(spec, config), config, seed, pedestrians)
    return float(times.mean()), float(times.std()), REDRAWN in spec.name


def calibration(kind: str, maps: int, config: Config, pedestrians: int, progress: bool) -> dict:
    """The share of ``maps`` maps of ``kind`` inside its paper row, and the spread over maps."""
    lo_m, hi_m, lo_s, hi_s = UNGUIDED_ROWS[PAPER_ROW[kind]]
    start = time.perf_counter()
    stats = np.array(
        [
            map_statistics(kind, seed, config, pedestrians)
            for seed in tqdm(range(maps), desc=kind, disable=not progress)
        ]
    )
    mean, std = stats[:, 0], stats[:, 1]
    mean_in = (mean >= lo_m) & (mean <= hi_m)
    std_in = (std >= lo_s) & (std <= hi_s)
    return {
        "kind": kind,
        "paper_row": PAPER_ROW[kind],
        "maps": maps,
        "inside_share": float((mean_in & std_in).mean()),
        "mean_inside_share": float(mean_in.mean()),
        "std_inside_share": float(std_in.mean()),
        "redrawn_share": float(stats[:, 2].mean()),
        "mean_s_p10_p50_p90": [round(float(v), 1) for v in np.percentile(mean, [10, 50, 90])],
        "std_s_p10_p50_p90": [round(float(v), 1) for v in np.percentile(std, [10, 50, 90])],
        "seconds": round(time.perf_counter() - start, 1),
    }


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m harness.procedural_calibration", description=__doc__.splitlines()[0]
    )
    parser.add_argument("--kind", nargs="+", choices=list(KINDS), default=list(KINDS))
    parser.add_argument("--maps", type=int, default=100, help="maps per kind (seeds 0 .. N-1)")
    parser.add_argument("--pedestrians", type=int, default=1000, help="sampled per map")
    args = parser.parse_args(argv)
    if args.maps < 1:
        parser.error(f"--maps must be at least 1, got {args.maps}")
    if args.pedestrians < 2:
        parser.error(f"--pedestrians must be at least 2, got {args.pedestrians}")
    config = Config()
    results = {}
    for kind in args.kind:
        r = calibration(kind, args.maps, config, args.pedestrians, sys.stderr.isatty())
        lo_m, hi_m, lo_s, hi_s = UNGUIDED_ROWS[r["paper_row"]]
        print(
            f"{kind:10s} inside row {r['paper_row']} (mean {lo_m}-{hi_m} s, std {lo_s}-{hi_s} "
            f"s): {r['inside_share']:.0%} of {r['maps']} maps (mean {r['mean_inside_share']:.0%},"
            f" std {r['std_inside_share']:.0%}; {r['redrawn_share']:.0%} redrawn); mean "
            f"p10/50/90 {r['mean_s_p10_p50_p90']}, std {r['std_s_p10_p50_p90']}",
            flush=True,
        )
        results[kind] = r
    print(json.dumps(results))
    return 0


if __name__ == "__main__":
    sys.exit(main())
