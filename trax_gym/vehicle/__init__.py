"""The vehicle profile: every number that describes one chair, loaded from YAML."""

from trax_gym.vehicle.profile import (
    Geometry,
    LaserSpec,
    Rates,
    Truth,
    VehicleProfile,
    Wheels,
    available_profiles,
    load_profile,
)

__all__ = [
    "Geometry",
    "LaserSpec",
    "Rates",
    "Truth",
    "VehicleProfile",
    "Wheels",
    "available_profiles",
    "load_profile",
]
