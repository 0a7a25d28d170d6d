"""Per-map precompute: visibility, labelling and shortest-path tables, cached on disk."""

from guide_env.geometry.cache import cache_dir, geometry_path, get_geometry
from guide_env.geometry.tables import Geometry, build_geometry, geometry_key

__all__ = [
    "Geometry",
    "build_geometry",
    "cache_dir",
    "geometry_key",
    "geometry_path",
    "get_geometry",
]
