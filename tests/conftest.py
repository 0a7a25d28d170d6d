"""Shared scenarios: small maps built with the map format, and their geometry."""

from __future__ import annotations

import os

import pytest
from scenarios import CROSSING, TWO_ROOMS

from guide_env.config import Config
from guide_env.geometry import Geometry, get_geometry
from guide_env.maps import MapSpec, map_from_dict

# render_mode="human" windows (pygame) draw off-screen: tests need no display
os.environ.setdefault("SDL_VIDEODRIVER", "dummy")


@pytest.fixture(scope="session")
def config() -> Config:
    return Config()


@pytest.fixture(scope="session")
def two_rooms() -> MapSpec:
    return map_from_dict(TWO_ROOMS, "<two rooms>")


@pytest.fixture(scope="session")
def crossing() -> MapSpec:
    return map_from_dict(CROSSING, "<crossing>")


@pytest.fixture(scope="session")
def two_rooms_geometry(two_rooms: MapSpec, config: Config) -> Geometry:
    return get_geometry(two_rooms, config)


@pytest.fixture(scope="session")
def crossing_geometry(crossing: MapSpec, config: Config) -> Geometry:
    return get_geometry(crossing, config)
