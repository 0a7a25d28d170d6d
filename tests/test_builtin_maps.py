"""The built-in domains I-III: they load, validate, have the shape and calibration of
docs/MODEL.md section 1."""

from __future__ import annotations

import json

import numpy as np
import pytest

from guide_env.config import Config
from guide_env.crowd.population import sample_arrivals, unguided_travel_times
from guide_env.geometry import get_geometry
from guide_env.maps import (
    BUILTIN_DOMAINS,
    MapSpec,
    builtin_map,
    builtin_map_path,
    load_map,
    validate,
)

# docs/MODEL.md section 1: unguided travel time (mean, std) targets, in seconds.
TARGETS = {
    "I": ((38.0, 45.0), (34.0, 40.0)),
    "II": ((53.0, 91.0), (56.0, 150.0)),
    "III": ((53.0, 70.0), (53.0, 84.0)),
}
CALIBRATION_SEED = 2024
CALIBRATION_COUNT = 4000


def test_builtin_ids() -> None:
    assert BUILTIN_DOMAINS == ("I", "II", "III")
    assert set(TARGETS) == set(BUILTIN_DOMAINS)


@pytest.mark.parametrize("domain", BUILTIN_DOMAINS)
def test_builtin_loads_and_validates(domain: str) -> None:
    spec = builtin_map(domain)
    assert isinstance(spec, MapSpec)
    validate(spec, Config())
    assert 2 <= len(spec.entrances) <= 3
    assert 4 <= len(spec.destinations) <= 8
    assert spec.robot_home is not None
    assert spec.name.startswith(f"Domain {domain}:")
    path = builtin_map_path(domain)
    assert path.name == f"domain_{domain}.json"
    assert path.parent.name == "data" and path.parent.parent.name == "maps"
    assert load_map(path).content_hash() == spec.content_hash()
    data = json.loads(path.read_text(encoding="utf-8"))
    assert data["format"] == "guideinit-map/1"
    assert data["description"]


@pytest.mark.parametrize("text", ["IV", "ii", "DomainII", "", "maps/domain_I.json"])
def test_builtin_maps_take_canonical_ids_only(text: str) -> None:
    """Spellings are read by guide_env.domain.parse_domain, once, where a user names a domain."""
    with pytest.raises(ValueError, match="I, II, III"):
        builtin_map(text)
    with pytest.raises(ValueError, match="I, II, III"):
        builtin_map_path(text)


def test_builtin_maps_differ() -> None:
    hashes = {builtin_map(d).content_hash() for d in BUILTIN_DOMAINS}
    assert len(hashes) == len(BUILTIN_DOMAINS)


@pytest.mark.slow
@pytest.mark.parametrize("domain", BUILTIN_DOMAINS)
def test_unguided_travel_time_calibration(domain: str) -> None:
    """docs/MODEL.md section 1: with no robot, the pedestrian model lands in the domain's row
    (censored pedestrians count at the give-up time)."""
    config = Config()
    geometry = get_geometry(builtin_map(domain), config)
    arrivals = sample_arrivals(geometry, config, CALIBRATION_SEED, count=CALIBRATION_COUNT)
    times, censored = unguided_travel_times(geometry, config, arrivals)
    assert times.shape == (CALIBRATION_COUNT,)
    assert np.all(times[censored] == config.max_travel_time)
    (mean_lo, mean_hi), (std_lo, std_hi) = TARGETS[domain]
    mean, std = float(times.mean()), float(times.std())
    assert mean_lo <= mean <= mean_hi, f"domain {domain}: mean {mean:.1f} s"
    assert std_lo <= std <= std_hi, f"domain {domain}: std {std:.1f} s"
