"""How good is the robot's belief? Scores it against the simulator's hidden truth.

An analysis tool, not part of any agent: it reads each pedestrian's true destination and mode,
which no agent may read. The robot keeps course (no guidance), and at every decision every
pedestrian in the map that the robot knows of is one row (everyone, unless its sensor sees only
what is in sight): its belief over (g, c) and the truth.

- information gain [nats per row]: ``log b(true g, c)`` minus the log of the even prior
  ``1 / 2G``, and minus the log of a constant belief that knows only the share of searchers
  (measured on the same rows, so it is a generous reference); a truth below 1e-6 counts as
  1e-6, so a ruled-out truth costs about 14 nats rather than an infinity;
- Brier score of P(uncertain) against "is searching", beside the constant share's;
- reliability of P(uncertain): rows by decile of P(uncertain), mean predicted against the observed
  share of searchers (a reliable belief has them equal);
- the share of rows whose truth has probability below 1e-6 (the belief has ruled it out);
- mean P(true destination) by time since entry.

    python -m harness.belief_quality --domain II --seeds 6
"""

from __future__ import annotations

import argparse
import itertools
import json
import math
import sys
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from guide_env.build import build_world
from guide_env.crowd.kernels import EXPLORE, PAUSE, ROUTE, STAND
from guide_env.domain import Domain
from guide_env.world import Action, GuidanceWorld
from harness import cli

RULED_OUT = 1e-6  # [-] a truth this improbable counts as ruled out
AGE_BINS = (0.0, 5.0, 10.0, 20.0, 40.0, 80.0, 160.0, math.inf)  # [s] time since entry


@dataclass(frozen=True)
class BeliefRows:
    """One row per (pedestrian, decision): the belief and the hidden truth."""

    p_truth: np.ndarray  # (r,) belief of the true (g, c)
    p_uncertain: np.ndarray  # (r,)
    searching: np.ndarray  # (r,) bool: truly searching
    p_destination: np.ndarray  # (r,) belief's marginal of the true destination
    age: np.ndarray  # (r,) [s] time in the map
    n_destinations: int

    @staticmethod
    def concat(parts: list[BeliefRows]) -> BeliefRows:
        if not parts:
            raise ValueError("no belief rows to score")
        return BeliefRows(
            *(np.concatenate([getattr(p, f) for p in parts]) for f in _ARRAYS),
            n_destinations=parts[0].n_destinations,
        )


_ARRAYS = ("p_truth", "p_uncertain", "searching", "p_destination", "age")


@dataclass(frozen=True)
class Quality:
    """Scores of a set of belief rows (see the module docstring)."""

    rows: int
    share_searching: float
    gain_over_uniform: float  # [nats / row]
    gain_over_share: float  # [nats / row]
    brier: float
    brier_share: float
    ruled_out: float  # share of rows with the truth below RULED_OUT
    certain_but_searching: float  # share searching among rows with P(uncertain) < 0.1 (nan: none)
    reliability: list[dict[str, float]] = field(default_factory=list)
    destination_by_age: list[dict[str, float]] = field(default_factory=list)

    def calibrated(self, min_rows: int = 200, tolerance: float = 0.1) -> bool:
        """Every decile with at least ``min_rows`` rows is within ``tolerance`` of its share."""
        full = [b for b in self.reliability if b["rows"] >= min_rows]
        return bool(full) and all(abs(b["predicted"] - b["observed"]) <= tolerance for b in full)


