"""The built-in domains I-III (after the paper's Fig. 3), and resolving a map by id or path.

The files live in ``guide_env/maps/data/domain_<id>.json``; docs/DOMAINS.md describes each one
and how it was calibrated against docs/MODEL.md section 1.
"""

from __future__ import annotations

import os
import re
from functools import lru_cache
from pathlib import Path

from guide_env.config import Config
from guide_env.maps.loading import load_map
from guide_env.maps.model import MapSpec

BUILTIN_DOMAINS: tuple[str, ...] = ("I", "II", "III")
# Unguided travel times in the paper's Table I discussion: (mean lo, mean hi, std lo, std hi) [s]
UNGUIDED_ROWS = {"I": (38, 45, 34, 40), "II": (53, 91, 56, 150), "III": (53, 70, 53, 84)}

_DATA_DIR = Path(__file__).resolve().parent / "data"
_ID_PATTERN = re.compile(r"^\s*(?:domain[\s_-]*)?(i{1,3})\s*$", re.IGNORECASE)


def builtin_domain_id(domain: str) -> str | None:
    """The canonical id (``"I"``, ``"II"``, ``"III"``) that ``domain`` names, or None.

    Accepts the id in any case, optionally prefixed by ``domain`` (``"DomainII"``, ``"domain_ii"``,
    ``"Domain III"``).
    """
    match = _ID_PATTERN.match(domain)
    return match.group(1).upper() if match else None


def _canonical(domain: str) -> str:
    ident = builtin_domain_id(domain)
    if ident is None:
        raise ValueError(
            f"unknown built-in domain {domain!r}; valid ones: {', '.join(BUILTIN_DOMAINS)} "
            f"(case-insensitive, optionally written 'DomainII' or 'domain_II')"
        )
    return ident


def builtin_map_path(domain: str) -> Path:
    """Path of the JSON file of a built-in domain; unknown ids raise ValueError."""
    return _DATA_DIR / f"domain_{_canonical(domain)}.json"


@lru_cache(maxsize=32)
def _load_builtin(ident: str, config: Config | None) -> MapSpec:
    return load_map(_DATA_DIR / f"domain_{ident}.json", config)


def builtin_map(domain: str, config: Config | None = None) -> MapSpec:
    """A built-in domain, loaded and validated (against ``config``, default ``Config()``)."""
    return _load_builtin(_canonical(domain), config)


def resolve_map(name_or_path: str | os.PathLike[str], config: Config | None = None) -> MapSpec:
    """A built-in domain id (see :func:`builtin_map`) or the path of a map file (``load_map``)."""
    if isinstance(name_or_path, str):
        ident = builtin_domain_id(name_or_path)
        if ident is not None:
            return _load_builtin(ident, config)
    path = Path(name_or_path)
    if not path.exists():
        raise ValueError(
            f"{str(name_or_path)!r} is neither a built-in domain ({', '.join(BUILTIN_DOMAINS)}) "
            f"nor an existing map file"
        )
    return load_map(path, config)
