"""The Gymnasium environment: one robot deciding whom to offer guidance to, and when."""

from __future__ import annotations

import os
from typing import Any, ClassVar

import gymnasium as gym
import numpy as np

from guide_env.actions import deployment_cost
from guide_env.build import build_world
from guide_env.config import Config, ConfigError
from guide_env.domain import Domain
from guide_env.envs.codec import ObservationCodec
from guide_env.envs.rendering import Screens
from guide_env.envs.reset_options import episode_seed
from guide_env.maps.model import MapSpec
from guide_env.view import RobotView
from guide_env.world import DEFAULT_SLOTS, Outcome


class GuidanceInitiationEnv(gym.Env):
    """
    ## Description

    A service robot with a background task (cleaning, say) shares a public building with
    visitors who search for their destinations by looking around and walking towards open views
    (an isovist-driven exploration model after Turner & Penn). Every 1.5 s the robot may offer
    wayfinding guidance to one visitor. Offering costs the robot 20 s of preparing and
    approaching, during which the visitor walks on; then the visitor stands 20 s being told the
    way, while the robot is back at its own task, and walks the shortest path after that (the
    paper's accounting; `robot_occupancy="switch_and_guide"`, the `-v0` ids, keeps the robot
    beside the visitor for those 20 s too). Guiding someone about to find their goal wastes both
    their time; waiting to observe a visitor first tells the robot more but leaves less time to
    save. The robot sees only noisy tracks of the visitors and its belief over each one's
    destination and certainty, never their true goals.

    ## Action Space

    `Discrete(n_slots + W + 2)`, W the waiting points (0 unless `waiting="points"`):

    | action | meaning |
    |---|---|
    | `0` | keep course (the robot goes on with its own task or its service under way) |
    | `1 .. n_slots` | initiate guidance to the pedestrian in slot `action - 1` |
    | `n_slots + 1 .. n_slots + W` | drive to waiting point `action - n_slots - 1` (0: home) |
    | `n_slots + W + 1` | abort the switch under way |

    An action that is not possible now (robot busy, empty slot, pedestrian already served,
    declined an offer or gone, nothing to abort) is ignored, reported as
    `info["invalid_action"]`; `action_masks()` lists the valid ones (bool, for MaskablePPO)
    and `info["action_mask"]` holds the same as `np.int8`, ready for
    `action_space.sample(mask=...)`.

    ## Observation Space

    `Box(-1, 1, (5 + n_slots * (9 + 2G),), float32)`, G the number of destinations (6 in every
    built-in domain: 509 values with the default 24 slots). First the robot
    (`guide_env.envs.codec.ROBOT_FEATURES`):

    | offset | feature | values |
    |---|---|---|
    | 0 | `available`: the robot is doing its own task | 0 or 1 |
    | 1 | `switching`: preparing and approaching a target | 0 or 1 |
    | 2 | `guiding`: explaining the route to its target (only with `"switch_and_guide"`) | 0 or 1 |
    | 3 | `remaining`: share of the current switch or guidance left (0 if available) | [0, 1] |
    | 4 | `time`: share of the episode's decisions taken | [0, 1] |

    With `robot_motion="drive"` two more (`BODY_FEATURES`) follow: `robot_x`, `robot_y`, the
    robot's position scaled like a pedestrian's, and `remaining` is the share of the drive's
    limit (`approach_limit`) left. Then slot `k` (`k = 0 .. n_slots - 1`) at `R + k * (9 + 2G)`,
    `R` the robot's 5 or 7 features (`SLOT_FEATURES`, then the belief):

    | offset in the slot | feature | values |
    |---|---|---|
    | 0 | `present`: a pedestrian holds the slot | 0 or 1 |
    | 1, 2 | `x`, `y`: tracked position, scaled to the map's bounding box | [0, 1] |
    | 3, 4 | `vx`, `vy`: velocity estimate / 3 m/s, clipped | [-1, 1] |
    | 5 | `time_in_map`: time since entry / 1200 s (`max_travel_time`), clipped | [0, 1] |
    | 6 | `served`: already guided | 0 or 1 |
    | 7 | `attempted`: some robot has switched towards them | 0 or 1 |
    | 8 | `is_target`: this robot's current target | 0 or 1 |
    | 9 + g | belief P(destination g, certain), g = 0 .. G - 1 | [0, 1] |
    | 9 + G + g | belief P(destination g, uncertain) | [0, 1] |

    The belief row sums to 1; under the default `observation_model="model"` it scores every
    tracked step with the pedestrian model's own likelihood, under `"paper"` it is the paper's
    detector-window belief (docs/MODEL.md section 4). Empty slots are zeros. A pedestrian keeps
    its slot while in the map and entrants take the lowest free slot; pedestrians beyond
    `n_slots` are left out until a slot frees. `env.unwrapped.view()` returns the same
    information as a typed `RobotView` (for scripted agents).

    ## Rewards

    At each decision: the pedestrian seconds saved by services completed during it (a guided
    pedestrian's unguided twin's travel time minus its actual one; negative when guidance came
    too late to help; with `acceptance` below 1, a visitor who declined loses its stop) minus
    `kappa` times the robot's deployed seconds. `info["reward_terms"]` holds both terms.

    ## Starting State

    No pedestrian in the map; visitors arrive by a Poisson process (`inflow` per second) at
    uniformly chosen entrances, each with a destination drawn by the map's weights. Every visitor
    and its walk are fixed by the seed alone, so all policies meet the same visitors. Each reset
    draws an episode seed from the env's generator (`info["episode_seed"]`);
    `reset(options={"episode_seed": s})` runs episode `s` itself, the episode that
    `evaluate.py` runs as seed `s`.

    ## Episode End

    The episode terminates after `duration` seconds (1000 s: 667 decisions). Services under way
    then are carried through and their saved time is paid in the last reward. The episode report
    (saved time, guided, attempted task switches,
    undeployed time, net value, arrivals, arrived, censored, travel-time statistics) is in the last
    step's `info["metrics"]` (and at any time in `env.unwrapped.world.metrics()`).

    ## Arguments

    `gym.make("GuideInit-DomainII-v1", render_mode=None, n_slots=24, config=None, **overrides)`:

    | argument | default | meaning |
    |---|---|---|
    | `domain` | set by the id | `"I"`, `"II"`, `"III"`; for `-Custom-v1` a map file, a `MapSpec`, |
    | | | a generated map `procedural:KIND:SEED` or a parsed `guide_env.domain.Domain` |
    | `render_mode` | `None` | `"rgb_array"`, or `"human"`: a live window (the `render` extra) |
    | `n_slots` | 24 | pedestrian slots of the observation and the action |
    | `choices_only` | `False` | a step keeps course on through the decisions that offer no choice |
    | `config` | `Config()` | the world's whole `guide_env.config.Config` (the id's version fields |
    | | | override it: pass them too to keep its own, `versions.version_overrides`) |
    | `**overrides` | | any field of `Config` over it (docs/MODEL.md section 9) |

    e.g. `inflow=0.1`, `kappa=0.5`, `switch_cost=30.0`, `observation_model="paper"`.

    `gym.make("GuideInit-Custom-v1", domain="my_map.json")` runs a map file of your own, and
    `gym.make_vec(id, num_envs=N)` the native vector env (`guide_env.envs.vector`).

    With `choices_only=True` a step runs the chosen decision, then keeps course through every
    decision at which the robot is busy or no slot holds a pedestrian it may offer guidance,
    until one does or the episode ends (a reset likewise, handing over the last decision even
    without a choice). The reward is the sum of those decisions' rewards, in order;
    `info["skipped_decisions"]` counts them. This is what learned initiators are trained on.

    ## Version History

    * v1: the robot's time per service is the switch alone (`robot_occupancy="switch"`, 20 s),
      as the paper's tables imply; the visitor's 20 s stand follows with the robot back at its
      task. Rewards at kappa > 0, deployed and undeployed time, the `guiding` feature (never
      set) and the planners' cost of a service change with it; the visitors' walks do not.
    * v0: initial release: the robot stays through the guidance (`"switch_and_guide"`, 40 s of
      its time per service). Still registered, and its episodes are unchanged. The belief in
      the observation is the `model` observation model's (every entrant starts searching); the
      first release's is `observation_model="paper"`.
    """

    metadata: ClassVar[dict[str, Any]] = {"render_modes": ["rgb_array", "human"], "render_fps": 4}

    def __init__(
        self,
        domain: str | os.PathLike[str] | Domain | MapSpec | None = "II",
        render_mode: str | None = None,
        n_slots: int = DEFAULT_SLOTS,
        choices_only: bool = False,
        config: Config | None = None,
        **overrides: Any,
    ) -> None:
        self._screens = Screens(
            render_mode, self.metadata["render_modes"], self.metadata["render_fps"]
        )
        if domain is None:
            raise ConfigError(
                "no map given: pass domain='I', 'II', 'III' or the path of a map file, e.g. "
                "gym.make('GuideInit-Custom-v1', domain='my_map.json')"
            )
        self.domain = domain
        self.choices_only = bool(choices_only)
        self.world = build_world(domain, 1, n_slots, config, **overrides)
        self.config = self.world.config
        self.codec = ObservationCodec(
            self.world.geometry, self.config, n_slots, n_waits=self.world.n_waits
        )
        self.observation_space = self.codec.observation_space
        self.action_space = self.codec.action_space
        self.render_mode = render_mode
        self._started = False

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        super().reset(seed=seed)
        options = self._select_world(options)
        seed_of_episode = episode_seed(self.np_random, options)
        self.world.reset(seed_of_episode)
        self._started = True
        info: dict[str, Any] = {"episode_seed": seed_of_episode}
        if self.choices_only:  # the last decision is handed over even if it offers no choice
            skipped, _ = self.world.advance_to_choice(until=self.world.n_decisions - 1)
            info["skipped_decisions"] = skipped
        info["metrics"] = self.world.metrics()
        obs, self._mask = self.codec.encode_world(self.world)
        info["action_mask"] = self._mask.astype(np.int8)
        if self._screens.live:
            self.render()
        return obs, info

    def _select_world(self, options: dict[str, Any] | None) -> dict[str, Any] | None:
        """The world of the episode a reset begins (one map here: the same one); returns the
        options left for the episode."""
        return options

    def step(self, action: Any) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        if not self._started:
            raise RuntimeError("call reset() before step()")
        if self.world.done:
            raise RuntimeError("the episode has ended: call reset()")
        chosen = self.codec.decode(action, self.world.slots)  # this decision's, as observed
        if self.choices_only:
            outcome, skipped, outcomes = self.world.choose(chosen)
            reward, info = choice_step_info(
                *outcome.step_info(self.config.kappa), skipped, outcomes, self.config.kappa
            )
        else:
            reward, info = self.world.decide([chosen])[0].step_info(self.config.kappa)
        if self.world.done:
            info["metrics"] = self.world.metrics()
        if self._screens.live:
            self.render()
        obs, self._mask = self.codec.encode_world(self.world)
        info["action_mask"] = self._mask.astype(np.int8)  # the dtype Discrete.sample takes
        return obs, reward, bool(self.world.done), False, info

    def action_masks(self) -> np.ndarray:
        """Valid actions now, as bools (MaskablePPO reads this from the environment itself;
        a copy, since torch wants arrays it may write)."""
        if not self._started:
            raise RuntimeError("call reset() before reading the action mask")
        return self._mask.copy()

    def view(self) -> RobotView:
        """The robot's view: the input of scripted agents, the source of the observation."""
        if not self._started:
            raise RuntimeError("call reset() before reading the robot's view")
        return self.world.view(0)

    def render(self) -> np.ndarray | None:
        frames = self._screens.draw([self.world], self._started)
        return None if frames is None else frames[0]

    def close(self) -> None:
        self._screens.close()


def choice_step_info(
    reward: float, info: dict[str, Any], skipped: int, outcomes: list[Outcome], kappa: float
) -> tuple[float, dict[str, Any]]:
    """The reward and info of a choices-only step: the chosen decision's (``reward``, ``info``)
    with the ``skipped`` forced decisions after it, whose ``outcomes`` (those of nonzero
    reward) are added in order, reward terms too."""
    saved, cost = info["reward_terms"]["saved_time"], info["reward_terms"]["deployment_cost"]
    for outcome in outcomes:  # the terms as Outcome.reward_terms gives them
        reward += outcome.reward(kappa)
        saved += outcome.saved
        cost += deployment_cost(kappa, outcome.deployed)
    terms = {"saved_time": saved, "deployment_cost": cost}
    return reward, {**info, "reward_terms": terms, "skipped_decisions": skipped}
