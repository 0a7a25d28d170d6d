"""The value-based initiators: pi-V0 (the paper's Eq. 2) and pi-Vt (Eq. 3, the paper's planner).

Both estimate, for each unserved pedestrian, the travel time a guidance would save, from sampled
futures of the agent's own forward model (``baselines.forward``). pi-V0 decides on the value of
guiding now. pi-Vt also values deciding later: for each deferral on the decision grid, each sampled
future's observations update the belief, and the decision then is taken on that updated belief;
it initiates only if deciding now is best, planning over sequences of at most two services.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Literal, NamedTuple

import numpy as np

from baselines.agent import Agent
from baselines.forward import ForwardModel, Futures
from guide_env.actions import KEEP, deployment_cost
from guide_env.view import RobotView
from guide_env.world import Action, GuidanceWorld

Estimator = Literal["mean", "median", "trimmed"]


def estimate(x: np.ndarray, how: Estimator, axis: int = -1) -> np.ndarray:
    """The expectation over sampled futures: the mean, or a robust stand-in against the rare
    lengthy wandering futures that the paper notes inflate value estimates."""
    if how == "mean":
        return x.mean(axis=axis)
    if how == "median":
        return np.median(x, axis=axis)
    if how == "trimmed":  # drop the top and bottom 10% of samples
        s = np.sort(x, axis=axis)
        n = s.shape[axis]
        cut = n // 10
        return np.take(s, np.arange(cut, n - cut), axis=axis).mean(axis=axis)
    raise ValueError(f"estimator must be 'mean', 'median' or 'trimmed', got {how!r}")


class _ValueAgent(Agent):
    """What pi-V0 and pi-Vt share: candidates, the forward model, the service cost."""

    def __init__(
        self,
        world: GuidanceWorld,
        seed: int = 0,
        robot: int = 0,
        k: int = 10,
        estimator: Estimator = "mean",
        deferral_steps: np.ndarray | None = None,
        observed: int = 1,
    ) -> None:
        """``deferral_steps``: the deferrals valued [model steps] (default: now only);
        ``observed``: how many of them need the belief the robot would hold then."""
        super().__init__(world, seed=seed, robot=robot)
        if k < 1:
            raise ValueError(f"k (samples per candidate) must be at least 1, got {k}")
        estimate(np.zeros(10), estimator)  # refuse a bad estimator name now, not mid-episode
        self.k = k
        self.estimator: Estimator = estimator
        self.service_cost = self.config.offer_cost  # [s] robot time of one offer, expected
        # what that time costs in net value
        self.price = -deployment_cost(self.config.kappa, self.service_cost)
        self.deferral_steps = (
            np.zeros(1, dtype=np.int64) if deferral_steps is None else deferral_steps
        )
        self.observed = observed
        self.reset()

    def reset(self, episode: int = 0) -> None:
        super().reset(episode)
        self.model = ForwardModel(
            self.geometry,
            self.config,
            self.deferral_steps,
            seed=self.stream_key(),
            observed=self.observed,
        )

    def candidates(self, view: RobotView) -> np.ndarray:
        """Rows of the view this robot may initiate to now (none while it is busy)."""
        return np.flatnonzero(view.candidates)

    def pays(self, saving: float, price: float) -> bool:
        """Whether an expected ``saving`` [s] is worth a service now: above its price and 0."""
        return saving > price and saving > 0

    def prices(self, f: Futures) -> np.ndarray:
        """(C, D) what a switch to each candidate at each deferral costs in net value: kappa
        times the robot's expected time (a driving robot's from its predicted drives)."""
        shape = (f.robot_time.shape[0], f.robot_time.shape[2])
        if not self.config.drives:
            return np.full(shape, self.price)
        return -deployment_cost(self.config.kappa, f.robot_time.mean(axis=1))

    def saving_now(self, f: Futures) -> np.ndarray:
        """(C,) each candidate's expected saving if guided now."""
        return estimate(f.unguided - f.guided[:, :, 0], self.estimator)

    def futures(
        self,
        view: RobotView,
        rows: np.ndarray,
        observe: Callable[[Futures], np.ndarray] | None = None,
    ) -> Futures:
        """The sampled futures of the view's ``rows``; ``observe``: see ``ForwardModel.sample``."""
        p = view.pedestrians
        return self.model.sample(
            p.position[rows],
            p.velocity[rows],
            p.time_in_map[rows],
            p.belief[rows],
            p.heading[rows],
            self.k,
            observe=observe,
            robot=None if view.position is None else np.r_[view.position, view.heading],
        )


