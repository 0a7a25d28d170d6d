"""The geometry cache: reused when intact, rebuilt (never trusted) when corrupt or stale."""

from __future__ import annotations

import numpy as np
import pytest
from scenarios import CROSSING

from guide_env.geometry import cache as cache_mod
from guide_env.geometry import geometry_key, get_geometry
from guide_env.maps import map_from_dict


@pytest.fixture()
def isolated_cache(tmp_path, monkeypatch):
    monkeypatch.setenv("GUIDEINIT_CACHE", str(tmp_path))
    monkeypatch.setattr(cache_mod, "_KEPT", type(cache_mod._KEPT)())
    return tmp_path


def _new_process():
    """What a later process sees: the disk cache only, not this one's geometries in memory."""
    cache_mod._KEPT.clear()


@pytest.fixture()
def counting_builds(monkeypatch):
    calls = []
    real = cache_mod.build_geometry

    def build(spec, config):
        calls.append(spec.name)
        return real(spec, config)

    monkeypatch.setattr(cache_mod, "build_geometry", build)
    return calls


def _cached_file(isolated_cache):
    files = list(isolated_cache.glob("geometry-*.npz"))
    assert len(files) == 1
    return files[0]


def _same(a, b):
    for name, arr in a.arrays().items():
        np.testing.assert_array_equal(arr, b.arrays()[name], err_msg=name)


def test_second_request_is_served_from_disk(crossing, config, isolated_cache, counting_builds):
    first = get_geometry(crossing, config)
    _new_process()
    second = get_geometry(crossing, config)
    assert counting_builds == [crossing.name]
    assert second is not first
    _same(first, second)
    assert second.key == geometry_key(crossing, config)


def test_a_process_keeps_the_geometries_it_read(
    crossing, config, isolated_cache, counting_builds, monkeypatch
):
    first = get_geometry(crossing, config)
    assert get_geometry(crossing, config) is first  # from memory, not read again
    monkeypatch.setattr(cache_mod, "KEPT", 1)
    other = map_from_dict(dict(CROSSING, destinations=[*CROSSING["destinations"][:2]]), "<o>")
    get_geometry(other, config)  # pushes the first out of memory
    again = get_geometry(crossing, config)
    assert again is not first and len(counting_builds) == 2  # read from disk, not built
    _same(first, again)
    assert list(cache_mod._KEPT.values()) == [again]


@pytest.mark.parametrize("damage", ["truncate", "flip bytes", "garbage", "empty"])
def test_corrupted_cache_is_rebuilt(crossing, config, isolated_cache, counting_builds, damage):
    good = get_geometry(crossing, config)
    path = _cached_file(isolated_cache)
    data = path.read_bytes()
    if damage == "truncate":
        path.write_bytes(data[: len(data) // 2])
    elif damage == "flip bytes":
        mid = len(data) // 2
        path.write_bytes(
            data[:mid] + bytes(b ^ 0xFF for b in data[mid : mid + 64]) + data[mid + 64 :]
        )
    elif damage == "garbage":
        path.write_bytes(b"not a cache file")
    else:
        path.write_bytes(b"")
    _new_process()
    rebuilt = get_geometry(crossing, config)
    assert len(counting_builds) == 2
    _same(good, rebuilt)
    _new_process()
    again = get_geometry(crossing, config)  # the rebuilt file replaced the damaged one
    assert len(counting_builds) == 2
    _same(good, again)


def test_tampered_array_fails_the_checksum(crossing, config, isolated_cache, counting_builds):
    get_geometry(crossing, config)
    path = _cached_file(isolated_cache)
    with np.load(path) as data:
        arrays = {k: data[k] for k in data.files}
    arrays["vis"] = arrays["vis"] * 1.01
    np.savez(path, **arrays)
    _new_process()
    get_geometry(crossing, config)
    assert len(counting_builds) == 2


def test_stale_entry_for_another_map_is_not_used(crossing, config, isolated_cache, counting_builds):
    """A file under this map's name but holding another map's tables is rejected by its key."""
    get_geometry(crossing, config)
    path = _cached_file(isolated_cache)
    moved = dict(CROSSING, destinations=[*CROSSING["destinations"][:2]])
    other = map_from_dict(moved, "<other>")
    get_geometry(other, config)
    other_path = isolated_cache / f"geometry-{geometry_key(other, config)}.npz"
    path.write_bytes(other_path.read_bytes())
    _new_process()
    geom = get_geometry(crossing, config)
    assert len(counting_builds) == 3
    assert geom.n_destinations == 3


def test_discretisation_is_part_of_the_key(crossing, config):
    assert geometry_key(crossing, config) != geometry_key(crossing, config.replace(cell_size=0.05))
    assert geometry_key(crossing, config) == geometry_key(crossing, config.replace(inflow=0.1))


def test_writes_are_atomic(crossing, config, isolated_cache):
    get_geometry(crossing, config)
    assert [p.suffix for p in isolated_cache.iterdir()] == [".npz"]
