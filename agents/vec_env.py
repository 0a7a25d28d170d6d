"""Stable-Baselines3's ``VecEnv`` over the native vector environment, for PPO and MaskablePPO.

:class:`NativeVecEnv` runs a :class:`~guide_env.envs.vector.GuidanceVectorEnv` in its
``choices_only`` mode with same-step autoreset, which is what SB3 expects of a ``VecEnv``: a
finished env is reset at once and its last observation is in ``info["terminal_observation"]``.
Each env is one sub-environment of the learning problem :mod:`agents.wrappers` describes:
rewards scaled, abort masked out. Sub-environments are not Python objects here, so
``get_attr``/``env_method`` answer for the few names SB3 and sb3-contrib ask for
(``action_masks``, ``render_mode``), and ``env_is_wrapped`` is False (:class:`MaskedVecEnv`,
which :mod:`agents.fleet_vec_env` builds on too).
"""

from __future__ import annotations

from abc import abstractmethod
from collections.abc import Iterable, Sequence
from typing import Any

import gymnasium as gym
import numpy as np
from stable_baselines3.common.vec_env import VecEnv
from stable_baselines3.common.vec_env.base_vec_env import VecEnvIndices, VecEnvStepReturn

from guide_env.envs.vector import SAME_STEP, GuidanceVectorEnv


class MaskedVecEnv(VecEnv):
    """What SB3 and sb3-contrib ask of a ``VecEnv`` whose sub-environments are not Python
    objects: the action masks, by :meth:`action_masks` (abort masked out), and the render mode."""

    render_mode: str | None

    @abstractmethod
    def action_masks(self) -> np.ndarray:
        """(num_envs, n_actions) bool: each sub-environment's valid actions, abort never."""

    def has_attr(self, attr_name: str) -> bool:
        return attr_name in ("action_masks", "render_mode")

    def get_attr(self, attr_name: str, indices: VecEnvIndices = None) -> list[Any]:
        if attr_name == "render_mode":
            return [self.render_mode for _ in self._get_indices(indices)]
        if attr_name == "action_masks":
            masks = self.action_masks()
            return [lambda m=masks[i]: m for i in self._get_indices(indices)]
        raise AttributeError(f"the {type(self).__name__}'s sub-environments have no {attr_name!r}")

    def set_attr(self, attr_name: str, value: Any, indices: VecEnvIndices = None) -> None:
        raise AttributeError(
            f"the {type(self).__name__}'s sub-environments cannot set {attr_name!r}"
        )

    def env_method(
        self,
        method_name: str,
        *method_args: Any,
        indices: VecEnvIndices = None,
        **method_kwargs: Any,
    ) -> list[Any]:
        if method_name != "action_masks":
            raise AttributeError(
                f"the {type(self).__name__}'s sub-environments have no method {method_name!r}"
            )
        masks = self.action_masks()
        return [masks[i] for i in self._get_indices(indices)]

    def env_is_wrapped(
        self, wrapper_class: type[gym.Wrapper], indices: VecEnvIndices = None
    ) -> list[bool]:
        return [False for _ in self._get_indices(indices)]

    def _get_indices(self, indices: VecEnvIndices) -> Iterable[int]:
        if indices is None:
            return range(self.num_envs)
        if isinstance(indices, int):
            return [indices]
        return indices


class NativeVecEnv(MaskedVecEnv):
    """SB3's view of a choices-only, same-step :class:`GuidanceVectorEnv`; rewards are
    multiplied by ``reward_scale``."""

    def __init__(self, venv: GuidanceVectorEnv, reward_scale: float = 1.0) -> None:
        if not venv.choices_only or venv.metadata["autoreset_mode"] != SAME_STEP:
            raise ValueError(
                "NativeVecEnv needs GuidanceVectorEnv(..., choices_only=True, "
                "autoreset_mode='SameStep')"
            )
        if not reward_scale > 0:
            raise ValueError(f"reward_scale must be > 0, got {reward_scale!r}")
        self.venv = venv
        self.reward_scale = float(reward_scale)
        self.render_mode = venv.render_mode  # before VecEnv's constructor asks for it
        super().__init__(venv.num_envs, venv.single_observation_space, venv.single_action_space)
        self._actions: np.ndarray | None = None
        self.reset_infos: list[dict[str, Any]] = [{} for _ in range(self.num_envs)]

    def reset(self) -> np.ndarray:
        seeds = self._seeds if any(s is not None for s in self._seeds) else None
        obs, info = self.venv.reset(seed=seeds)
        self._reset_seeds()
        self.reset_infos = [env_info(info, i) for i in range(self.num_envs)]
        return obs

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = np.asarray(actions).reshape(self.num_envs)

    def step_wait(self) -> VecEnvStepReturn:
        if self._actions is None:
            raise RuntimeError("step_async() must come before step_wait()")
        obs, rewards, terminated, truncated, info = self.venv.step(self._actions)
        self._actions = None
        dones = terminated | truncated
        # what SB3 reads of a step's info is the end of an episode: the rest is left out
        infos: list[dict[str, Any]] = [{} for _ in range(self.num_envs)]
        for i in np.flatnonzero(dones):
            infos[i] = {
                **env_info(info["final_info"], i),
                "terminal_observation": info["final_obs"][i],
                "TimeLimit.truncated": bool(truncated[i] and not terminated[i]),
            }
        return obs, (rewards * self.reward_scale).astype(np.float32), dones, infos

    def action_masks(self) -> np.ndarray:
        """(num_envs, n_actions) bool; abort is never offered (learned initiators do not abort)."""
        masks = self.venv.action_masks()
        masks[:, -1] = False
        return masks

    def close(self) -> None:
        self.venv.close()

    def get_images(self) -> Sequence[np.ndarray | None]:
        frames = self.venv.render()
        return list(frames) if frames is not None else [None] * self.num_envs


def env_info(info: dict[str, Any], i: int) -> dict[str, Any]:
    """Env ``i``'s info out of Gymnasium's batched one (arrays with ``_key`` masks)."""
    out = {}
    for key, value in info.items():
        if key.startswith("_") or not info.get(f"_{key}", np.ones(i + 1, dtype=bool))[i]:
            continue
        out[key] = env_info(value, i) if isinstance(value, dict) else value[i]
    return out