class V0Agent(_ValueAgent):
    """pi-V0: guide the candidate with the largest expected saving now, if it beats the robot's
    cost (kappa times the robot time an offer is expected to take: ``Config.offer_cost``, or
    for a driving robot its predicted drive)."""

    name = "v0"

    def act(self, view: RobotView) -> Action:
        rows = self.candidates(view)
        if rows.size == 0:
            return self.idle(view)
        f = self.futures(view, rows)
        gain = self.saving_now(f)
        best = int(np.argmax(gain))
        if self.pays(gain[best], self.prices(f)[best, 0]):
            return Action.initiate(int(view.pedestrians.ids[rows[best]]))
        return self.idle(view)


Valuation = Literal["mean", "realized"]
MARGIN = 1.0  # [standard errors] the default margin of a deferral's gain (value "realized")
SecondAt = Literal["one_service", "after_first"]


class VtAgent(_ValueAgent):
    """pi-Vt: the value of deciding at each deferral d with what will be known then, planned
    over two services; initiates only when deciding now is best. Receding horizon: the plan is
    remade at every decision.

    ``value`` says how deciding at d is valued from the K sampled futures:

    - ``"mean"``, the literal reading: ``V(d) = mean_k max(0, D(d | o^k))``, where ``D(d | o^k)``
      is the saving of all samples re-weighted by the belief that future k's observations give.
      Its maximum inside the mean turns the estimate's noise into value: with nothing to learn,
      ``V(d)`` still exceeds ``V(0) = max(0, mean_k D_k(0))``, so waiting wins by construction.
    - ``"realized"``: the decision at d is taken on an estimate from the *other* samples still in
      the map, re-weighted by future k's observations, and paid what future k itself would save.
      Deciding now is valued the same way, so deciding later is compared like for like, and a
      deferral that learns nothing is worth no more than deciding now on average (its noise
      is what ``margin`` discounts).

    ``margin``: with ``"realized"``, a deferral is credited its value less ``margin`` standard
    errors (default :data:`MARGIN`) of its gain over deciding now, paired over the samples: the
    best of many noisy deferrals otherwise beats deciding now by luck alone (the winner's curse).

    The defaults (``realized``, ``after_first``, a margin of 1, K = 20 samples) were chosen on
    held-out validation episodes (docs/RESULTS.md); ``value="mean", second_at="one_service",
    k=10`` is the literal reading as first released.

    ``second_at`` says when the planned second service starts: ``"one_service"`` after now
    whatever the first's deferral (waiting costs the plan nothing), or ``"after_first"``: one
    service after the deferred first, so that deferring by d delays the second by d.
    """

    name = "vt"

    def __init__(
        self,
        world: GuidanceWorld,
        seed: int = 0,
        robot: int = 0,
        k: int = 20,
        estimator: Estimator = "mean",
        max_deferral: float = 20.0,
        horizon: int = 2,
        value: Valuation = "realized",
        second_at: SecondAt = "after_first",
        margin: float | None = None,
    ) -> None:
        """``max_deferral`` [s]: the deferral grid is every decision before it; ``horizon``:
        services planned (1: the first only; 2: also the best second)."""
        if horizon not in (1, 2):
            raise ValueError(f"horizon must be 1 or 2 services, got {horizon}")
        if max_deferral <= 0:
            raise ValueError(f"max_deferral must be > 0 s, got {max_deferral}")
        if value not in ("mean", "realized"):
            raise ValueError(f"value must be 'mean' or 'realized', got {value!r}")
        if margin is not None and value != "realized":
            raise ValueError(f"a margin is for value 'realized' only, got value {value!r}")
        if margin is not None and not margin >= 0:
            raise ValueError(f"margin must be >= 0 standard errors, got {margin!r}")
        if value == "realized" and k < 2:
            raise ValueError(
                f"value 'realized' decides on the other samples: k must be >= 2, got {k}"
            )
        if second_at not in ("one_service", "after_first"):
            raise ValueError(f"second_at must be 'one_service' or 'after_first', got {second_at!r}")
        cfg = world.config
        period = cfg.steps_per_decision
        grid = np.arange(0, round(max_deferral / cfg.dt), period, dtype=np.int64)
        service = -(-cfg.service_steps // period) * period  # first decision after one service
        second = grid + service if second_at == "after_first" else np.array([service])
        self.horizon = horizon
        self.max_deferral = max_deferral
        self.value = value
        self.second_at = second_at
        self.margin = (MARGIN if value == "realized" else 0.0) if margin is None else float(margin)
        # A second service is valued on today's belief: only the grid needs future beliefs.
        super().__init__(
            world,
            seed=seed,
            robot=robot,
            k=k,
            estimator=estimator,
            deferral_steps=np.r_[grid, second],
            observed=len(grid),
        )

    def values(self, f: Futures) -> tuple[np.ndarray, np.ndarray]:
        """``V[c, d]`` of the first service at each deferral of the grid and each candidate's
        value as the second service, ``(C, 1)`` one service after now or ``(C, D)`` one service
        after each deferral (``second_at``); under ``"realized"`` both net of the robot's cost."""
        gain = f.unguided[:, :, None] - f.guided  # (C, K, D) saving of sample k at deferral d
        n = self.observed
        if self.value == "mean":  # as first published: the robot's cost only where it initiates
            return _mean_value(f, gain[:, :, :n], self.estimator), self._second(gain, 0.0)
        cost = self.prices(f)[:, None, :]  # (C, 1, D)
        paid = np.zeros(gain[:, :, :n].shape)
        paid[:, :, :1] = self._paid_now(f, gain, cost)
        seen = np.ones(len(gain), dtype=bool) if f.observed is None else f.observed
        later = (f.hypothesis[seen], f.prior[seen], f.posterior[seen][:, :, 1:])
        paid[seen, :, 1:] = _realized_payoffs(
            *later, f.gone[seen, :, 1:n], gain[seen, :, 1:n], cost[seen, :, 1:n]
        )
        v = estimate(paid, self.estimator, axis=1)
        if self.margin:
            gained = paid - paid[:, :, :1]  # (C, K, D) paired gain over deciding now
            v -= self.margin * gained.std(axis=1, ddof=1) / np.sqrt(self.k)
        v[~seen, 1:] = -np.inf  # never observed: deciding later cannot be the best plan
        return v, self._second(gain, cost)

    def _second(self, gain: np.ndarray, cost: np.ndarray | float) -> np.ndarray:
        """(C, D2) each candidate's value as the second service (``cost``: (C, 1, D) or 0)."""
        if not np.isscalar(cost):
            cost = cost[:, 0, self.observed :]
        second = np.maximum(
            0.0, estimate(gain[:, :, self.observed :], self.estimator, axis=1) - cost
        )
        return second if self.horizon == 2 else np.zeros_like(second)

    def _paid_now(self, f: Futures, gain: np.ndarray, cost: np.ndarray) -> np.ndarray:
        """(C, K, 1): what deciding now pays in each future (today's belief: no posterior);
        ``cost`` (C, 1, D)."""
        today = np.broadcast_to(f.prior[:, None, None, :], (*gain.shape[:2], 1, f.prior.shape[1]))
        return _realized_payoffs(
            f.hypothesis, f.prior, today, f.gone[:, :, :1], gain[:, :, :1], cost[:, :, :1]
        )

    def _worth_observing(self, f: Futures) -> np.ndarray:
        """(C,) whose deferrals could make the best plan: the candidates whose bound on
        deciding later (every future that gains paid, none that loses) beats the best plan that
        decides now. The others' posteriors need not be simulated; the plan is the same."""
        gain = f.unguided[:, :, None] - f.guided
        n = self.observed
        if n == 1:  # nothing but now on the grid
            return np.zeros(len(gain), dtype=bool)
        cost = self.prices(f)[:, None, :]
        second = self._second(gain, cost)
        now = estimate(self._paid_now(f, gain, cost), self.estimator, axis=1)
        best_now = np.max(self._plans(now, second[:, :1]))
        bound = estimate(np.maximum(0.0, gain[:, :, 1:n] - cost[:, :, 1:n]), self.estimator, axis=1)
        later = np.max(bound + best_other(second)[:, -bound.shape[1] :], axis=1)
        return later >= best_now - 1e-9  # sums of the same terms in another order may differ

    def plan(self, view: RobotView) -> Plan | None:
        """The best plan of this decision (None without candidates): candidate c first at
        deferral d, then the best other one a service later. With no plan worth anything, the
        plan is pi-V0's: the largest expected saving now."""
        rows = self.candidates(view)
        if rows.size == 0:
            return None
        worth = self._worth_observing if self.value == "realized" else None
        f = self.futures(view, rows, observe=worth)
        v, second = self.values(f)
        plan = self._plans(v, second)
        c, d = np.unravel_index(int(np.argmax(plan)), plan.shape)
        now = self.saving_now(f)
        if plan[c, d] <= 0:
            c, d = int(np.argmax(now)), 0
        pid = int(view.pedestrians.ids[rows[c]])
        price = float(self.prices(f)[c, 0])
        return Plan(pid, int(d), float(plan[c, d]), float(now[c]), price)

    def _plans(self, v: np.ndarray, second: np.ndarray) -> np.ndarray:
        """(C, D) the value of serving c first at deferral d, then the best other."""
        plan = v + best_other(second)
        if self.second_at == "after_first":  # a second service follows a first that pays
            plan = np.where(v > 0, plan, 0.0)
        return plan

    def act(self, view: RobotView) -> Action:
        action = self.act_on(self.plan(view))
        return self.idle(view) if action.kind == KEEP else action

    def act_on(self, best: Plan | None) -> Action:
        """Initiate if the best plan serves its first now, and that pays."""
        if best is None or best.deferral > 0:
            return Action.keep()
        if self.pays(best.saving_now, best.price_now):
            return Action.initiate(best.target)
        return Action.keep()


class Plan(NamedTuple):
    """pi-Vt's best plan at one decision."""

    target: int  # the pedestrian id served first
    deferral: int  # index on the deferral grid (0: now)
    value: float  # [s] the plan's value: the first service at that deferral, then the second
    saving_now: float  # [s] the target's expected saving if guided now
    price_now: float = 0.0  # [s] what a service to the target now costs in net value


def best_other(second: np.ndarray) -> np.ndarray:
    """``(C, D)``: for each first candidate c, the best second service among the others
    (``second`` is ``(C, D)``, or ``(C, 1)`` when the second's start does not depend on d)."""
    if second.shape[0] < 2:
        return np.zeros_like(second)
    top = np.sort(second, axis=0)
    first, runner_up = top[-1], top[-2]
    return np.where(second == first[None, :], runner_up[None, :], first[None, :])


def _mean_value(f: Futures, gain: np.ndarray, how: Estimator) -> np.ndarray:
    """The literal ``V(d) = mean_k max(0, D(d | o^k))`` on the deferral grid, gain (C, K, D)."""
    c_n, _, d_n = gain.shape
    v = np.zeros((c_n, d_n))
    for c in range(c_n):
        h = f.hypothesis[c]
        # Importance weights of the samples under each sample's updated belief.
        w = f.posterior[c][:, :, h] / np.maximum(f.prior[c, h], 1e-300)  # (K, D, K)
        w /= np.maximum(w.sum(axis=-1, keepdims=True), 1e-300)
        decided = np.einsum("kdi,id->kd", w, gain[c])  # (K, D): D(d | o^k)
        decided[f.gone[c, :, :d_n]] = 0.0  # that future left before the decision
        v[c] = estimate(np.maximum(0.0, decided), how, axis=0)
    v[:, 0] = np.maximum(0.0, estimate(gain[:, :, 0], how))
    return v


def _realized_payoffs(
    h: np.ndarray,
    prior: np.ndarray,
    posterior: np.ndarray,
    gone: np.ndarray,
    gain: np.ndarray,
    cost: float,
) -> np.ndarray:
    """(C, K, D): what deciding at each of D deferrals pays in future k,
    ``[future k present and D_-k(d | o^k) > cost] (gain_k(d) - cost)`` for gain (C, K, D): the
    decision from the other samples still in the map, re-weighted by future k's observations
    (its ``posterior`` (C, K, D, 2G) over the ``prior`` its hypothesis ``h`` (C, K) was drawn
    from), the payoff future k's own. ``V(d)`` is their mean over k."""
    k_n = gain.shape[1]
    # w[c, k, d, i]: sample i's weight under future k's belief at deferral d
    at_h = np.take_along_axis(posterior, h[:, None, None, :], axis=3)
    prior_h = np.take_along_axis(prior, h, axis=1)  # (C, K)
    w = at_h / np.maximum(prior_h, 1e-300)[:, None, None, :]
    present = ~gone  # (C, K, D)
    w *= present.transpose(0, 2, 1)[:, None, :, :]  # only the samples still in the map
    w[:, np.arange(k_n), :, np.arange(k_n)] = 0.0  # never future k itself
    total = w.sum(axis=-1)
    decided = np.einsum("ckdi,cid->ckd", w, gain) / np.maximum(total, 1e-300)
    act = present & (total > 0) & (decided > cost)
    return np.where(act, gain - cost, 0.0)
