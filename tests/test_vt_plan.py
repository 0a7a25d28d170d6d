"""pi-Vt's plan: what each of its settings removes, and the pruning that leaves plans unchanged."""

from __future__ import annotations

import numpy as np
import pytest
from test_baselines_value import HALL_AND_WING, LOST, LOST_FAR, NEAR_GOALS, G, _view

import baselines
from baselines.forward import Futures
from guide_env.build import build_world
from guide_env.maps import map_from_dict
from guide_env.world import Action


@pytest.fixture(scope="module")
def world():
    return build_world(map_from_dict(HALL_AND_WING, "hall_and_wing"), n_robots=1)


def _uninformative_futures(rng, vt, gain: np.ndarray) -> Futures:
    """Futures of one candidate with savings ``gain`` (K,) at every deferral, whose simulated
    observations are noise: each future's belief at each deferral is a random draw, whatever
    the future holds."""
    k, n_d, n = gain.shape[0], len(vt.deferral_steps), vt.observed
    prior = np.full((1, 2 * G), 1 / (2 * G))
    posterior = rng.dirichlet(np.ones(2 * G), size=(1, k, n))
    posterior[:, :, 0] = prior  # deciding now: today's belief
    return Futures(
        hypothesis=rng.integers(0, 2 * G, size=(1, k)),
        unguided=np.full((1, k), 100.0),
        guided=np.repeat(100.0 - gain[None, :, None], n_d, axis=2),
        posterior=posterior,
        prior=prior,
        gone=np.zeros((1, k, n_d), dtype=bool),
        robot_time=np.full((1, k, n_d), 20.0),
    )


@pytest.mark.parametrize(
    ("settings", "least", "most"),
    [
        ({"value": "mean"}, 0.9, 1.0),  # the literal value: noise is value, it always waits
        ({"value": "realized", "margin": 0.0}, 0.3, 0.7),  # like for like: no max in the mean
        ({"value": "realized", "margin": 2.0}, 0.0, 0.2),  # and no luckiest deferral either
    ],
)
def test_vt_noise_that_tells_nothing_is_no_reason_to_wait(world, settings, least, most):
    """Futures whose observations say nothing about them, savings equal at every deferral and
    worth a guidance now: waiting can only lose. The share of such decisions on which pi-Vt
    still prefers to wait, for 200 random draws (kappa 0)."""
    rng = np.random.default_rng(7)
    vt = baselines.make("vt", world, seed=0, k=10, **settings)
    waits = draws = 0
    while draws < 200:
        gain = rng.normal(rng.uniform(-10.0, 10.0), 20.0, size=vt.k)
        if gain.mean() <= 0:
            continue
        v, _ = vt.values(_uninformative_futures(rng, vt, gain))
        waits += int(np.argmax(v[0]) > 0)
        draws += 1
    assert least <= waits / draws <= most, waits / draws


def _flat_futures(c: int) -> Futures:
    """Futures of ``c`` candidates worth 30 s each now (for plans whose values are given)."""
    return Futures(
        hypothesis=np.zeros((c, 1), dtype=int),
        unguided=np.full((c, 1), 100.0),
        guided=np.full((c, 1, 1), 70.0),
        posterior=np.zeros((c, 1, 1, 2 * G)),
        prior=np.tile(LOST, (c, 1)),
        gone=np.zeros((c, 1, 1), dtype=bool),
        robot_time=np.full((c, 1, 1), 20.0),
    )


def test_vt_deferring_the_first_service_delays_the_second(world):
    """A is worth 30 s now and 31 s after a little waiting; B, worth 25 s, can be guided one
    service from now but leaves right after. Planning the second service one service after now
    whatever the deferral, waiting costs nothing and pi-Vt waits; planning it after the
    deferred first, waiting loses B and pi-Vt guides now."""
    view = _view([LOST_FAR, LOST_FAR])
    actions = {}
    for second_at in ("one_service", "after_first"):
        vt = baselines.make("vt", world, seed=0, second_at=second_at)
        n = vt.observed
        v = np.array([[30.0] + [31.0] * (n - 1), [25.0] * n])
        if second_at == "one_service":
            second = np.array([[30.0], [25.0]])
        else:
            second = np.array([[30.0] * n, [25.0] + [0.0] * (n - 1)])
        vt.values = lambda f, v=v, second=second: (v, second)
        vt.futures = lambda view, rows, **_: _flat_futures(2)
        actions[second_at] = vt.act(view).kind
    assert actions == {"one_service": "keep", "after_first": "initiate"}


def test_vt_values_the_second_service_after_each_deferral(world):
    vt = baselines.make("vt", world, seed=0, second_at="after_first")
    n = vt.observed
    service = vt.deferral_steps[n]
    np.testing.assert_array_equal(vt.deferral_steps[n:], vt.deferral_steps[:n] + service)
    f = vt.futures(_view([LOST_FAR, NEAR_GOALS]), np.array([0, 1]))
    _, second = vt.values(f)
    gain = (f.unguided[:, :, None] - f.guided)[:, :, n:]
    np.testing.assert_allclose(second, np.maximum(0.0, gain.mean(axis=1)))
    assert second.shape == (2, n)


def test_observing_only_the_candidates_that_could_matter_keeps_the_plan():
    """pi-Vt simulates the observations of the candidates whose deferrals could still make the
    best plan; every plan is the one it makes observing them all, and each observed
    candidate's posteriors are those it would have had anyway."""
    world = build_world("II", n_robots=1, inflow=0.1)
    world.reset(3)
    pruned, full = (baselines.make("vt", world, seed=0) for _ in range(2))
    full._worth_observing = lambda f: np.ones(len(f.prior), dtype=bool)
    skipped = plans = 0
    while not world.done and plans < 60:
        world.decide([Action.keep()])
        view = world.view(0)
        rows = pruned.candidates(view)
        if len(rows) < 2:
            continue
        a, b = pruned.plan(view), full.plan(view)
        assert (a.target, a.deferral) == (b.target, b.deferral)
        np.testing.assert_allclose(a.value, b.value)
        plans += 1
        f = pruned.futures(view, rows, observe=pruned._worth_observing)
        g = full.futures(view, rows)
        seen = np.ones(len(rows), dtype=bool) if f.observed is None else f.observed
        np.testing.assert_array_equal(f.posterior[seen], g.posterior[seen])
        assert np.all(np.isnan(f.posterior[~seen]))
        skipped += int((~seen).sum())
    assert plans == 60 and skipped > 0  # some were skipped, and nothing changed
