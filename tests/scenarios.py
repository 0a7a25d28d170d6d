"""Small maps in the map format, shared by the tests."""

import json
from collections.abc import Callable
from pathlib import Path
from typing import Any

# Two rooms joined by a 2 m door, a pillar in the west room, a south entrance in the east room:
# doors, a pillar corner and a dead-end corner give every case of the geometry.
TWO_ROOMS = {
    "format": "guideinit-map/1",
    "name": "two rooms",
    "free_space": [
        [[0, 0], [10, 0], [10, 10], [0, 10]],
        [[10, 4], [12, 4], [12, 6], [10, 6]],
        [[12, 0], [22, 0], [22, 10], [12, 10]],
    ],
    "obstacles": [[[4, 4], [5.3, 4], [5.3, 6.2], [4, 6.2]]],
    "entrances": [
        {"name": "west", "position": [0, 5], "heading_deg": 0},
        {"name": "south", "position": [16, 0], "heading_deg": 90},
    ],
    "destinations": [
        {"name": "far corner", "position": [20.3, 8.1]},
        {"name": "west desk", "position": [5.2, 1.3]},
        {"name": "east desk", "position": [18.1, 2.4], "weight": 2.0},
    ],
}

# Two corridors crossing, as in domain II: narrow, long, few sight lines.
CROSSING = {
    "format": "guideinit-map/1",
    "name": "crossing corridors",
    "free_space": [[[0, 9], [30, 9], [30, 11], [0, 11]], [[14, 0], [16, 0], [16, 24], [14, 24]]],
    "entrances": [
        {"name": "west", "position": [0, 10], "heading_deg": 0},
        {"name": "south", "position": [15, 0], "heading_deg": 90},
    ],
    "destinations": [
        {"name": "east end", "position": [28.7, 10.2]},
        {"name": "north end", "position": [15.1, 22.6]},
        {"name": "near west", "position": [6.3, 9.7]},
    ],
}

# A lobby with a desk most visitors find at once, and an annex 50 m away behind a door in the
# far corner: a visitor for the annex searches the lobby for long, so guiding them pays.
LOBBY = {
    "format": "guideinit-map/1",
    "name": "lobby and annex",
    "free_space": [
        [[0, 0], [12, 0], [12, 12], [0, 12]],
        [[10.8, -30], [12, -30], [12, 0], [10.8, 0]],
        [[12, -30], [30, -30], [30, -28.8], [12, -28.8]],
    ],
    "entrances": [{"name": "west", "position": [0, 6], "heading_deg": 0}],
    "destinations": [
        {"name": "desk", "position": [7, 6], "weight": 3.0},
        {"name": "annex", "position": [28.5, -29.4]},
    ],
}

# A tiny MaskablePPO setup for training tests: a few dozen timesteps, evaluated and
# checkpointed every 64.
TINY_HYPERPARAMS = """\
default:
  n_envs: 2
  policy: SlotPolicy
  policy_kwargs: {hidden: 16}
  n_steps: 32
  batch_size: 32
  n_epochs: 2
  reward_scale: 0.01
  eval_freq: 64
  n_eval_episodes: 2
  checkpoint_freq: 64
"""


def training_files(root: Path, hyperparams: str) -> dict[str, str]:
    """The crossing map and a hyperparameter file written into ``root``, by role, for
    training runs: ``{"map": ..., "hp": ...}``."""
    (root / "crossing.json").write_text(json.dumps(CROSSING))
    (root / "hyperparams.yml").write_text(hyperparams)
    return {"map": str(root / "crossing.json"), "hp": str(root / "hyperparams.yml")}


def error_lines(err: str) -> list[str]:
    """A command's standard error without the compile notice (a cold numba cache adds it)."""
    from guide_env import jit

    notice = (jit.COMPILING, jit.COMPILED)
    return [line for line in err.strip().splitlines() if not line.startswith(notice)]


def summary_records(inflow: float, extra: Callable[[int], dict]) -> list[dict]:
    """Sweep records of pi-Now and pi-Vt on domain II, seeds 0-2, for the summary's tables:
    the paper's columns, and ``extra(seed)``'s beside them."""
    return [
        {
            "policy": p,
            "domain": "II",
            "inflow": inflow,
            "seed": s,
            "saved_time": 10.0 * s,
            "guided": 3,
            "undeployed_time": 500.0,
            "attempted_switches": 6,
            "net_value": 10.0 * s,
            **extra(s),
        }
        for p in ("now", "vt")
        for s in range(3)
    ]


def learn_briefly(env: Any, timesteps: int = 64) -> Any:
    """A tiny MaskablePPO with the slot policy, trained for ``timesteps`` on the SB3 ``VecEnv``
    ``env`` (16 steps per environment and rollout); returns the model."""
    from sb3_contrib import MaskablePPO

    from agents.policy import MaskableSlotActorCriticPolicy

    model = MaskablePPO(
        MaskableSlotActorCriticPolicy,
        env,
        n_steps=16,
        batch_size=32,
        n_epochs=1,
        policy_kwargs={"hidden": 8, "n_slots": 24},
        device="cpu",
        seed=0,
    )
    model.learn(timesteps)
    return model
