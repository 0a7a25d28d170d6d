"""How much could choosing whom to guide be worth? An analysis for docs/RESULTS.md.

Runs pi-Now beside an *oracle* that reads the hidden state no agent may read: each pedestrian's
unguided travel time. Whenever the robot is available, the oracle initiates to the unserved
pedestrian with the longest remaining unguided search, if that exceeds ``--min-remaining``
seconds. It bounds what selection alone (same timing rule, better choice) can add with perfect
knowledge. Not an agent of the benchmark: it holds the world.

    python docs/scripts/headroom.py --domain II --seeds 30
"""

from __future__ import annotations

import argparse

import numpy as np

import baselines
from baselines.agent import Agent
from guide_env.build import build_world
from guide_env.robot import RobotMode
from guide_env.view import RobotView
from guide_env.world import Action, GuidanceWorld


class RemainingTimeOracle(Agent):
    def __init__(self, world: GuidanceWorld, min_remaining: float) -> None:
        super().__init__(world)
        self.world = world  # the hidden state: analysis only
        self.min_remaining = min_remaining

    def act(self, view: RobotView) -> Action:
        if view.mode != RobotMode.AVAILABLE:
            return Action.keep()
        peds = view.pedestrians
        remaining = self.world.twin_time[peds.ids] - peds.time_in_map
        ok = view.candidates & (remaining > self.min_remaining)
        if not ok.any():
            return Action.keep()
        return Action.initiate(int(peds.ids[np.argmax(np.where(ok, remaining, -np.inf))]))


class NowNotingRemaining(Agent):
    """pi-Now, noting its candidates' remaining unguided search whenever the robot is free:
    what a good pick could gain or lose."""

    def __init__(self, world: GuidanceWorld) -> None:
        super().__init__(world)
        self.world = world  # the hidden state: analysis only
        self.now = baselines.make("now", world)
        self.remaining: list[float] = []

    def reset(self, episode: int = 0) -> None:
        super().reset(episode)
        self.now.reset(episode)

    def act(self, view: RobotView) -> Action:
        if view.mode == RobotMode.AVAILABLE:
            peds = view.pedestrians
            free = view.candidates
            self.remaining.extend(self.world.twin_time[peds.ids[free]] - peds.time_in_map[free])
        return self.now.act(view)


def _saved(world: GuidanceWorld, agent: Agent, seeds: int) -> np.ndarray:
    return np.array([baselines.run_episode(world, [agent], s)["saved_time"] for s in range(seeds)])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--domain", nargs="+", default=["I", "II", "III"])
    parser.add_argument("--inflow", type=float, default=0.05)
    parser.add_argument("--seeds", type=int, default=30)
    parser.add_argument("--min-remaining", type=float, nargs="+", default=[0.0, 45.0])
    args = parser.parse_args()
    print("| domain | policy | saved time (s) | minus pi-Now, mean (standard error) |")
    print("|---|---|---|---|")
    for domain in args.domain:
        world = build_world(domain, 1, inflow=args.inflow)
        noting = NowNotingRemaining(world)
        now = _saved(world, noting, args.seeds)
        print(
            f"| {domain} | now | {now.mean():.0f} | (candidates' mean remaining search "
            f"{np.mean(noting.remaining):.0f} s) |"
        )
        for m in args.min_remaining:
            x = _saved(world, RemainingTimeOracle(world, m), args.seeds)
            d = x - now
            se = d.std(ddof=1) / np.sqrt(len(d))
            print(
                f"| {domain} | oracle, remaining > {m:g} s | {x.mean():.0f} | {d.mean():+.0f} "
                f"({se:.0f}) |",
                flush=True,
            )


if __name__ == "__main__":
    main()
