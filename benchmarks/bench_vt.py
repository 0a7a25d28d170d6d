"""pi-Vt decision latency with 10 tracked pedestrians on domain III.

Views come from a real episode (inflow 0.2 so that ten pedestrians are in the map at once); the
robot is available, so every call plans. The first call (compilation) is excluded. The literal
reading of the paper's plan runs on the same views, interleaved, as the reference. The last line
is one JSON object.

    python benchmarks/bench_vt.py [--calls 300] [--agent vt:k=20]
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np

import baselines
from guide_env.build import build_world
from guide_env.robot import RobotMode
from guide_env.world import Action


def views_with(world, n_peds: int, count: int, seed: int) -> list:
    """Views of decisions with at least ``n_peds`` unserved pedestrians, trimmed to exactly
    ``n_peds`` (the longest present) and shown as if the robot were available."""
    world.reset(seed)
    out = []
    while len(out) < count and not world.done:
        world.decide([Action.keep()])
        v = world.view(0)
        p = v.pedestrians
        if len(p) >= n_peds:
            keep = np.sort(np.argsort(-p.time_in_map)[:n_peds])  # rows stay in id order
            out.append(v._replace(pedestrians=p.take(keep), mode=RobotMode.AVAILABLE))
    return out


LITERAL = "vt:value=mean,second_at=one_service,k=10"  # the reference: the literal reading


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--calls", type=int, default=300)
    parser.add_argument("--pedestrians", type=int, default=10)
    parser.add_argument(
        "--k", type=int, default=None, help="samples of the agent measured (default: its own)"
    )
    parser.add_argument("--agent", default="vt", help="the agent measured (vt:key=value too)")
    args = parser.parse_args()
    if args.agent == LITERAL:
        parser.error(f"--agent {LITERAL} is the reference itself")
    world = build_world("III", n_robots=1, inflow=0.2)
    views = views_with(world, args.pedestrians, args.calls, seed=0)
    settings = {} if args.k is None else {"k": args.k}
    agents = {args.agent: baselines.make(args.agent, world, seed=0, **settings)}
    agents[LITERAL] = baselines.make(LITERAL, world, seed=0)  # the reference as it is
    times: dict[str, list[float]] = {name: [] for name in agents}
    for agent in agents.values():
        agent.act(views[0])  # compile or load the kernels
    for i in range(args.calls):  # interleaved, so that both meet the same machine
        v = views[i % len(views)]
        for name, agent in agents.items():
            start = time.perf_counter()
            agent.act(v)
            times[name].append((time.perf_counter() - start) * 1e3)
    (p50, p99), (ref50, ref99) = (np.percentile(times[n], [50, 99]) for n in agents)
    print(
        f"{args.agent} decision with {args.pedestrians} pedestrians, K = {agents[args.agent].k}: "
        f"p50 {p50:.1f} ms, p99 {p99:.1f} ms over {args.calls} calls ({len(views)} views); "
        f"the literal reading {LITERAL}: p50 {ref50:.1f} ms, p99 {ref99:.1f} ms"
    )
    print(
        json.dumps(
            {
                "vt_decision_ms_p50": round(float(p50), 2),
                "vt_decision_ms_p99": round(float(p99), 2),
                "literal_decision_ms_p50": round(float(ref50), 2),
                "literal_decision_ms_p99": round(float(ref99), 2),
                "agent": args.agent,
                "pedestrians": args.pedestrians,
                "k": agents[args.agent].k,
                "literal_k": agents[LITERAL].k,
            }
        )
    )


if __name__ == "__main__":
    main()
