"""The learned initiator's network: one shared scorer per pedestrian slot.

A flat multilayer perceptron over 24 padded slots has to learn the same judgement 24 times and
depends on which slot a pedestrian happens to hold. Here every slot is embedded by the same
network (with the robot's state), pooled into a crowd context, and scored with that context:
the logit of "initiate to slot k" is a function of pedestrian k and the crowd, so the policy is
equivariant to slot order and learns from every pedestrian at once. Keep course, abort and the
waiting points (the actions between the slots and abort, where the robot may be sent to wait)
are scored from the context. The value is read from the pooled context alone.

Works for ``PPO`` (:class:`SlotActorCriticPolicy`) and ``MaskablePPO``
(:class:`MaskableSlotActorCriticPolicy`); both take as ``policy_kwargs`` ``n_slots`` and
``n_robot`` (the environment's slots and robot features: more for a robot that drives),
``hidden`` (the width of every layer) and ``keep_bias``, the initial logit of keeping course over
initiating to any one pedestrian (0: the first policy picks uniformly among valid actions; 5: it
starts out as a robot that almost never offers guidance).
"""

from __future__ import annotations

from typing import Any

import torch as th
from sb3_contrib.common.maskable.policies import MaskableActorCriticPolicy
from stable_baselines3.common.policies import ActorCriticPolicy
from torch import nn

from guide_env.envs.codec import ROBOT_FEATURES

N_ROBOT = len(ROBOT_FEATURES)
EMPTY_LOGIT = -1e8  # an empty slot is never chosen, with or without action masks


class _SlotSet(nn.Module):
    """Embeds each slot with the robot state; pools present slots by mean and max."""

    def __init__(self, slot_size: int, n_robot: int, hidden: int) -> None:
        super().__init__()
        self.embed = nn.Sequential(
            nn.Linear(slot_size + n_robot, hidden),
            nn.Tanh(),
            nn.Linear(hidden, hidden),
            nn.Tanh(),
        )
        self.context = nn.Sequential(nn.Linear(n_robot + 2 * hidden, hidden), nn.Tanh())

    def forward(
        self, robot: th.Tensor, slots: th.Tensor, present: th.Tensor
    ) -> tuple[th.Tensor, th.Tensor]:
        """Per-slot embeddings (B, S, H) and the crowd context (B, H)."""
        r = robot.unsqueeze(1).expand(-1, slots.shape[1], -1)
        e = self.embed(th.cat([slots, r], dim=-1))
        w = present.unsqueeze(-1)
        count = w.sum(dim=1).clamp(min=1.0)
        mean = (e * w).sum(dim=1) / count
        peak = th.where(w > 0, e, -1.0).amax(dim=1)  # tanh >= -1: empty -> -1
        return e, self.context(th.cat([robot, mean, peak], dim=-1))


class SlotNet(nn.Module):
    """The policy's ``mlp_extractor``: actor latents are the action logits themselves
    (keep, one per slot, one per waiting point, abort); critic latents feed SB3's linear value
    head. The waiting points' logits, like keeping course's, come from the crowd's summary."""

    def __init__(
        self, n_slots: int, slot_size: int, hidden: int, n_robot: int = N_ROBOT, n_waits: int = 0
    ) -> None:
        super().__init__()
        self.n_slots, self.slot_size, self.n_robot = n_slots, slot_size, n_robot
        self.latent_dim_pi = n_slots + n_waits + 2
        self.latent_dim_vf = hidden
        self.actor_set = _SlotSet(slot_size, n_robot, hidden)
        self.slot_head = nn.Linear(2 * hidden, 1)
        self.course_head = nn.Linear(hidden, n_waits + 2)  # keep course, waiting points, abort
        self.critic_set = _SlotSet(slot_size, n_robot, hidden)

    def _split(self, obs: th.Tensor) -> tuple[th.Tensor, th.Tensor, th.Tensor]:
        robot = obs[:, : self.n_robot]
        slots = obs[:, self.n_robot :].reshape(-1, self.n_slots, self.slot_size)
        return robot, slots, slots[:, :, 0]

    def forward_actor(self, obs: th.Tensor) -> th.Tensor:
        robot, slots, present = self._split(obs)
        e, g = self.actor_set(robot, slots, present)
        both = th.cat([e, g.unsqueeze(1).expand_as(e)], dim=-1)
        slot_logits = self.slot_head(both).squeeze(-1)
        slot_logits = th.where(present > 0, slot_logits, EMPTY_LOGIT)
        course = self.course_head(g)
        return th.cat([course[:, :1], slot_logits, course[:, 1:]], dim=-1)

    def forward_critic(self, obs: th.Tensor) -> th.Tensor:
        robot, slots, present = self._split(obs)
        return self.critic_set(robot, slots, present)[1]

    def forward(self, obs: th.Tensor) -> tuple[th.Tensor, th.Tensor]:
        return self.forward_actor(obs), self.forward_critic(obs)


class _SlotPolicyMixin:
    """Replaces SB3's extractor and linear action head by :class:`SlotNet`."""

    def __init__(
        self,
        *args: Any,
        n_slots: int = 24,
        n_robot: int = N_ROBOT,
        hidden: int = 64,
        keep_bias: float = 0.0,
        **kwargs: Any,
    ) -> None:
        self.n_slots, self.n_robot = int(n_slots), int(n_robot)
        self.hidden, self.keep_bias = int(hidden), float(keep_bias)
        super().__init__(*args, **kwargs)

    def _build_mlp_extractor(self) -> None:
        size = self.observation_space.shape[0] - self.n_robot
        if size <= 0 or size % self.n_slots:
            raise ValueError(
                f"observations of size {self.observation_space.shape[0]} do not hold "
                f"{self.n_slots} slots after {self.n_robot} robot features"
            )
        n_waits = int(self.action_space.n) - self.n_slots - 2  # the actions after the slots
        if n_waits < 0:
            raise ValueError(
                f"{self.action_space} has no room for keep, {self.n_slots} slots and abort"
            )
        net = SlotNet(self.n_slots, size // self.n_slots, self.hidden, self.n_robot, n_waits)
        self.mlp_extractor = net

    def _build(self, lr_schedule: Any) -> None:
        super()._build(lr_schedule)
        self.action_net = nn.Identity()  # the logits come out of SlotNet
        net = self.mlp_extractor
        for head in (net.slot_head, net.course_head):  # near-uniform first policy
            nn.init.orthogonal_(head.weight, gain=0.01)
            nn.init.zeros_(head.bias)
        with th.no_grad():
            net.course_head.bias[0] = self.keep_bias
        self.optimizer = self.optimizer_class(
            self.parameters(), lr=lr_schedule(1), **self.optimizer_kwargs
        )

    def _get_constructor_parameters(self) -> dict[str, Any]:
        return {
            **super()._get_constructor_parameters(),
            "n_slots": self.n_slots,
            "n_robot": self.n_robot,
            "hidden": self.hidden,
            "keep_bias": self.keep_bias,
        }


class SlotActorCriticPolicy(_SlotPolicyMixin, ActorCriticPolicy):
    """:class:`SlotNet` for ``stable_baselines3.PPO``."""


class MaskableSlotActorCriticPolicy(_SlotPolicyMixin, MaskableActorCriticPolicy):
    """:class:`SlotNet` for ``sb3_contrib.MaskablePPO``."""
