"""A warm start for the slot policy from hindsight: every candidate's remaining unguided search.

A policy gradient learns only from the visitor the robot did guide, and what it was worth shows
only when the service ends, among everything else that happened. Yet in training, and only
there, the simulator knows what each visitor's unguided walk would have taken (its *twin*,
docs/MODEL.md section 2.2), so at every choice every candidate's remaining unguided search is a
label. Before PPO starts, :func:`warm_start` runs pi-Now for a number of training episodes,
records each choice's observation with those labels and the return that followed, and fits the
policy by regression:

- the logit of "initiate to slot k" to the remaining unguided search of slot k's pedestrian,
  in units of ``tau`` seconds (capped at ``CAP``); present slots that cannot be chosen to
  ``LOW``;
- the logit of keeping course to ``threshold / tau``;
- where the robot may be sent to wait, the logit of the waiting point pi-Now's waiting rule went
  to one above keeping course's, the others to ``LOW``;
- the value to the discounted return that followed (pi-Now's, scaled as PPO sees it).

The fitted policy guides whoever it expects to search the longest, once that exceeds
``threshold``. The labels are hidden state, but only the fit reads them: the policy acts on the
observation alone, in training and in evaluation.
"""

from __future__ import annotations

import itertools
from collections.abc import Iterator
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np
import torch as th
from stable_baselines3.common.policies import ActorCriticPolicy
from tqdm.auto import tqdm

from agents.worlds import EpisodeWorlds
from agents.wrappers import has_choice
from baselines import Agent, NowAgent, run_episode
from guide_env.envs.codec import ObservationCodec
from guide_env.view import RobotView
from guide_env.world import MOVE, Action, GuidanceWorld

# [s] longer searches are labelled as this long, so that rare long walks do not rule the fit
CAP = 600.0
LOW = -5.0  # the logit labelled for a present pedestrian who cannot be offered guidance


@dataclass(frozen=True)
class Demonstrations:
    """pi-Now's choices with hindsight labels, one row per choice."""

    obs: np.ndarray  # (N, size) float32 observations
    candidates: np.ndarray  # (N, S) bool: slot k can be offered guidance
    pedestrians: np.ndarray  # (N, S) int64 id of slot k's pedestrian, -1 if empty
    remaining: np.ndarray  # (N, S) float32 [s] slot k's remaining unguided search (0 if empty)
    moves: np.ndarray  # (N,) int64 the waiting point pi-Now went to at the choice, -1 if none
    rewards: np.ndarray  # (N,) float32 the reward that followed the choice (scaled)
    returns: np.ndarray  # (N,) float32 discounted return from this choice on
    episode_seeds: np.ndarray  # (N,) int64 the episode of each row

    def __len__(self) -> int:
        return int(self.obs.shape[0])


class EpisodeSource(Protocol):
    """Where the warm start's episodes come from: the training environments' settings, reward
    scale and seed stream (:class:`agents.training.EnvFactory`)."""

    reward_scale: float

    @property
    def settings(self) -> Any: ...

    def seeds(self) -> Iterator[int]: ...


class _Recorder(Agent):
    """pi-Now, noting every decision it is handed as the learner would be (``ChoicesOnly``):
    those with a choice, or the last one of an episode that had none."""

    def __init__(self, world: GuidanceWorld, codec: ObservationCodec, reward_scale: float) -> None:
        super().__init__(world)
        self.now = NowAgent(world)
        # unlike an agent that acts, it keeps the world: the labels are hindsight (the twins)
        self.world, self.codec, self.scale = world, codec, reward_scale
        # obs, candidates, slots, remaining, the waiting point moved to (-1: none)
        self.rows: list[tuple[Any, ...]] = []
        self.rewards: list[float] = []  # raw, per recorded decision: scaled once complete

    def use(self, world: GuidanceWorld, codec: ObservationCodec) -> GuidanceWorld:
        """Record the next episode in ``world`` (a pool's episodes run in several)."""
        if world is not self.world:
            self.now = NowAgent(world)
            self.world, self.codec = world, codec
        return world

    def reset(self, episode: int = 0) -> None:
        super().reset(episode)
        self.now.reset(episode)
        self.first = len(self.rows)

    def act(self, view: RobotView) -> Action:
        last = view.decision == self.world.n_decisions - 1
        action = self.now.act(view)
        if has_choice(view.action_mask) or (last and len(self.rows) == self.first):
            peds, filled = view.pedestrians, view.slots >= 0
            rows = np.searchsorted(peds.ids, view.slots[filled])  # ids are sorted
            remaining = np.zeros(self.codec.n_slots, dtype=np.float32)
            remaining[filled] = self.world.twin_time[peds.ids[rows]] - peds.time_in_map[rows]
            candidates = view.action_mask[1 : 1 + self.codec.n_slots].copy()
            moved = action.target if action.kind == MOVE else -1
            self.rows.append((self.codec.encode(view), candidates, view.slots, remaining, moved))
            self.rewards.append(0.0)
        return action

    def after_decision(self, world: GuidanceWorld, actions: list, outcomes: list) -> None:
        if len(self.rows) > self.first:  # rewards before the first handed decision are none
            self.rewards[-1] += outcomes[0].step_info(world.config.kappa)[0]


