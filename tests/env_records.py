"""Stored episodes of the ``-v0`` ids: what a published ``-v0`` number was computed from.

Each case runs one episode through the Gymnasium API (a scripted agent's actions, encoded as the
env's discrete actions) and keeps a digest of every observation and reward, the action masks and
the final report. ``tests/data/v0_episodes.json`` was written by ``python tests/env_records.py``
with the code that defined ``-v0``; it must never be regenerated to make a test pass: a ``-v0``
episode that changes is a broken promise, and a new behaviour is a new version.
"""

from __future__ import annotations

import hashlib
import json
import sys
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

import baselines
import guide_env  # noqa: F401  (registers the ids)
from guide_env.world_of import world_of

RECORDS = Path(__file__).resolve().parent / "data" / "v0_episodes.json"

FIRST_VT = "vt:value=mean,second_at=one_service,k=10"  # pi-Vt as first released: an agent's
# default may change without an env version; its settings stay to be named
# (name, env id, gym.make kwargs, policy, episode seed); a Custom id is given the scenario map
CASES: tuple[tuple[str, str, dict[str, Any], str, int], ...] = (
    ("I-now", "GuideInit-DomainI-v0", {"inflow": 0.1}, "now", 0),
    ("II-v0-kappa", "GuideInit-DomainII-v0", {"kappa": 0.5}, "v0", 1),
    ("III-vt", "GuideInit-DomainIII-v0", {"duration": 300.0, "kappa": 0.25}, FIRST_VT, 2),
    ("custom-uncertainty", "GuideInit-Custom-v0", {"inflow": 0.1}, "uncertainty", 3),
    ("procedural-now", "GuideInit-Procedural-v0", {"pool": 2, "duration": 400.0}, "now", 4),
)
VECTOR_CASE = ("GuideInit-DomainII-v0", {"inflow": 0.1, "duration": 300.0}, 3, 5)


def episode_digest(env_id: str, kwargs: dict[str, Any], policy: str, seed: int) -> dict[str, Any]:
    """One episode of ``policy`` on ``gym.make(env_id, **kwargs)``: the digest of its
    observations, rewards and masks, its length and its final report."""
    env = gym.make(env_id, **kwargs)
    digest = hashlib.sha256()
    obs, info = env.reset(seed=seed, options={"episode_seed": seed})
    agent = baselines.make(policy, env, seed=0)
    agent.reset(episode=info["episode_seed"])
    steps, done = 0, False
    while not done:
        digest.update(obs.tobytes())
        digest.update(np.asarray(info["action_mask"]).tobytes())
        view = env.unwrapped.view()
        action = env.unwrapped.codec.action_of(agent.act(view), view)
        obs, reward, terminated, truncated, info = env.step(action)
        digest.update(np.float64(reward).tobytes())
        steps += 1
        done = terminated or truncated
    world = world_of(env)
    env.close()
    return {"steps": steps, "sha256": digest.hexdigest(), "metrics": world.metrics()}


def vector_digest(env_id: str, kwargs: dict[str, Any], n_envs: int, seed: int) -> dict[str, Any]:
    """The native vector env under random valid actions that never abort (so services run to
    their end), until every world has ended once."""
    envs = gym.make_vec(env_id, num_envs=n_envs, **kwargs)
    rng = np.random.default_rng(seed)
    digest = hashlib.sha256()
    obs, _ = envs.reset(seed=seed)
    ended = np.zeros(n_envs, dtype=bool)
    steps = 0
    while not ended.all():
        masks = envs.action_masks()
        digest.update(obs.tobytes())
        digest.update(masks.tobytes())
        actions = np.array([rng.choice(np.flatnonzero(m[:-1])) for m in masks])  # no abort
        obs, rewards, terminated, truncated, _ = envs.step(actions)
        digest.update(np.asarray(rewards, dtype=np.float64).tobytes())
        ended |= terminated | truncated
        steps += 1
    envs.close()
    return {"steps": steps, "sha256": digest.hexdigest()}


def all_digests(map_file: str) -> dict[str, Any]:
    """Every case's digest (``map_file``: the map a Custom id runs)."""
    out: dict[str, Any] = {}
    for name, env_id, kwargs, policy, seed in CASES:
        if env_id.startswith("GuideInit-Custom"):
            kwargs = {**kwargs, "domain": map_file}
        out[name] = episode_digest(env_id, kwargs, policy, seed)
    out["vector"] = vector_digest(*VECTOR_CASE)
    return out


def write_records(path: Path) -> None:
    """Write the digests of today's ``-v0`` ids to ``path`` (see the module docstring)."""
    import tempfile

    from scenarios import TWO_ROOMS

    from guide_env.maps import map_from_dict, save_map

    with tempfile.TemporaryDirectory() as tmp:
        map_file = str(Path(tmp) / "two_rooms.json")
        save_map(map_from_dict(TWO_ROOMS, "<two rooms>"), map_file)
        records = all_digests(map_file)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(records, indent=2, sort_keys=True) + "\n")


if __name__ == "__main__":
    sys.path.insert(0, str(Path(__file__).resolve().parent))
    write_records(Path(sys.argv[1]) if len(sys.argv) > 1 else RECORDS)
