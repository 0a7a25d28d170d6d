"""On-disk cache of precomputed geometry, keyed by the map's content and the discretisation.

A cached file is trusted only if its key and its checksum match; anything else (truncated,
corrupted, from another version) is rebuilt and replaced atomically.
"""

from __future__ import annotations

import hashlib
import json
import os
import tempfile
import zipfile
from collections import OrderedDict
from pathlib import Path

import numpy as np

from guide_env.config import Config
from guide_env.geometry.tables import Geometry, build_geometry, geometry_key
from guide_env.maps.model import MapSpec
from guide_env.paths import cache_dir

_SCALARS = ("cell_size", "rmax", "nx", "ny")
KEPT = 64  # geometries kept in memory (10-30 MB each for a building of the paper's size)
_KEPT: OrderedDict[Path, Geometry] = OrderedDict()  # by cache file: read from it, or written


def _checksum(arrays: dict[str, np.ndarray]) -> str:
    h = hashlib.sha256()
    for name in sorted(arrays):
        a = np.ascontiguousarray(arrays[name])
        h.update(name.encode())
        h.update(str(a.dtype).encode())
        h.update(str(a.shape).encode())
        h.update(a.tobytes())
    return h.hexdigest()


def save_geometry(geom: Geometry, path: Path) -> None:
    arrays = geom.arrays()
    meta = {
        "key": geom.key,
        "checksum": _checksum(arrays),
        **{name: getattr(geom, name) for name in _SCALARS},
    }
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as fh:
            np.savez(
                fh, __meta__=np.frombuffer(json.dumps(meta).encode(), dtype=np.uint8), **arrays
            )
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def load_geometry(path: Path, key: str) -> Geometry | None:
    """The cached geometry at ``path`` if it is intact and has ``key``; otherwise None."""
    try:
        with np.load(path, allow_pickle=False) as data:
            meta = json.loads(bytes(data["__meta__"]).decode())
            arrays = {name: data[name] for name in data.files if name != "__meta__"}
    except (OSError, ValueError, KeyError, EOFError, zipfile.BadZipFile, json.JSONDecodeError):
        return None
    if meta.get("key") != key or meta.get("checksum") != _checksum(arrays):
        return None
    try:
        return Geometry(**arrays, **{n: meta[n] for n in _SCALARS}, key=key)
    except TypeError:
        return None


def geometry_path(spec: MapSpec, config: Config) -> Path:
    """Where the map's geometry for ``config`` is cached on disk."""
    return cache_dir() / f"geometry-{geometry_key(spec, config)}.npz"


def get_geometry(spec: MapSpec, config: Config, use_cache: bool = True) -> Geometry:
    """The map's geometry, from the cache when a valid entry exists, else built (and cached).
    The last :data:`KEPT` geometries a process read are kept in its memory too and shared
    (nothing writes to a geometry), so environments over a pool of maps, or many of one map
    in a process, read each once."""
    key = geometry_key(spec, config)
    path = cache_dir() / f"geometry-{key}.npz"
    if not use_cache:
        return build_geometry(spec, config)
    if path in _KEPT:
        _KEPT.move_to_end(path)
        return _KEPT[path]
    geom = load_geometry(path, key)
    if geom is None:
        geom = build_geometry(spec, config)
        save_geometry(geom, path)
    _KEPT[path] = geom
    while len(_KEPT) > KEPT:
        _KEPT.popitem(last=False)
    return geom
