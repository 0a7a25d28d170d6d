"""Agents by name: ``make("now", env)`` builds any registered agent for an environment or world.

Modules that define agents register them at import (``register("v0", ValueAgent)``); the names
keep registration order, so tables and benchmarks list agents in a stable order. An agent whose
module is heavy to import (a learned policy needs torch) is registered by a ``"module:Class"``
path and imported on first use. An agent class with an ``argument`` (a constructor keyword) is
named with its value after a colon, ``make("name:value", env)``: the learned ``ppo``, which
``harness.policies`` registers, takes its model so (``ppo:runs/x/best_model.zip``). Any other
agent takes constructor keywords there, ``make("vt:horizon=1,k=20", env)``, so that a variant
is a name a sweep can run beside the default.
"""

from __future__ import annotations

import importlib
import inspect
from typing import Any

from baselines.agent import Agent
from guide_env.world_of import world_of

_FIXED = ("self", "world", "seed", "robot")  # set by make and its caller, not by name
_REGISTRY: dict[str, type[Agent] | str] = {}  # a class, or "module:Class" to import on use


def _qualified(cls: type[Agent] | str) -> str:
    return cls if isinstance(cls, str) else f"{cls.__module__}:{cls.__qualname__}"


def register(name: str, cls: type[Agent] | str) -> None:
    """Register ``cls`` (or its ``"module:Class"`` path) under ``name``. Registering the same
    class again (or its re-import after a module reload) is a no-op; giving a taken name to
    another class is an error."""
    if isinstance(cls, str):
        if cls.count(":") != 1:
            raise ValueError(f"a lazy agent must be given as 'module:Class', got {cls!r}")
    elif not (isinstance(cls, type) and issubclass(cls, Agent)):
        raise TypeError(f"an agent class must subclass baselines.Agent, got {cls!r}")
    if ":" in name:
        raise ValueError(f"agent names cannot contain ':', got {name!r}")
    old = _REGISTRY.get(name)
    if old is not None and _qualified(old) != _qualified(cls):
        raise ValueError(f"agent name {name!r} is already registered to {_qualified(old)}")
    if not (isinstance(cls, str) and old is not None):  # a lazy path never displaces a class
        _REGISTRY[name] = cls


def names() -> list[str]:
    """Registered agent names, in registration order."""
    return list(_REGISTRY)


def agent_class(name: str) -> type[Agent]:
    """The class registered as ``name`` (the part before any ``:``), imported if lazy."""
    base = name.partition(":")[0]
    cls = _REGISTRY.get(base)
    if cls is None:
        raise ValueError(f"unknown agent {name!r}; registered agents: {', '.join(names())}")
    if isinstance(cls, str):
        module, _, qualname = cls.partition(":")
        try:
            loaded = getattr(importlib.import_module(module), qualname)
        except ImportError as exc:
            raise ValueError(
                f"agent {base!r} needs {exc.name or module}, which is not installed: "
                'pip install -e ".[rl]"'
            ) from exc
        register(base, loaded)
        cls = loaded
    return cls


def make(name: str, env_or_world: Any, seed: int = 0, **params: Any) -> Agent:
    """Build the agent registered as ``name`` for this environment's world; ``params`` go to its
    constructor (e.g. ``robot=1``, ``threshold=0.95``). ``"name:value"`` passes ``value`` as the
    class's ``argument`` (e.g. ``"ppo:II"``: the model)."""
    cls = agent_class(name)
    _, colon, value = name.partition(":")
    if colon:
        named = {cls.argument: value} if cls.argument else keywords(name, cls)
        params = {**named, **params}
    return cls(world_of(env_or_world), seed=seed, **params)


def keywords(name: str, cls: type[Agent]) -> dict[str, int | float | str]:
    """The constructor keywords of ``"name:key=value,key=value"`` for agent class ``cls``: each
    value of the type of the keyword's default (a number when the default is None)."""
    _, _, text = name.partition(":")
    params = inspect.signature(cls.__init__).parameters
    accepted = [p for p in params if p not in _FIXED]
    out: dict[str, int | float | str] = {}
    for item in text.split(","):
        key, eq, raw = item.partition("=")
        if not (eq and key.strip().isidentifier() and raw.strip()):
            raise ValueError(
                f"agent {name!r}: parameters must be key=value[,key=value], got {item!r}"
            )
        key = key.strip()
        if key not in accepted:
            raise ValueError(
                f"agent {name!r}: no parameter {key!r}; it takes {', '.join(accepted)}"
            )
        if key in out:
            raise ValueError(f"agent {name!r}: {key!r} is given twice")
        out[key] = _typed(name, key, raw.strip(), params[key].default)
    return out


def _typed(name: str, key: str, text: str, default: Any) -> int | float | str:
    """``text`` as the type of ``default``; a None default takes a number."""
    if isinstance(default, str):
        return text
    kinds = (int, float) if default is None else (type(default),)
    for kind in kinds:
        try:
            return kind(text)
        except ValueError:
            pass
    wanted = "a number" if default is None else type(default).__name__
    raise ValueError(f"agent {name!r}: {key} must be {wanted}, got {text!r}")
