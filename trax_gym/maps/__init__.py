"""Grid maps (ROS map_server format) and global paths of checkpoints."""

from trax_gym.maps.grid_map import FREE, OCCUPIED, UNKNOWN, GridMap
from trax_gym.maps.map_server import load_map, save_map
from trax_gym.maps.path import Checkpoint, GlobalPath

__all__ = [
    "FREE",
    "OCCUPIED",
    "UNKNOWN",
    "Checkpoint",
    "GlobalPath",
    "GridMap",
    "load_map",
    "save_map",
]
