"""Vehicle profile: frozen dataclasses for every number that describes one chair.

A profile has two kinds of numbers:

- *nominal* ones, which the robot believes (geometry, nominal wheel radii, the identified speed and
  steering models) and which odometry and the planner use;
- the simulator's *truth* (section ``truth``) and the unknown controller's randomness, which may
  differ from them — that is what makes calibration and robust planning meaningful.

Profiles are YAML files; ``trax`` (the thesis's chair, with documented assumptions where the thesis
gives no number) and ``ideal`` (every error source off) ship with the package. Unknown keys are
rejected, and every value is checked on construction.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np

from trax_gym.config import (
    ConfigError,
    check,
    check_finite,
    from_mapping,
    load_yaml,
    merge,
    save_yaml,
    to_mapping,
)
from trax_gym.models.controller import Acceleration, SpeedSpread, TurnSlowdown
from trax_gym.models.speed import SpeedModel
from trax_gym.models.steering import SteeringModel


@dataclass(frozen=True)
class Geometry:
    """Chassis geometry; body frame at the middle of the rear axle, x forward, y left."""

    wheelbase: float
    """L: rear axle to the (virtual) front wheel [m]."""
    track: float
    """B: distance between the rear wheels [m] (the thesis's "wheel base", eq. (2.5))."""
    length: float
    """Footprint length [m]."""
    width: float
    """Footprint width [m]."""
    rear_overhang: float
    """Rear edge of the footprint to the rear axle [m]."""
    laser_x: float
    """Laser mount ahead of the rear axle [m]."""
    laser_y: float
    """Laser mount left of the centre line [m]."""
    laser_yaw: float
    """Laser mount yaw relative to the chassis [rad]."""

    def __post_init__(self) -> None:
        for name in ("wheelbase", "track", "length", "width"):
            check_finite(name, getattr(self, name), positive=True)
        check_finite("rear_overhang", self.rear_overhang, nonneg=True)
        check(
            self.rear_overhang < self.length,
            "rear_overhang",
            self.rear_overhang,
            "must be < length",
        )
        for name in ("laser_x", "laser_y", "laser_yaw"):
            check_finite(name, getattr(self, name))

    @property
    def corners(self) -> np.ndarray:
        """Footprint corners in the body frame [4, 2] [m], counter-clockwise from rear right."""
        x0, x1 = -self.rear_overhang, self.length - self.rear_overhang
        w = 0.5 * self.width
        return np.array([[x0, -w], [x1, -w], [x1, w], [x0, w]])

    @property
    def front(self) -> float:
        """Front edge ahead of the rear axle [m]."""
        return self.length - self.rear_overhang


@dataclass(frozen=True)
class Wheels:
    """Nominal drive wheels and encoders (what odometry assumes)."""

    radius_right: float
    """Nominal right wheel radius r_r [m]."""
    radius_left: float
    """Nominal left wheel radius r_l [m]."""
    gear_ratio: float
    """Motor revolutions per wheel revolution [-]."""
    counts_per_rev: float
    """Encoder counts per motor revolution [-]."""

    def __post_init__(self) -> None:
        for name in ("radius_right", "radius_left", "gear_ratio", "counts_per_rev"):
            check_finite(name, getattr(self, name), positive=True)

    @property
    def rad_per_count(self) -> float:
        """The thesis's n in (2.1)–(2.2): wheel rotation per encoder count [rad]."""
        return 2.0 * math.pi / (self.gear_ratio * self.counts_per_rev)


@dataclass(frozen=True)
class Truth:
    """How the simulated chair differs from its nominal description (systematic errors, slip)."""

    radius_right_scale: float
    """True right radius / nominal [-]."""
    radius_left_scale: float
    """True left radius / nominal [-]."""
    track_scale: float
    """True effective track B / nominal [-]."""
    slip_std: float
    """Relative std of wheel slip per encoder sample [-]; 0 = rolling without slip."""

    def __post_init__(self) -> None:
        for name in ("radius_right_scale", "radius_left_scale", "track_scale"):
            check_finite(name, getattr(self, name), positive=True)
        check_finite("slip_std", self.slip_std, nonneg=True)


MAX_BEAMS = 4096
"""Most laser beams per scan [-] (the thesis's SICK gives 181; scans cost memory and time per
beam at every control period)."""


@dataclass(frozen=True)
class LaserSpec:
    """The front laser scanner (a SICK unit in the thesis, §1.4)."""

    beams: int
    """Number of ranges per scan [-] (thesis: 181)."""
    fov: float
    """Field of view [rad], beams evenly spread over [−fov/2, fov/2] (thesis: π)."""
    max_range: float
    """Largest range reported; no return reads as max_range [m]."""
    range_noise_std: float
    """Std of Gaussian range noise [m]."""
    phantom_probability: float
    """Chance per beam per scan of a phantom return (reflections, §1.4) [-]."""

    def __post_init__(self) -> None:
        check(isinstance(self.beams, int) and self.beams >= 2, "beams", self.beams, "must be >= 2")
        check(self.beams <= MAX_BEAMS, "beams", self.beams, f"over the limit of {MAX_BEAMS}")
        check_finite("fov", self.fov, positive=True)
        check(self.fov <= 2 * math.pi, "fov", self.fov, "must be <= 2π")
        check_finite("max_range", self.max_range, positive=True)
        check_finite("range_noise_std", self.range_noise_std, nonneg=True)
        check_finite("phantom_probability", self.phantom_probability, nonneg=True)
        check(
            self.phantom_probability <= 1,
            "phantom_probability",
            self.phantom_probability,
            "must be <= 1",
        )

    @property
    def angles(self) -> np.ndarray:
        """Beam angles relative to the laser's axis [rad], right to left."""
        return np.linspace(-0.5 * self.fov, 0.5 * self.fov, self.beams)


@dataclass(frozen=True)
class Rates:
    """Control, physics and encoder rates; the faster must be whole multiples of the slower."""

    control_hz: float
    """Controls applied and sensor frames returned [Hz]."""
    physics_hz: float
    """pymunk steps [Hz]."""
    encoder_hz: float
    """Encoder sampling and odometry integration [Hz] (thesis: 250)."""

    def __post_init__(self) -> None:
        for name in ("control_hz", "physics_hz", "encoder_hz"):
            check_finite(name, getattr(self, name), positive=True)
        for fast, slow in (("physics_hz", "control_hz"), ("encoder_hz", "physics_hz")):
            ratio = getattr(self, fast) / getattr(self, slow)
            check(
                ratio >= 1 and abs(ratio - round(ratio)) < 1e-9,
                fast,
                getattr(self, fast),
                f"must be a whole multiple of {slow} ({getattr(self, slow)})",
            )

    @property
    def physics_substeps(self) -> int:
        """Physics steps per control period."""
        return round(self.physics_hz / self.control_hz)

    @property
    def encoder_substeps(self) -> int:
        """Encoder samples per physics step."""
        return round(self.encoder_hz / self.physics_hz)


@dataclass(frozen=True)
class VehicleProfile:
    """Everything that describes one chair; see the module docstring."""

    name: str
    description: str
    geometry: Geometry
    wheels: Wheels
    truth: Truth
    speed: SpeedModel
    acceleration: Acceleration
    speed_spread: SpeedSpread
    turn_slowdown: TurnSlowdown
    steering: SteeringModel
    laser: LaserSpec
    rates: Rates

    @classmethod
    def from_mapping(cls, data: dict[str, Any], *, source: str | Path = "") -> VehicleProfile:
        """Build from plain data; errors name ``source``, the field and the value."""
        return from_mapping(cls, data, source=source)

    @classmethod
    def from_yaml(cls, path: str | Path) -> VehicleProfile:
        """Load a profile file."""
        return cls.from_mapping(load_yaml(path), source=path)

    def to_mapping(self) -> dict[str, Any]:
        """Plain data, as written by :meth:`to_yaml`."""
        return to_mapping(self)

    def to_yaml(self, path: str | Path) -> None:
        """Save the profile; :meth:`from_yaml` reads it back equal."""
        from trax_gym import __version__

        header = f"trax-gym vehicle profile '{self.name}', written by trax-gym {__version__}"
        save_yaml(self.to_mapping(), path, header=header)

    def with_overrides(
        self, overrides: dict[str, Any], *, source: str | Path = ""
    ) -> VehicleProfile:
        """A copy with some values replaced, e.g. ``{"truth": {"slip_std": 0.01}}``."""
        try:
            data = merge(to_mapping(self, complete=True), overrides)
        except ConfigError as exc:
            raise exc.located(source=source) from None
        return VehicleProfile.from_mapping(data, source=source)


_PROFILES = "profiles"


def available_profiles() -> list[str]:
    """Names of the profiles shipped with the package."""
    folder = resources.files("trax_gym.vehicle").joinpath(_PROFILES)
    return sorted(
        p.name.removesuffix(".yaml") for p in folder.iterdir() if p.name.endswith(".yaml")
    )


def load_profile(name_or_path: str | Path = "trax") -> VehicleProfile:
    """A shipped profile by name (``trax``, ``ideal``) or any profile file by path."""
    text = str(name_or_path)
    if text.endswith((".yaml", ".yml")) or Path(text).exists():
        return VehicleProfile.from_yaml(text)
    names = available_profiles()
    if text not in names:
        raise ConfigError(f"unknown vehicle profile; shipped profiles are {names}", value=text)
    path = resources.files("trax_gym.vehicle").joinpath(_PROFILES, f"{text}.yaml")
    with resources.as_file(path) as p:
        return VehicleProfile.from_yaml(p)
