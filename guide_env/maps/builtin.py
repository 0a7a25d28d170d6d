"""The built-in domains I-III (after the paper's Fig. 3), by their ids ``"I"``, ``"II"``, ``"III"``.

The files live in ``guide_env/maps/data/domain_<id>.json``; docs/DOMAINS.md describes each one
and how it was calibrated against docs/MODEL.md section 1.
"""

from __future__ import annotations

from functools import lru_cache
from pathlib import Path

from guide_env.config import Config
from guide_env.maps.loading import load_map
from guide_env.maps.model import MapSpec

BUILTIN_DOMAINS: tuple[str, ...] = ("I", "II", "III")
# Unguided travel times in the paper's Table I discussion: (mean lo, mean hi, std lo, std hi) [s]
UNGUIDED_ROWS = {"I": (38, 45, 34, 40), "II": (53, 91, 56, 150), "III": (53, 70, 53, 84)}

_DATA_DIR = Path(__file__).resolve().parent / "data"


def _canonical(domain: str) -> str:
    if domain not in BUILTIN_DOMAINS:
        raise ValueError(
            f"unknown built-in domain {domain!r}; valid ones: {', '.join(BUILTIN_DOMAINS)} "
            "(guide_env.domain.parse_domain also reads 'ii', 'DomainII' or 'domain_II')"
        )
    return domain


def builtin_map_path(domain: str) -> Path:
    """Path of the JSON file of a built-in domain; unknown ids raise ValueError."""
    return _DATA_DIR / f"domain_{_canonical(domain)}.json"


@lru_cache(maxsize=32)
def _load_builtin(ident: str, config: Config | None) -> MapSpec:
    return load_map(_DATA_DIR / f"domain_{ident}.json", config)


def builtin_map(domain: str, config: Config | None = None) -> MapSpec:
    """A built-in domain, loaded and validated (against ``config``, default ``Config()``)."""
    return _load_builtin(_canonical(domain), config)
