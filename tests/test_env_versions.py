"""Versions of the env ids: ``-v0`` runs exactly the first release's episodes (stored records),
``-v1`` the paper's accounting of robot time, and each version's fields reach every adapter."""

from __future__ import annotations

import json
import warnings

import gymnasium as gym
import pytest
from env_records import RECORDS, all_digests
from scenarios import TWO_ROOMS

import guide_env
from guide_env.config import Config
from guide_env.maps import map_from_dict, save_map
from guide_env.versions import LATEST, VERSIONS, check_version, env_id, version_fields, version_of


@pytest.fixture(scope="module")
def map_file(tmp_path_factory: pytest.TempPathFactory) -> str:
    path = tmp_path_factory.mktemp("maps") / "two_rooms.json"
    save_map(map_from_dict(TWO_ROOMS, "<two rooms>"), path)
    return str(path)


# Report columns added since the records were written, each at a value a -v0 episode has
# (their features are off there: no refusals, no driving, the lump-sum switch's 20 s or no
# switch that got there): a new column is not a changed episode.
ADDED_SINCE = {
    "refused_offers": (0,),
    "distance_driven": (0.0,),
    "approach_time_median": (0.0, 20.0),
    "approach_time_p90": (0.0, 20.0),
    "share_in_sight": (1.0,),
}


def test_v0_episodes_are_the_stored_ones(map_file):
    stored = json.loads(RECORDS.read_text())
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DeprecationWarning)  # "-v0 is out of date"
        now = all_digests(map_file)
    assert now.keys() == stored.keys()
    for name in stored:
        if "metrics" in now[name]:
            metrics = dict(now[name]["metrics"])
            for key, off in ADDED_SINCE.items():
                assert metrics.pop(key) in off, f"the -v0 episode {name!r} has {key} on"
            now[name] = {**now[name], "metrics": metrics}
        assert now[name] == stored[name], f"the -v0 episode {name!r} changed"


def test_v1_is_the_newest_and_the_default():
    assert LATEST == "v1" == list(VERSIONS)[-1]
    assert version_of(Config()) == "v1"
    assert Config().robot_occupancy == "switch"
    assert version_of(Config(robot_occupancy="switch_and_guide")) == "v0"


@pytest.mark.parametrize("version", list(VERSIONS))
def test_every_id_runs_its_versions_fields(version, map_file):
    for name in ("DomainII", "Custom", "Procedural"):
        kwargs = {"domain": map_file} if name == "Custom" else {}
        if name == "Procedural":
            kwargs = {"pool": 1}
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", DeprecationWarning)
            env = gym.make(env_id(name, version), duration=30.0, **kwargs)
        assert version_of(env.unwrapped.config) == version, name
        env.close()


def test_an_old_id_says_a_newer_version_exists():
    with pytest.warns(DeprecationWarning, match="out of date"):
        gym.make("GuideInit-DomainI-v0", duration=30.0).close()


def test_vector_and_pettingzoo_envs_follow_the_version():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DeprecationWarning)
        envs = gym.make_vec("GuideInit-DomainII-v0", num_envs=2, duration=30.0)
    assert {version_of(w.config) for w in envs.unwrapped.worlds} == {"v0"}
    envs.close()
    old = guide_env.parallel_env(domain="II", version="v0", duration=30.0)
    assert version_of(old.config) == "v0" and old.metadata["name"] == "guide_init_v0"
    new = guide_env.parallel_env(domain="II", duration=30.0)
    assert version_of(new.config) == "v1" and new.metadata["name"] == "guide_init_v1"
    # a field given beside a version overrides the version's
    mixed = guide_env.parallel_env(domain="II", version="v0", robot_occupancy="switch")
    assert mixed.config.robot_occupancy == "switch"


def test_bad_versions_and_names_are_refused():
    with pytest.raises(ValueError, match=r"v0, v1.*'v7'"):
        check_version("v7")
    with pytest.raises(ValueError, match="env version"):
        guide_env.parallel_env(domain="II", version="1")
    with pytest.raises(ValueError, match="env name"):
        env_id("DomainIV")
    assert version_fields("v0") == {"robot_occupancy": "switch_and_guide"}
    version_fields("v0")["robot_occupancy"] = "x"  # a copy: the table stays
    assert VERSIONS["v0"]["robot_occupancy"] == "switch_and_guide"


def test_the_command_lines_run_the_version_they_are_told():
    from agents.settings import TrainSettings
    from harness import replay
    from harness.cli import check_world

    old = check_world("v0", inflow=0.1)
    assert (old.robot_occupancy, old.inflow) == ("switch_and_guide", 0.1)
    assert check_world().robot_occupancy == "switch"
    assert TrainSettings(domain="II", world=old).env_id() == "GuideInit-DomainII-v0"
    assert TrainSettings(domain="procedural:rooms").env_id() == "GuideInit-Procedural-v1"
    assert TrainSettings(domain="my_map.json", world=old).env_id() == "GuideInit-Custom-v0"
    assert replay.parse_args(["--env-version", "v0"]).env_version == "v0"
    assert replay.parse_args([]).env_version == LATEST
