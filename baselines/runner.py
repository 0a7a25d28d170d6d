"""Running agents: whole episodes on a world, one agent per robot."""

from __future__ import annotations

from collections.abc import Callable

from baselines.agent import Agent
from guide_env.world import Action, GuidanceWorld, Outcome

AfterDecision = Callable[[GuidanceWorld, list[Action], list[Outcome]], None]


def run_episode(
    world: GuidanceWorld,
    agents: list[Agent],
    seed: int,
    after_decision: AfterDecision | None = None,
) -> dict[str, float]:
    """The episode loop: one episode with one agent per robot (agent ``i`` drives robot ``i``),
    calling ``after_decision(world, actions, outcomes)`` after every decision (to record what
    happened); returns the world's report
    (docs/MODEL.md section 6) plus ``invalid_actions``, the number of actions the world ignored."""
    if len(agents) != world.n_robots:
        raise ValueError(f"the world has {world.n_robots} robots, got {len(agents)} agents")
    for i, agent in enumerate(agents):
        if agent.robot != i:
            raise ValueError(f"agent {i} ({agent!r}) was built for robot {agent.robot}")
    world.reset(seed)
    for agent in agents:
        agent.reset(episode=seed)
    invalid = 0
    watchers = [after_decision] if after_decision is not None else []
    world.watchers += watchers  # the world calls it after each decision, as for any recorder
    try:
        while not world.done:
            actions = [agent.act(world.view(i)) for i, agent in enumerate(agents)]
            invalid += sum(out.invalid for out in world.decide(actions))
    finally:
        for watcher in watchers:
            world.watchers.remove(watcher)
    return {**world.metrics(), "invalid_actions": invalid}
