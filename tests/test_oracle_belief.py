"""The ``oracle`` diagnostic: the robot's belief is each pedestrian's true destination and
certainty, at every decision, and the planners' futures learn nothing more from observing."""

from __future__ import annotations

import numpy as np

import baselines
from guide_env.build import build_world
from guide_env.crowd.kernels import EXPLORE
from guide_env.world import Action


def test_every_viewed_belief_is_the_truth() -> None:
    world = build_world("II", n_robots=1, inflow=0.1, duration=120.0, observation_model="oracle")
    world.reset(3)
    n_g = world.geometry.n_destinations
    rows = searching = 0
    while not world.done:
        world.decide([Action.keep()])
        peds = world.view(0).pedestrians
        state = world.crowd.state
        for pid, belief in zip(peds.ids, peds.belief, strict=True):
            uncertain = state.mode[pid] == EXPLORE
            truth = state.dest[pid] + (n_g if uncertain else 0)
            np.testing.assert_array_equal(belief, np.eye(2 * n_g)[truth])
            rows += 1
            searching += uncertain
    assert rows > 300 and 0 < searching < rows  # both halves of the belief were exercised


def test_the_futures_of_a_known_truth_keep_it() -> None:
    world = build_world("II", n_robots=1, inflow=0.1, observation_model="oracle")
    world.reset(0)
    for _ in range(40):
        world.decide([Action.keep()])
    view = world.view(0)
    vt = baselines.make("vt", world, seed=0)
    futures = vt.futures(view, np.arange(len(view.pedestrians)))
    prior = view.pedestrians.belief
    assert len(prior) >= 2
    np.testing.assert_array_equal(futures.prior, prior)
    np.testing.assert_array_equal(
        futures.posterior, np.broadcast_to(prior[:, None, None, :], futures.posterior.shape)
    )
    # every sample draws the one hypothesis the belief holds
    truth = np.argmax(prior, axis=1)
    assert np.all(futures.hypothesis == truth[:, None])
