"""Map format: loading, validation, ROS occupancy import and the built-in domains."""

from guide_env.maps.loader import load_map, map_from_dict, save_map, validate
from guide_env.maps.model import Destination, Entrance, MapError, MapSpec, entry_point

__all__ = [
    "Destination",
    "Entrance",
    "MapError",
    "MapSpec",
    "entry_point",
    "load_map",
    "map_from_dict",
    "save_map",
    "validate",
]
