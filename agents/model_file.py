"""Model files as data: reading, checking and writing what ``ppo:`` loads a trained policy by.

A model file is read as data, never run: SB3's ``.zip`` keeps pickled Python objects in its
``data`` entry, and unpickling a file can run any code it carries. :func:`load_model` reads
only the weights (``policy.pth``, with ``torch.load(weights_only=True)``) and the model's
description, plain JSON in the zip's ``guideinit.json`` entry (:data:`DESCRIPTION_ENTRY`): the
policy class and keyword arguments that rebuild the network, the observation and action sizes,
and the hash of the map it was trained on. ``train.py`` writes it at every save (checkpoints,
best and final models); ``python -m agents.model_file MODEL.zip`` adds it to a model saved
without one, for files you trust only, since that reads them with SB3's own loader.
"""

from __future__ import annotations

import argparse
import io
import json
import os
import sys
import tempfile
import zipfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import torch as th
from sb3_contrib.common.maskable.policies import MaskableActorCriticPolicy
from stable_baselines3.common.policies import ActorCriticPolicy

from agents.policy import MaskableSlotActorCriticPolicy, SlotActorCriticPolicy

PRETRAINED_DIR = Path(__file__).resolve().parent / "pretrained"
DESCRIPTION_ENTRY = "guideinit.json"
DESCRIPTION_FORMAT = "guideinit-model/1"
WEIGHTS_ENTRY = "policy.pth"
# Policies the description may name: classes, never names resolved at load time.
POLICY_CLASSES: dict[str, type[ActorCriticPolicy]] = {
    cls.__name__: cls
    for cls in (
        MaskableSlotActorCriticPolicy,
        SlotActorCriticPolicy,
        MaskableActorCriticPolicy,  # MlpPolicy of MaskablePPO
        ActorCriticPolicy,  # MlpPolicy of PPO
    )
}
# Read limits, so that a crafted zip cannot exhaust memory (the shipped weights are 0.1 MB).
MAX_WEIGHTS_BYTES = 256 * 2**20
MAX_DESCRIPTION_BYTES = 2**20


class ModelFileError(ValueError):
    """What is wrong with a model file, in one line."""


@dataclass(frozen=True)
class TrainedModel:
    """A model file's policy (on the CPU, in evaluation mode) and its description."""

    policy: ActorCriticPolicy
    description: dict[str, Any]


_MODELS: dict[tuple[str, int, int], TrainedModel] = {}  # per process, by file version


def run_config(path: Path) -> dict:
    """The training run's saved configuration for a model file: ``<model>.json`` beside it
    (shipped models), else the run folder's ``run_config.json`` (a checkpoint's run folder is
    one level up); empty if none exists."""
    folders = (path.parent, path.parent.parent)
    for candidate in (path.with_suffix(".json"), *(f / "run_config.json" for f in folders)):
        if candidate.is_file():
            return json.loads(candidate.read_text())
    return {}


def describe(
    policy_class: type,
    policy_kwargs: dict[str, Any],
    observation_space: gym.Space,
    action_space: gym.Space,
    map_hash: str | None,
) -> dict[str, Any]:
    """The description of a model with this policy, what :func:`load_model` rebuilds it from.
    ``map_hash`` is the content hash of the training map (None: not checked when used)."""
    name = policy_class.__name__
    if POLICY_CLASSES.get(name) is not policy_class:
        raise ModelFileError(f"policy class {name} is not one of {', '.join(POLICY_CLASSES)}")
    if not (isinstance(observation_space, gym.spaces.Box) and len(observation_space.shape) == 1):
        raise ModelFileError(f"observations must be a flat Box, not {observation_space}")
    if not isinstance(action_space, gym.spaces.Discrete):
        raise ModelFileError(f"actions must be Discrete, not {action_space}")
    description = {
        "format": DESCRIPTION_FORMAT,
        "policy_class": name,
        "policy_kwargs": dict(policy_kwargs),
        "observation_size": int(observation_space.shape[0]),
        "n_actions": int(action_space.n),
        "map_hash": map_hash,
    }
    check_description(description)
    return description


def _plain_numbers(value: Any) -> bool:
    """Numbers, booleans and None, in lists and string-keyed dicts: keyword arguments that
    cannot name a class or a function."""
    if isinstance(value, dict):
        return all(isinstance(k, str) and _plain_numbers(v) for k, v in value.items())
    if isinstance(value, list):
        return all(map(_plain_numbers, value))
    return value is None or isinstance(value, bool | int | float)


def _positive_int(value: Any) -> bool:
    return isinstance(value, int) and not isinstance(value, bool) and value > 0


