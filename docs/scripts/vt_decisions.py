"""Where pi-Vt and pi-V0 part ways, and why: an analysis for docs/RESULTS.md.

Runs pi-Vt (any ``vt:key=value`` variant) on held-out validation episodes and, at every decision
where the robot is free to initiate, asks pi-V0 too. Both draw the same sampled futures (one
seed, asked at the same decisions), so they value guiding now alike and differ only in what
pi-Vt adds: the value of deciding later and the second service. Each decision is counted as:

- ``agree``: both initiate to the same pedestrian, or both keep course;
- ``defers the same``: pi-V0 initiates, pi-Vt's best plan serves that pedestrian first, later;
- ``defers another``: pi-V0 initiates, pi-Vt's best plan serves someone else first, later;
- ``declines``: pi-V0 initiates, pi-Vt's best plan is now but finds it not worth it;
- ``reorders``: pi-Vt initiates now to someone other than pi-V0's choice;
- ``initiates where pi-V0 keeps``: pi-Vt serves now someone pi-V0 finds not worth it alone.

    python docs/scripts/vt_decisions.py --domain I --inflow 0.05 --seeds 20 vt vt:margin=0
"""

from __future__ import annotations

import argparse
from collections import Counter

import baselines
from baselines.value import Plan
from guide_env.build import build_world
from guide_env.robot import RobotMode
from guide_env.world import INITIATE
from harness.sweep import VALIDATION_SEED

KINDS = (
    "agree",
    "defers the same",
    "defers another",
    "declines",
    "reorders",
    "initiates where pi-V0 keeps",
)


def classify(v0_target: int | None, vt_target: int | None, plan: Plan | None) -> str:
    """One decision's kind from pi-V0's target (None: keep), pi-Vt's (None: keep) and pi-Vt's
    best plan (None: no candidate)."""
    if v0_target == vt_target:
        return "agree"
    if v0_target is None:
        return "initiates where pi-V0 keeps"
    if vt_target is not None:
        return "reorders"
    if plan is None or plan.deferral == 0:
        return "declines"
    return "defers the same" if plan.target == v0_target else "defers another"


def decisions(name: str, domain: str, inflow: float, seeds: int) -> Counter[str]:
    """The kinds of pi-Vt's decisions against pi-V0's on ``seeds`` validation episodes."""
    world = build_world(domain, n_robots=1, inflow=inflow)
    vt = baselines.make(name, world, seed=0)
    v0 = baselines.make("v0", world, seed=0, k=vt.k)
    out: Counter[str] = Counter()
    for s in range(VALIDATION_SEED, VALIDATION_SEED + seeds):
        world.reset(s)
        vt.reset(s)
        v0.reset(s)
        while not world.done:
            view = world.view(0)
            if view.mode == RobotMode.AVAILABLE and len(view.pedestrians):
                plan = vt.plan(view)
                a, b = v0.act(view), vt.act_on(plan)
                out[
                    classify(
                        a.target if a.kind == INITIATE else None,
                        b.target if b.kind == INITIATE else None,
                        plan,
                    )
                ] += 1
                world.decide([b])
            else:
                world.decide([vt.act(view)])
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("policies", nargs="+", help="vt variants (vt, vt:margin=0, ...)")
    parser.add_argument("--domain", default="I")
    parser.add_argument("--inflow", type=float, default=0.05)
    parser.add_argument("--seeds", type=int, default=20)
    args = parser.parse_args()
    print(f"| policy | decisions | {' | '.join(KINDS)} |")
    print("|---|---|" + "---|" * len(KINDS))
    for name in args.policies:
        counts = decisions(name, args.domain, args.inflow, args.seeds)
        total = sum(counts.values())
        shares = " | ".join(f"{100 * counts[k] / max(total, 1):.1f}%" for k in KINDS)
        print(f"| `{name}` | {total} | {shares} |")


if __name__ == "__main__":
    main()