def collect(
    source: EpisodeSource, n_episodes: int, gamma: float, progress: bool = True
) -> Demonstrations:
    """Run pi-Now on ``n_episodes`` training episodes of ``source`` and label every decision
    the learner would be handed, with the reward that followed it (summed until the next one,
    scaled as the learner sees it)."""
    worlds = EpisodeWorlds(source.settings)
    recorder = _Recorder(*worlds(0), source.reward_scale)
    returns, seeds = [], []
    episodes = itertools.islice(source.seeds(), n_episodes)
    for seed in tqdm(
        episodes, total=n_episodes, desc="warm start: pi-Now episodes", disable=not progress
    ):
        world = recorder.use(*worlds(seed))
        start = len(recorder.rows)
        run_episode(world, [recorder], seed, after_decision=recorder.after_decision)
        scaled = [r * recorder.scale for r in recorder.rewards[start:]]
        recorder.rewards[start:] = scaled
        g, discounted = 0.0, []
        for r in reversed(scaled):
            g = r + gamma * g
            discounted.append(g)
        returns.extend(reversed(discounted))
        seeds.extend([seed] * (len(recorder.rows) - start))
    obs, candidates, slots, remaining, moves = list(zip(*recorder.rows, strict=True)) or [()] * 5
    return Demonstrations(
        obs=np.asarray(obs, dtype=np.float32),
        candidates=np.asarray(candidates, dtype=bool),
        pedestrians=np.asarray(slots, dtype=np.int64),
        remaining=np.asarray(remaining, dtype=np.float32),
        moves=np.asarray(moves, dtype=np.int64),
        rewards=np.asarray(recorder.rewards, dtype=np.float32),
        returns=np.asarray(returns, dtype=np.float32),
        episode_seeds=np.asarray(seeds, dtype=np.int64),
    )


def fit(
    policy: ActorCriticPolicy,
    demos: Demonstrations,
    *,
    epochs: int,
    tau: float,
    threshold: float,
    learning_rate: float = 1e-3,
    batch_size: int = 256,
    seed: int = 0,
    progress: bool = True,
) -> list[float]:
    """Fit ``policy`` (a slot policy) to the labels; returns the mean loss of every epoch."""
    if not tau > 0:
        raise ValueError(f"warm start tau must be > 0 s, got {tau!r}")
    net = policy.mlp_extractor
    obs = th.as_tensor(demos.obs)
    present = obs[:, net.n_robot :].reshape(len(demos), net.n_slots, net.slot_size)[:, :, 0] > 0
    labels = np.where(demos.candidates, np.minimum(np.maximum(demos.remaining, 0), CAP) / tau, LOW)
    labels = th.as_tensor(labels, dtype=th.float32)
    keep_label = float(threshold) / tau
    waits = net.latent_dim_pi - net.n_slots - 2
    wait_labels = th.full((len(demos), waits), LOW)
    moved = np.flatnonzero(demos.moves >= 0)
    wait_labels[moved, demos.moves[moved]] = keep_label + 1.0
    returns = th.as_tensor(demos.returns)
    optimiser = th.optim.Adam(policy.parameters(), lr=learning_rate)
    generator = th.Generator().manual_seed(seed)
    history = []
    policy.set_training_mode(True)
    for _ in tqdm(range(epochs), desc="warm start: fitting", disable=not progress):
        total, batches = 0.0, 0
        for idx in th.randperm(len(demos), generator=generator).split(batch_size):
            logits, latent_vf = net(obs[idx])
            slots, p = logits[:, 1 : 1 + net.n_slots], present[idx]
            slot_loss = ((slots - labels[idx]) ** 2 * p).sum() / p.sum().clamp(min=1)
            keep_loss = ((logits[:, 0] - keep_label) ** 2).mean()
            if waits:
                wait = logits[:, 1 + net.n_slots : -1]
                keep_loss = keep_loss + ((wait - wait_labels[idx]) ** 2).mean()
            value_loss = ((policy.value_net(latent_vf).squeeze(-1) - returns[idx]) ** 2).mean()
            loss = slot_loss + keep_loss + value_loss
            optimiser.zero_grad()
            loss.backward()
            optimiser.step()
            total, batches = total + loss.item(), batches + 1
        history.append(total / max(batches, 1))
    policy.set_training_mode(False)
    return history


def warm_start(
    policy: ActorCriticPolicy,
    source: EpisodeSource,
    *,
    episodes: int,
    epochs: int,
    tau: float,
    threshold: float,
    gamma: float,
    seed: int = 0,
    progress: bool = True,
) -> list[float]:
    """:func:`collect` then :func:`fit`; returns the fit's loss per epoch."""
    demos = collect(source, episodes, gamma, progress)
    return fit(
        policy, demos, epochs=epochs, tau=tau, threshold=threshold, seed=seed, progress=progress
    )