def collect_rows(world: GuidanceWorld, seeds: list[int]) -> BeliefRows:
    """Run keep-course episodes of ``world`` and gather a row per pedestrian in the map (and
    known to the robot) at every decision."""
    n_g = world.geometry.n_destinations
    parts = []
    for seed in seeds:
        world.reset(int(seed))
        keep = [Action.keep()] * world.n_robots
        rows: dict[str, list[np.ndarray]] = {k: [] for k in _ARRAYS}
        state = world.crowd.state
        while not world.done:
            world.decide(keep)
            ids = np.flatnonzero(world.present())
            if ids.size == 0:
                continue
            belief = world.perception.beliefs[ids]
            mode = state.mode[ids]
            dest = state.dest[ids].astype(np.int64)
            pausing = mode == PAUSE  # stands after declining an offer, route known or not
            searching = (mode == EXPLORE) | (pausing & (state.wp[ids] < 0))
            known = (mode == ROUTE) | (mode == STAND) | (pausing & (state.wp[ids] >= 0))
            if not np.all(searching | known):
                raise RuntimeError("a pedestrian in the map is neither searching nor walking")
            col = np.where(searching, n_g + dest, dest)
            rows["p_truth"].append(belief[np.arange(ids.size), col])
            rows["p_uncertain"].append(belief[:, n_g:].sum(axis=1))
            rows["searching"].append(searching)
            rows["p_destination"].append(
                belief[np.arange(ids.size), dest] + belief[np.arange(ids.size), n_g + dest]
            )
            rows["age"].append(state.age[ids] * world.config.dt)
        if rows["p_truth"]:
            parts.append(
                BeliefRows(*(np.concatenate(rows[k]) for k in _ARRAYS), n_destinations=n_g)
            )
    return BeliefRows.concat(parts)


def score(rows: BeliefRows) -> Quality:
    """The scores of :class:`Quality` for ``rows``."""
    n_g = rows.n_destinations
    s = float(rows.searching.mean())
    log_uniform = -math.log(2 * n_g)
    log_truth = np.log(np.maximum(rows.p_truth, RULED_OUT))
    share = np.where(rows.searching, s, 1.0 - s) / n_g
    log_share = np.log(np.maximum(share, RULED_OUT))
    y = rows.searching.astype(float)
    reliability = []
    edges = np.linspace(0.0, 1.0, 11)
    which = np.clip(np.digitize(rows.p_uncertain, edges[1:-1]), 0, 9)
    for b in range(10):
        sel = which == b
        if sel.any():
            reliability.append(
                {
                    "low": float(edges[b]),
                    "high": float(edges[b + 1]),
                    "rows": int(sel.sum()),
                    "predicted": float(rows.p_uncertain[sel].mean()),
                    "observed": float(y[sel].mean()),
                }
            )
    by_age = []
    for lo, hi in itertools.pairwise(AGE_BINS):
        sel = (rows.age >= lo) & (rows.age < hi)
        if sel.any():
            by_age.append(
                {
                    "from_s": lo,
                    "to_s": hi,
                    "rows": int(sel.sum()),
                    "p_true_destination": float(rows.p_destination[sel].mean()),
                }
            )
    confident = rows.p_uncertain < 0.1
    return Quality(
        rows=int(rows.p_truth.size),
        share_searching=s,
        gain_over_uniform=float(log_truth.mean() - log_uniform),
        gain_over_share=float(log_truth.mean() - log_share.mean()),
        brier=float(np.mean((rows.p_uncertain - y) ** 2)),
        brier_share=float(np.mean((s - y) ** 2)),
        ruled_out=float(np.mean(rows.p_truth < RULED_OUT)),
        certain_but_searching=float(y[confident].mean()) if confident.any() else math.nan,
        reliability=reliability,
        destination_by_age=by_age,
    )


def belief_quality(
    domain: str | Domain, seeds: int | list[int], **overrides: Any
) -> tuple[Quality, BeliefRows]:
    """Score the belief on keep-course episodes of ``domain`` (a built-in id, a map file or a
    generated map, by name or parsed);
    ``seeds`` is a count (episode seeds 0..N-1) or a list; ``overrides`` are config fields."""
    world = build_world(domain, n_robots=1, **overrides)
    seed_list = list(range(seeds)) if isinstance(seeds, int) else list(seeds)
    rows = collect_rows(world, seed_list)
    return score(rows), rows


