"""A domain as a user names it, parsed once: a built-in map (``"II"``, also ``"ii"``,
``"DomainII"``, ``"domain_II"``), a map file (``"my_floor.json"``), one generated building
(``"procedural:rooms:7"``) or a family of them (``"procedural:rooms"``).

The command lines and the environments' constructors parse what the user gave
(:func:`parse_domain`, :func:`parse_domains`); everything below them takes the parsed
:class:`Domain`, whose :attr:`~Domain.name` is the canonical name records and tables carry.
"""

from __future__ import annotations

import os
import re
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path

from guide_env.config import Config
from guide_env.maps.builtin import BUILTIN_DOMAINS, builtin_map
from guide_env.maps.loading import load_map
from guide_env.maps.model import MapSpec
from guide_env.maps.procedural import KINDS
from guide_env.versions import env_name

PREFIX = "procedural:"  # procedural:KIND names a family, procedural:KIND:SEED one of its maps
ALL = "all"  # on a command line: every built-in domain
_BUILTIN = re.compile(r"^\s*(?:domain[\s_-]*)?(i{1,3})\s*$", re.IGNORECASE)


@dataclass(frozen=True)
class Domain:
    """A parsed domain name: exactly one of ``builtin`` (the id), ``path`` (a map file) or
    ``kind`` (generated buildings: one map if ``seed`` is set, else the family) is set."""

    name: str  # canonical: "II", the path as given, "procedural:KIND[:SEED]"
    builtin: str | None = None
    path: Path | None = None
    kind: str | None = None
    seed: int | None = None

    def __post_init__(self) -> None:
        if sum(x is not None for x in (self.builtin, self.path, self.kind)) != 1 or (
            self.seed is not None and self.kind is None
        ):
            raise ValueError(
                "a Domain is exactly one of a built-in id, a map file or a kind of generated "
                f"building (with a seed for one of its maps), got {self!r}"
            )

    def __str__(self) -> str:
        return self.name

    @property
    def is_family(self) -> bool:
        """A family of generated buildings (``procedural:KIND``): a pool of maps, not one."""
        return self.kind is not None and self.seed is None

    @property
    def env_name(self) -> str:
        """The name in the Gymnasium id that runs it: ``DomainII``, ``Procedural`` (a family)
        or ``Custom`` (any other map, given as ``domain=``)."""
        return env_name(self.builtin, self.is_family)

    def members(self, maps: int, pool: int = 0) -> tuple[Domain, ...]:
        """The first ``maps`` maps of pool ``pool`` of a family."""
        if self.kind is None or self.seed is not None:
            raise ValueError(f"{self.name!r} is not a family name procedural:KIND")
        from guide_env.procedural import pool_seeds  # numba's kernels: loaded when needed

        return tuple(_generated(self.kind, s) for s in pool_seeds(maps, pool))

    def load(self, config: Config | None = None) -> MapSpec:
        """The map, loaded and validated against ``config`` (generated ones from the cache)."""
        if self.builtin is not None:
            return builtin_map(self.builtin, config)
        if self.kind is not None:
            if self.seed is None:
                raise ValueError(f"{self.name!r} names a family of maps, not one map")
            from guide_env.procedural import pool_maps

            return pool_maps(self.kind, [self.seed], config)[0]
        if self.path is None or not self.path.exists():
            raise ValueError(
                f"{self.name!r} is neither a built-in domain ({', '.join(BUILTIN_DOMAINS)}), "
                "a generated one (procedural:KIND[:SEED]) nor an existing map file"
            )
        return load_map(self.path, config)


def _generated(kind: str, seed: int | None) -> Domain:
    name = f"{PREFIX}{kind}" if seed is None else f"{PREFIX}{kind}:{seed}"
    return Domain(name, kind=kind, seed=seed)


def parse_domain(domain: str | os.PathLike[str] | Domain) -> Domain:
    """The :class:`Domain` a name stands for (a ``Domain`` is returned as it is). A name that
    is neither a built-in id nor ``procedural:...`` is a map file's path (not checked here: a
    missing file fails when the map is loaded); a malformed ``procedural:`` name raises
    ValueError."""
    if isinstance(domain, Domain):
        return domain
    if not isinstance(domain, str):
        return Domain(os.fspath(domain), path=Path(domain))
    if domain.startswith(PREFIX):
        kind, _, seed = domain[len(PREFIX) :].partition(":")
        if kind not in KINDS:
            raise ValueError(
                f"{domain!r}: unknown building kind {kind!r}; valid ones: {', '.join(KINDS)} "
                "(e.g. procedural:rooms or procedural:rooms:7)"
            )
        if seed and not seed.isdigit():
            raise ValueError(
                f"{domain!r}: the map seed must be a non-negative integer, got {seed!r}"
            )
        return _generated(kind, int(seed) if seed else None)
    match = _BUILTIN.match(domain)
    if match:
        ident = match.group(1).upper()
        return Domain(ident, builtin=ident)
    return Domain(domain, path=Path(domain))


def parse_domains(domains: Iterable[str | Domain], maps: int, pool: int = 0) -> tuple[Domain, ...]:
    """Domain names as a command line takes them: ``all`` is every built-in domain, a family
    its first ``maps`` maps of pool ``pool`` (pool 0 is the evaluation pool, which training
    runs do not draw from unless told to); duplicates dropped, order kept."""
    out: list[Domain] = []
    for text in domains:
        if isinstance(text, str) and text.strip().lower() == ALL:
            parsed: Iterable[Domain] = (parse_domain(d) for d in BUILTIN_DOMAINS)
        else:
            one = parse_domain(text)
            parsed = one.members(maps, pool) if one.is_family else (one,)
        out.extend(d for d in parsed if d not in out)
    return tuple(out)
