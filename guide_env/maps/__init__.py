"""Map format: loading, validation, ROS occupancy import and the built-in domains."""

from guide_env.maps.builtin import BUILTIN_DOMAINS, builtin_map, builtin_map_path
from guide_env.maps.loading import load_map
from guide_env.maps.model import Destination, Entrance, MapError, MapSpec, entry_point
from guide_env.maps.parsing import map_from_dict
from guide_env.maps.saving import save_map
from guide_env.maps.validation import validate

__all__ = [
    "BUILTIN_DOMAINS",
    "Destination",
    "Entrance",
    "MapError",
    "MapSpec",
    "builtin_map",
    "builtin_map_path",
    "entry_point",
    "load_map",
    "map_from_dict",
    "save_map",
    "validate",
]