def format_quality(q: Quality, title: str) -> str:
    """A plain-text report of ``q``."""
    lines = [
        f"{title}: {q.rows} rows, {100 * q.share_searching:.1f}% searching",
        f"  information gain over the even prior   {q.gain_over_uniform:+.3f} nats/row",
        f"  information gain over the share belief {q.gain_over_share:+.3f} nats/row",
        f"  Brier of P(uncertain) {q.brier:.4f} (the constant share: {q.brier_share:.4f})",
        f"  truth below {RULED_OUT:g}: {100 * q.ruled_out:.3f}% of rows",
        f"  P(uncertain) < 0.1 and searching: {100 * q.certain_but_searching:.1f}%",
        "  reliability of P(uncertain):   bin       rows   predicted  observed",
    ]
    for b in q.reliability:
        lines.append(
            f"  {'':31}{b['low']:.1f}-{b['high']:.1f} {b['rows']:8d}   "
            f"{b['predicted']:.3f}      {b['observed']:.3f}"
        )
    lines.append("  mean P(true destination) by time in the map:")
    for b in q.destination_by_age:
        lines.append(
            f"  {'':31}{b['from_s']:>4.0f}-{b['to_s']:<4.0f}s {b['rows']:8d}   "
            f"{b['p_true_destination']:.3f}"
        )
    return "\n".join(lines)


def plot_quality(results: dict[str, Quality], path: Path) -> None:
    """Reliability diagrams of P(uncertain) and P(true destination) by age, one line per key."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(10, 4.2))
    ax1.plot([0, 1], [0, 1], color="0.6", lw=1, ls="--", label="reliable")
    for name, q in results.items():
        pred = [b["predicted"] for b in q.reliability]
        obs = [b["observed"] for b in q.reliability]
        ax1.plot(pred, obs, marker="o", label=f"{name} ({q.gain_over_uniform:+.2f} nats)")
        mid = [min(b["from_s"], 160.0) + 2.5 for b in q.destination_by_age]
        ax2.plot(
            mid, [b["p_true_destination"] for b in q.destination_by_age], marker="o", label=name
        )
    ax1.set(
        xlabel="P(uncertain), mean of the decile",
        ylabel="share truly searching",
        title="Reliability of P(uncertain)",
        xlim=(0, 1),
        ylim=(0, 1),
    )
    ax2.set(
        xlabel="time in the map [s]",
        ylabel="mean P(true destination)",
        xscale="symlog",
        title="Destination belief over time",
        ylim=(0, 1),
    )
    ax1.legend(fontsize=8)
    ax2.legend(fontsize=8)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m harness.belief_quality",
        description="Score the robot's belief against the hidden truth (robot keeping course).",
    )
    parser.add_argument(
        "--domain",
        nargs="+",
        default=["I", "II", "III"],
        help="built-in domain ids, all, map files or procedural:KIND:SEED (default: I II III)",
    )
    parser.add_argument("--seeds", type=int, default=6, help="episodes per domain (default 6)")
    parser.add_argument("--inflow", type=float, default=0.05, help="[1/s] (default 0.05)")
    parser.add_argument(
        "--duration", type=float, default=1000.0, help="[s] of arrivals per episode (1000)"
    )
    parser.add_argument(
        "--observation-model",
        nargs="+",
        default=["model"],
        choices=["model", "paper"],
        help="one or both (default: model)",
    )
    parser.add_argument(
        "--out", type=Path, default=None, help="folder for quality.json and belief_quality.png"
    )
    cli.add_world_options(parser)  # e.g. a robot that drives and sees only what is in sight
    args = parser.parse_args(argv)
    if args.seeds < 1:
        parser.error(f"--seeds must be at least 1, got {args.seeds}")
    try:
        domains = cli.check_maps(args.domain)
    except cli.ArgumentError as exc:
        parser.error(str(exc))
    results: dict[str, Quality] = {}
    for domain in domains:
        for model in args.observation_model:
            try:
                q, _ = belief_quality(
                    domain,
                    args.seeds,
                    inflow=args.inflow,
                    duration=args.duration,
                    observation_model=model,
                    **cli.world_options(args),
                )
            except ValueError as exc:  # a bad field or map, or no pedestrian in any episode
                parser.exit(2, f"{parser.prog}: error: {domain}, {model}: {exc}\n")
            key = f"{domain} {model}"
            results[key] = q
            print(format_quality(q, key), flush=True)
    if args.out is not None:
        args.out.mkdir(parents=True, exist_ok=True)
        (args.out / "quality.json").write_text(
            json.dumps({k: asdict(v) for k, v in results.items()}, indent=1)
        )
        plot_quality(results, args.out / "belief_quality.png")
        print(f"wrote {args.out / 'quality.json'} and {args.out / 'belief_quality.png'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