def check_description(description: Any) -> None:
    """Raise :class:`ModelFileError` unless ``description`` is a well-formed description."""
    if not isinstance(description, dict):
        raise ModelFileError(f"{DESCRIPTION_ENTRY} must hold a JSON object")
    if description.get("format") != DESCRIPTION_FORMAT:
        raise ModelFileError(
            f"{DESCRIPTION_ENTRY}: format must be {DESCRIPTION_FORMAT!r}, "
            f"got {description.get('format')!r}"
        )
    if description.get("policy_class") not in POLICY_CLASSES:
        raise ModelFileError(
            f"{DESCRIPTION_ENTRY}: policy_class must be one of {', '.join(POLICY_CLASSES)}, "
            f"got {description.get('policy_class')!r}"
        )
    kwargs = description.get("policy_kwargs")
    if not (isinstance(kwargs, dict) and _plain_numbers(kwargs)):
        raise ModelFileError(
            f"{DESCRIPTION_ENTRY}: policy_kwargs must be an object of numbers, got {kwargs!r}"
        )
    for name in ("observation_size", "n_actions"):
        if not _positive_int(description.get(name)):
            raise ModelFileError(
                f"{DESCRIPTION_ENTRY}: {name} must be an integer > 0, got {description.get(name)!r}"
            )
    if not isinstance(description.get("map_hash"), str | None):
        raise ModelFileError(
            f"{DESCRIPTION_ENTRY}: map_hash must be a string or null, "
            f"got {description.get('map_hash')!r}"
        )


def _read_entry(archive: zipfile.ZipFile, name: str, limit: int, what: str) -> bytes:
    try:
        info = archive.getinfo(name)
    except KeyError:
        raise ModelFileError(f"the zip has no {name} entry ({what})") from None
    if info.file_size > limit:
        raise ModelFileError(f"{name} is {info.file_size} bytes, more than {limit}")
    try:
        return archive.read(info)
    except (zipfile.BadZipFile, OSError, NotImplementedError, RuntimeError) as exc:
        raise ModelFileError(f"{name} cannot be read: {_first_line(exc)}") from None


def _open_zip(path: Path) -> zipfile.ZipFile:
    if not zipfile.is_zipfile(path):
        raise ModelFileError("not a zip file (train.py saves models as .zip)")
    try:
        return zipfile.ZipFile(path)
    except (zipfile.BadZipFile, OSError) as exc:
        raise ModelFileError(f"not a readable zip file: {_first_line(exc)}") from None


def _description_from(archive: zipfile.ZipFile) -> dict[str, Any]:
    raw = _read_entry(
        archive,
        DESCRIPTION_ENTRY,
        MAX_DESCRIPTION_BYTES,
        "the model's description, which train.py writes; for a model saved without one that "
        "you trust: python -m agents.model_file MODEL.zip",
    )
    try:
        description = json.loads(raw.decode("utf-8"))
    except (UnicodeDecodeError, ValueError) as exc:
        raise ModelFileError(f"{DESCRIPTION_ENTRY} is not valid JSON: {exc}") from None
    check_description(description)
    return description


def read_description(path: Path) -> dict[str, Any]:
    """The description in a model file (JSON only: nothing is unpickled)."""
    with _open_zip(path) as archive:
        return _description_from(archive)


def _weights_from(raw: bytes) -> dict[str, th.Tensor]:
    try:
        # weights_only: tensors and containers only; any other object is refused, never built
        state = th.load(io.BytesIO(raw), map_location="cpu", weights_only=True)
    except Exception as exc:  # torch raises several kinds for refused or corrupt data
        raise ModelFileError(
            f"{WEIGHTS_ENTRY} is not plain tensor data: {_first_line(exc)}"
        ) from None
    if not (
        isinstance(state, dict)
        and all(isinstance(k, str) and isinstance(v, th.Tensor) for k, v in state.items())
    ):
        raise ModelFileError(f"{WEIGHTS_ENTRY} must hold a mapping of names to tensors")
    return state


def _build_policy(description: dict[str, Any]) -> ActorCriticPolicy:
    """The described network, untrained."""
    size = description["observation_size"]
    observations = gym.spaces.Box(-np.inf, np.inf, (size,), np.float32)  # bounds are unused
    actions = gym.spaces.Discrete(description["n_actions"])
    cls = POLICY_CLASSES[description["policy_class"]]
    try:
        return cls(
            observations,
            actions,
            lambda _: 0.0,  # learning rate: unused, no optimiser steps here
            **description["policy_kwargs"],
        )
    except (TypeError, ValueError, RuntimeError) as exc:
        raise ModelFileError(
            f"the network of {DESCRIPTION_ENTRY} cannot be built: {_first_line(exc)}"
        ) from None


