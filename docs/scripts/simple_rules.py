"""Can a simple rule on what the robot sees beat pi-Now? An analysis for docs/RESULTS.md.

Runs pi-Now and variants of it that change one thing, each reading only the robot's view:

- ``wait A``: initiate to the longest-present candidate only once it has been in the map A s;
- ``youngest``: initiate to the most recent entrant instead of the earliest;
- ``abort c``: give up a switch once its target looks certain of its way (P(uncertain) < c),
  so that the robot is free sooner for someone else;

with the paper's pi-UncertaintyDetect and pi-Vt beside them, on held-out validation episodes
(never the benchmark's seeds), and prints each one's saved time against pi-Now's on the same
episodes.

    python docs/scripts/simple_rules.py --domain I --episodes 100
"""

from __future__ import annotations

import argparse

import numpy as np

import baselines
from agents.seeds import validation_seeds
from baselines.agent import Agent
from baselines.simple import NowAgent
from guide_env.build import build_world
from guide_env.robot import RobotMode
from guide_env.view import RobotView
from guide_env.world import Action, GuidanceWorld


class WaitingNow(NowAgent):
    """pi-Now that lets its pick search ``min_age`` seconds before offering guidance."""

    def __init__(self, world: GuidanceWorld, min_age: float) -> None:
        super().__init__(world)
        self.min_age = min_age

    def choose(self, view: RobotView, candidates: np.ndarray) -> int:
        row = super().choose(view, candidates)
        return row if row < 0 or view.pedestrians.time_in_map[row] >= self.min_age else -1


class YoungestFirst(NowAgent):
    """pi-Now's timing, the latest entrant's turn first."""

    def choose(self, view: RobotView, candidates: np.ndarray) -> int:
        if not candidates.any():
            return -1
        return int(np.argmin(np.where(candidates, view.pedestrians.time_in_map, np.inf)))


class AbortingNow(NowAgent):
    """pi-Now that aborts a switch once its target's P(uncertain) drops below ``cut``."""

    def __init__(self, world: GuidanceWorld, cut: float) -> None:
        super().__init__(world)
        self.cut = cut

    def act(self, view: RobotView) -> Action:
        if view.mode == RobotMode.SWITCHING:
            row = np.flatnonzero(view.pedestrians.ids == view.target)
            if row.size and view.pedestrians.p_uncertain[row[0]] < self.cut:
                return Action.abort()
        return super().act(view)


def rules(
    world: GuidanceWorld, waits: list[float], cuts: list[float], vt_samples: list[int]
) -> dict[str, Agent]:
    """The agents compared, by the name printed; pi-Now first."""
    out: dict[str, Agent] = {"now": NowAgent(world)}
    out.update({f"wait {a:g} s": WaitingNow(world, a) for a in waits})
    out["youngest"] = YoungestFirst(world)
    out.update({f"abort below {c:g}": AbortingNow(world, c) for c in cuts})
    out["uncertainty"] = baselines.make("uncertainty", world)
    out.update({f"vt, K = {k}": baselines.make("vt", world, k=k) for k in vt_samples})
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--domain", nargs="+", default=["I", "II", "III"])
    parser.add_argument("--inflow", type=float, default=0.05)
    parser.add_argument("--episodes", type=int, default=100, help="validation episodes")
    parser.add_argument("--wait", type=float, nargs="+", default=[5.0, 20.0], help="[s]")
    parser.add_argument("--abort", type=float, nargs="+", default=[0.02, 0.3])
    parser.add_argument(
        "--vt-samples",
        type=int,
        nargs="+",
        default=[10],
        help="pi-Vt's sampled futures per candidate, K",
    )
    args = parser.parse_args()
    seeds = validation_seeds(args.episodes)
    print("| domain | rule | saved time (s) | minus pi-Now, mean (standard error) | guided |")
    print("|---|---|---|---|---|")
    for domain in args.domain:
        world = build_world(domain, 1, inflow=args.inflow)
        now = None
        for name, agent in rules(world, args.wait, args.abort, args.vt_samples).items():
            runs = [baselines.run_episode(world, [agent], s) for s in seeds]
            saved = np.array([r["saved_time"] for r in runs])
            guided = np.mean([r["guided"] for r in runs])
            if now is None:
                now, versus = saved, ""
            else:
                d = saved - now
                versus = f"{d.mean():+.0f} ({d.std(ddof=1) / np.sqrt(len(d)):.0f})"
            print(
                f"| {domain} | {name} | {saved.mean():.0f} | {versus} | {guided:.1f} |", flush=True
            )


if __name__ == "__main__":
    main()
