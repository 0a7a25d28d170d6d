"""Agents by name: ``make("now", env)`` builds any registered agent for an environment or world.

A :class:`Registry` maps names to agent classes. Its entries are given explicitly where it is
built (``baselines`` lists the scripted agents in one table; no module registers itself at
import), so the names, and their order, are the same whatever was imported first; the order is
the one tables and benchmarks list agents in. :meth:`Registry.extended` is a registry with more
names that still sees every later :meth:`~Registry.register` on its base, without changing it:
``harness.policies`` extends the scripted agents by the learned ``ppo``. An agent whose module is
heavy to import (a learned policy needs torch) is given by a ``"module:Class"`` path and imported
on first use. An agent class with an ``argument`` (a constructor keyword) is named with its value
after a colon, ``make("name:value", env)``: ``ppo`` takes its model so
(``ppo:runs/x/best_model.zip``). Any other agent takes constructor keywords there,
``make("vt:horizon=1,k=20", env)``, so that a variant is a name a sweep can run beside the default.
"""

from __future__ import annotations

import importlib
import inspect
from collections.abc import Mapping
from typing import Any

from baselines.agent import Agent
from guide_env.world_of import world_of

_FIXED = ("self", "world", "seed", "robot")  # set by make and its caller, not by name
Entry = type[Agent] | str  # a class, or "module:Class" to import on use


def _qualified(cls: Entry) -> str:
    return cls if isinstance(cls, str) else f"{cls.__module__}:{cls.__qualname__}"


class Registry:
    """Agent classes by name, in registration order: ``entries`` first, then those given to
    :meth:`register`; an extended registry lists its base's names before its own."""

    def __init__(self, entries: Mapping[str, Entry] | None = None) -> None:
        self._base: Registry | None = None
        self._own: dict[str, Entry] = {}
        for name, cls in (entries or {}).items():
            self.register(name, cls)

    def extended(self, entries: Mapping[str, Entry]) -> Registry:
        """A registry of this one's names and ``entries``. This one is not changed, and what is
        registered here later is seen there too."""
        out = Registry()
        out._base = self
        for name, cls in entries.items():
            out.register(name, cls)
        return out

    def register(self, name: str, cls: Entry) -> None:
        """Register ``cls`` (or its ``"module:Class"`` path) under ``name``. Registering the
        same class again (or its re-import after a module reload) is a no-op; giving a taken
        name to another class is an error."""
        if isinstance(cls, str):
            if cls.count(":") != 1:
                raise ValueError(f"a lazy agent must be given as 'module:Class', got {cls!r}")
        elif not (isinstance(cls, type) and issubclass(cls, Agent)):
            raise TypeError(f"an agent class must subclass baselines.Agent, got {cls!r}")
        if ":" in name:
            raise ValueError(f"agent names cannot contain ':', got {name!r}")
        old = self._entries().get(name)
        if old is not None and _qualified(old) != _qualified(cls):
            raise ValueError(f"agent name {name!r} is already registered to {_qualified(old)}")
        if self._base is not None and name in self._base._entries():
            return  # the base's entry, which this one sees
        if not (isinstance(cls, str) and old is not None):  # a lazy path never displaces a class
            self._own[name] = cls

    def names(self) -> list[str]:
        """Registered agent names, in registration order (a base's first)."""
        return list(self._entries())

    def agent_class(self, name: str) -> type[Agent]:
        """The class registered as ``name`` (the part before any ``:``), imported if lazy."""
        key = name.partition(":")[0]
        entries = self._entries()
        if key not in entries:
            raise ValueError(f"unknown agent {name!r}; registered agents: {', '.join(entries)}")
        if key not in self._own:
            assert self._base is not None
            return self._base.agent_class(key)  # the base keeps the class it imports
        cls = self._own[key]
        if isinstance(cls, str):
            module, _, qualname = cls.partition(":")
            try:
                loaded = getattr(importlib.import_module(module), qualname)
            except ImportError as exc:
                raise ValueError(
                    f"agent {key!r} needs {exc.name or module}, which is not installed: "
                    'pip install -e ".[rl]"'
                ) from exc
            self.register(key, loaded)
            cls = loaded
        return cls

    def make(self, name: str, env_or_world: Any, seed: int = 0, **params: Any) -> Agent:
        """Build the agent registered as ``name`` for this environment's world; ``params`` go
        to its constructor (e.g. ``robot=1``, ``threshold=0.95``). ``"name:value"`` passes
        ``value`` as the class's ``argument`` (e.g. ``"ppo:II"``: the model), or else
        ``"name:key=value,..."`` its constructor keywords."""
        cls = self.agent_class(name)
        _, colon, value = name.partition(":")
        if colon:
            named = {cls.argument: value} if cls.argument else keywords(name, cls)
            params = {**named, **params}
        return cls(world_of(env_or_world), seed=seed, **params)

    def _entries(self) -> dict[str, Entry]:
        """Every entry this registry sees: its base's, then its own. A name its base took after
        this registry did is an error here, not a silent choice between the two."""
        entries = self._base._entries() if self._base is not None else {}
        for name, cls in self._own.items():
            old = entries.setdefault(name, cls)
            if _qualified(old) != _qualified(cls):
                raise ValueError(
                    f"agent name {name!r} is registered to both {_qualified(old)} and "
                    f"{_qualified(cls)}"
                )
        return entries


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