def _check_shapes(policy: ActorCriticPolicy, state: dict[str, th.Tensor]) -> None:
    expected = policy.state_dict()
    missing, extra = sorted(expected.keys() - state.keys()), sorted(state.keys() - expected.keys())
    if missing or extra:
        raise ModelFileError(
            f"{WEIGHTS_ENTRY} does not fit the network of {DESCRIPTION_ENTRY}: "
            f"missing {missing[:3]}, unexpected {extra[:3]}"
        )
    for name, tensor in expected.items():
        if state[name].shape != tensor.shape:
            raise ModelFileError(
                f"{WEIGHTS_ENTRY} does not fit the network of {DESCRIPTION_ENTRY}: {name} has "
                f"shape {tuple(state[name].shape)}, the network's is {tuple(tensor.shape)}"
            )


def _read_model(path: Path) -> TrainedModel:
    with _open_zip(path) as archive:
        raw = _read_entry(archive, WEIGHTS_ENTRY, MAX_WEIGHTS_BYTES, "the policy's weights")
        description = _description_from(archive)
    state = _weights_from(raw)
    policy = _build_policy(description)
    _check_shapes(policy, state)
    policy.load_state_dict(state)
    policy.set_training_mode(False)
    return TrainedModel(policy, description)


def load_model(path: Path) -> TrainedModel:
    """The policy of a model file written by ``train.py`` (PPO or MaskablePPO), cached per
    process. Reads only its weights and description: no code in the file ever runs.
    (``train.py`` resuming its own run folder reads checkpoints with SB3's loader, which does
    unpickle: a run folder is the user's own.)"""
    if not path.is_file():
        raise ValueError(f"no trained model at {path}")
    stat = path.stat()
    key = (str(path.resolve()), stat.st_mtime_ns, stat.st_size)
    model = _MODELS.get(key)
    if model is None:
        try:
            model = _read_model(path)
        except ModelFileError as exc:
            raise refused(path, exc) from None
        _MODELS[key] = model
    return model


def refused(path: Path, exc: ModelFileError) -> ValueError:
    """The error that says ``path`` cannot be loaded, and why."""
    return ValueError(f"{path} is not a loadable PPO / MaskablePPO model: {exc}")


def write_description(path: Path, description: dict[str, Any]) -> None:
    """Put ``description`` into the model file at ``path`` as :data:`DESCRIPTION_ENTRY`; the
    other entries keep their content (their bytes too, unless a description is replaced)."""
    check_description(description)
    text = json.dumps(description, indent=2, sort_keys=True) + "\n"
    entry = zipfile.ZipInfo(DESCRIPTION_ENTRY, date_time=(1980, 1, 1, 0, 0, 0))  # reproducible
    with zipfile.ZipFile(path) as archive:
        present = DESCRIPTION_ENTRY in archive.namelist()
    if not present:  # a fresh SB3 save: append
        with zipfile.ZipFile(path, "a") as archive:
            archive.writestr(entry, text)
        return
    # a zip cannot replace an entry in place: copy the others into a new file
    fd, tmp = tempfile.mkstemp(dir=path.parent, suffix=".zip")
    os.close(fd)
    try:
        with zipfile.ZipFile(path) as src, zipfile.ZipFile(tmp, "w") as dst:
            for info in src.infolist():
                if info.filename != DESCRIPTION_ENTRY:
                    dst.writestr(info, src.read(info))
            dst.writestr(entry, text)
        os.replace(tmp, path)
    finally:
        Path(tmp).unlink(missing_ok=True)


def describe_trusted(path: Path, map_hash: str | None = None) -> dict[str, Any]:
    """Write the description into a model file saved without one, and return it. Reads the
    file with SB3's own loader, which runs any code the file carries: for files you trust
    only. The map hash is ``map_hash``, else the run's (:func:`run_config`), else None."""
    from stable_baselines3.common.save_util import load_from_zip_file  # unpickles

    data, _, _ = load_from_zip_file(path, device="cpu")
    description = describe(
        data["policy_class"],
        data.get("policy_kwargs") or {},
        data["observation_space"],
        data["action_space"],
        map_hash or run_config(path).get("map_hash"),
    )
    write_description(path, description)
    return description


def _first_line(exc: BaseException) -> str:
    lines = str(exc).strip().splitlines()
    return lines[0] if lines else type(exc).__name__


def main(argv: list[str] | None = None) -> int:
    """``python -m agents.model_file MODEL.zip ...``: describe trusted models saved without a
    description (see :func:`describe_trusted`)."""
    parser = argparse.ArgumentParser(
        prog="python -m agents.model_file",
        description="Write the description into model files you trust that were saved "
        "without one. Reads them with SB3's loader, which runs any code they carry.",
    )
    parser.add_argument("models", nargs="+", type=Path)
    parser.add_argument("--map-hash", help="the training map's hash (default: the run's)")
    args = parser.parse_args(argv)
    for path in args.models:
        description = describe_trusted(path, args.map_hash)
        print(f"{path}: {json.dumps(description, sort_keys=True)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
