"""The episode's report (docs/MODEL.md section 6): what a world's robots have achieved, final
once the episode is done; :meth:`GuidanceWorld.metrics <guide_env.world.GuidanceWorld.metrics>`
returns it."""

from __future__ import annotations

from typing import Protocol

import numpy as np

from guide_env.actions import deployment_cost
from guide_env.config import Config
from guide_env.crowd.kernels import WAITING
from guide_env.crowd.population import Crowd
from guide_env.perception import Perception
from guide_env.robot import Robot


class ReportedWorld(Protocol):
    """What the report reads of a world."""

    config: Config
    crowd: Crowd
    robots: list[Robot]
    served: np.ndarray  # (P,) bool: guided
    refused: np.ndarray  # (P,) bool: declined an offer
    saved: np.ndarray  # (P,) [s] time each guidance (or declined offer) saved
    twin_time: np.ndarray  # (P,) [s] unguided travel time
    actual_time: np.ndarray  # (P,) [s] travel time as it went
    actual_censored: np.ndarray  # (P,) bool: gave up
    perception: Perception  # what the robot's tracker saw

    @property
    def done(self) -> bool: ...  # every decision of the episode taken


def episode_report(world: ReportedWorld) -> dict[str, float]:
    """The episode's report, for robots together; final once done."""
    cfg = world.config
    entered = world.crowd.state.mode != WAITING
    if world.done:
        entered = np.ones_like(entered)
    guided = world.served & entered
    deployed = sum(r.deployed_steps for r in world.robots) * cfg.dt
    saved = float(world.saved[guided | (world.refused & entered)].sum())
    twin, actual = world.twin_time[entered], world.actual_time[entered]
    return {
        "saved_time": saved,
        "guided": int(guided.sum()),
        "attempted_switches": sum(r.attempted_switches for r in world.robots),
        "failed_switches": sum(r.failed_switches for r in world.robots),
        "refused_offers": sum(r.refused_offers for r in world.robots),
        "undeployed_time": sum(r.undeployed_steps for r in world.robots) * cfg.dt,
        "deployed_time": deployed,
        "net_value": saved + deployment_cost(cfg.kappa, deployed),
        "arrivals": int(entered.sum()),
        "arrived": int((entered & ~world.actual_censored).sum()),
        "censored": int((entered & world.actual_censored).sum()),
        "unguided_mean": float(twin.mean()) if twin.size else 0.0,
        "unguided_std": float(twin.std()) if twin.size else 0.0,
        "actual_mean": float(actual.mean()) if actual.size else 0.0,
        "actual_std": float(actual.std()) if actual.size else 0.0,
        **_approaches(world.robots, cfg.dt),
        "share_in_sight": _share_in_sight(world.perception.state.sight_steps),
    }


def _share_in_sight(steps: np.ndarray) -> float:
    """The share of the visitors' model steps in the map that the robot's sensor saw them
    (1 with the paper's tracker, and with nobody in the map)."""
    total = int(steps[:, 0].sum())
    return float(steps[:, 1].sum() / total) if total else 1.0


def _approaches(robots: list[Robot], dt: float) -> dict[str, float]:
    """The robots' driving: the distance, and the median and 90th percentile of the time from a
    switch's start to reaching its visitor (a lump-sum switch's length; 0 with no approach)."""
    times = [(s.guide_step - s.start_step) * dt for r in robots for s in r.services]
    times = [t for t in times if t >= 0]  # a switch that never reached its visitor has none
    median, p90 = np.quantile(times, [0.5, 0.9]) if times else (0.0, 0.0)
    return {
        "distance_driven": sum(r.driven for r in robots),
        "approach_time_median": float(median),
        "approach_time_p90": float(p90),
    }
