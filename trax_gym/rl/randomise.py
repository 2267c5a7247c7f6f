"""Domain randomisation for training: a different chair every episode, within what is uncertain.

A policy trained on one simulated chair learns that chair's constants. The real Trax differs
from the profile in exactly the places the thesis could not pin down, so for training each
episode draws its own chair from the ranges of :class:`Randomisation` (the hyper-parameter
file's ``randomise:`` section), uniformly in each [low, high], from the episode's reset seed:

====================  ==========  ================================================================
field                 applies to  why this range
====================  ==========  ================================================================
speed_gain            K           factor on the steady speed V(u1) = exp(A1 + A2 u1) (A1 += ln K),
                                  on top of the per-drive factor: the thesis saw ≥ 0.12 m/s
                                  between drives at large u1 (§4.2.1, the profile's ±7 %), and the
                                  text gives no A1, A2 (assumed values, fitted to three speeds);
                                  identified on the documented unknown chair, V(0.15) came out
                                  16 % below the profile's. [0.85, 1.15]
time_constant         T           the speed's first-order time constant τ [s] of the episode;
                                  the profile draws it per drive in [0.4, 0.9], identification
                                  on nine drives returned [0.18, 1.11] (docs/calibration.md).
                                  [0.2, 1.1]
ramp_rate             ramp        the linear phase's acceleration [m/s²] (profile [0.6, 1.0],
                                  identified [0.57, 0.71]). [0.5, 1.1]
lock_scale            tansig      factor on each side's tansig (4.5) (C1 and C4 scaled, C2, C3
                                  kept: the curve keeps its zero at the dead-band edge and its
                                  saturation point, and full lock scales), drawn per side; the
                                  locks are assumed (0.55 / 0.60 rad). [0.85, 1.05]
u1_coupling           coupling    k of the u1 cross-coupling (assumed 2; identified 3 on the
                                  unknown chair). [1.0, 3.0]
steering_delay        delay       u2 to the wheels starting to move [s] (assumed 0.2; the
                                  identified chairs of docs/calibration.md span 0.10–0.35).
                                  [0.1, 0.35]
slew_rate             slew        the front wheels' rate [rad/s] (assumed 0.8; identified
                                  chairs 0.55–1.3). [0.55, 1.3]
drift_std             drift       straight-line drift [rad] (assumed 0.01, identified 0.012).
                                  [0.005, 0.02]
max_drop              slow-down   speed lost at full lock (assumed 0.35; identified chairs
                                  0.22–0.45). [0.2, 0.45]
turn_delay            delay       u2 to the slow-down [s], the episode's value (profile [0.2,
                                  0.7] per drive; identified [0.09, 0.89]). [0.1, 0.9]
range_noise_std       laser       range noise [m] (assumed 0.01: SICK's ±15 mm band, doubled for
                                  dark or slanted surfaces). [0.005, 0.03]
phantom_probability   laser       reflections per beam and scan (assumed 0.001). [0, 0.003]
dropout_probability   laser       beams without an echo (glass, black or glossy surfaces): they
                                  read the maximum range; not in the profile. [0, 0.02]
radius_scale          odometry    true/nominal wheel radius, per wheel: within the calibration's
                                  residual (the thesis: 0.15 m after a 64 m loop, 0.23 %, §3.2.5).
                                  [0.998, 1.002]
track_scale           odometry    true/nominal track (the profile's residual 1.002). [0.995, 1.005]
====================  ==========  ================================================================

The per-drive draws of the profile (speed factor, per-drive acceleration, drift) still happen on
top, from the chair's own seed. The geometry (footprint, wheelbase, laser mount) is never
randomised: the world is built for it. Randomisation is off unless ``enabled``; the benchmark never
randomises (it builds plain TraxEnvs).

:class:`DomainRandomisation` wraps a TraxEnv on the simulator; at each reset it draws from a
generator seeded by the reset's seed (a stream of its own, so the chair's draws are those of the
unwrapped env) and reports the draw in ``info["randomised"]``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields, replace
from typing import Any

import gymnasium as gym
import numpy as np

from trax_gym.config import ConfigError, check
from trax_gym.vehicle.profile import VehicleProfile

STREAM = 0x7A4D
"""Second word of the generator's seed: the draws are their own stream of the reset seed."""


def _interval(name: str, value: tuple[float, float], lo: float, hi: float) -> None:
    a, b = value
    for v in (a, b):
        if not math.isfinite(v):
            raise ConfigError("must be finite", field=name, value=list(value))
    check(a <= b, name, list(value), "must be [low, high] with low <= high")
    check(lo <= a and b <= hi, name, list(value), f"must lie within [{lo}, {hi}]")


@dataclass(frozen=True)
class Randomisation:
    """Ranges of the per-episode chair (see the module docstring for each range's source)."""

    enabled: bool = False
    """Whether training episodes draw a chair (off: the profile as it is)."""
    speed_gain: tuple[float, float] = (0.85, 1.15)
    time_constant: tuple[float, float] = (0.2, 1.1)
    ramp_rate: tuple[float, float] = (0.5, 1.1)
    lock_scale: tuple[float, float] = (0.85, 1.05)
    u1_coupling: tuple[float, float] = (1.0, 3.0)
    steering_delay: tuple[float, float] = (0.1, 0.35)
    slew_rate: tuple[float, float] = (0.55, 1.3)
    drift_std: tuple[float, float] = (0.005, 0.02)
    max_drop: tuple[float, float] = (0.2, 0.45)
    turn_delay: tuple[float, float] = (0.1, 0.9)
    range_noise_std: tuple[float, float] = (0.005, 0.03)
    phantom_probability: tuple[float, float] = (0.0, 0.003)
    dropout_probability: tuple[float, float] = (0.0, 0.02)
    radius_scale: tuple[float, float] = (0.998, 1.002)
    track_scale: tuple[float, float] = (0.995, 1.005)

    def __post_init__(self) -> None:
        check(isinstance(self.enabled, bool), "enabled", self.enabled, "must be true or false")
        for name, (lo, hi) in _BOUNDS.items():
            _interval(name, getattr(self, name), lo, hi)

    def draw(self, rng: np.random.Generator) -> dict[str, float]:
        """One episode's values, uniformly in each range, in field order (the left and right
        tansig and wheel scales are drawn separately)."""
        out: dict[str, float] = {}
        for name in _DRAWS:
            lo, hi = getattr(self, _RANGE_OF.get(name, name))
            out[name] = float(rng.uniform(lo, hi)) if hi > lo else float(lo)
        return out


_BOUNDS: dict[str, tuple[float, float]] = {
    "speed_gain": (0.5, 2.0),
    "time_constant": (0.0, 5.0),
    "ramp_rate": (1e-3, 20.0),
    "lock_scale": (0.3, 1.5),
    "u1_coupling": (0.0, 10.0),
    "steering_delay": (0.0, 2.0),
    "slew_rate": (1e-3, 20.0),
    "drift_std": (0.0, 0.2),
    "max_drop": (0.0, 0.95),
    "turn_delay": (0.0, 2.0),
    "range_noise_std": (0.0, 0.5),
    "phantom_probability": (0.0, 0.5),
    "dropout_probability": (0.0, 0.5),
    "radius_scale": (0.9, 1.1),
    "track_scale": (0.9, 1.1),
}
"""What each range must stay within to describe a chair at all."""
_RANGE_OF = {
    "lock_scale_right": "lock_scale",
    "lock_scale_left": "lock_scale",
    "radius_scale_right": "radius_scale",
    "radius_scale_left": "radius_scale",
}
_DRAWS = tuple(
    n
    for f in fields(Randomisation)
    if f.name != "enabled"
    for n in (
        (f"{f.name}_right", f"{f.name}_left")
        if f.name in ("lock_scale", "radius_scale")
        else (f.name,)
    )
)
"""The drawn values, in draw order."""


def randomised_profile(base: VehicleProfile, draw: dict[str, float]) -> VehicleProfile:
    """``base`` with one draw applied (geometry and rates unchanged)."""
    d = draw
    steer = base.steering
    right, left = steer.right, steer.left
    sr, sl = d["lock_scale_right"], d["lock_scale_left"]
    steering = replace(
        steer,
        right=replace(right, c1=right.c1 * sr, c4=right.c4 * sr),
        left=replace(left, c1=left.c1 * sl, c4=left.c4 * sl),
        u1_coupling=d["u1_coupling"],
        delay=d["steering_delay"],
        slew_rate=d["slew_rate"],
        drift_std=d["drift_std"],
    )
    t = base.truth
    return replace(
        base,
        speed=replace(base.speed, a1=base.speed.a1 + math.log(d["speed_gain"])),
        acceleration=replace(
            base.acceleration,
            time_constant=(d["time_constant"],) * 2,
            ramp_rate=(d["ramp_rate"],) * 2,
        ),
        turn_slowdown=replace(
            base.turn_slowdown, max_drop=d["max_drop"], delay=(d["turn_delay"],) * 2
        ),
        steering=steering,
        laser=replace(
            base.laser,
            range_noise_std=d["range_noise_std"],
            phantom_probability=d["phantom_probability"],
        ),
        truth=replace(
            t,
            radius_right_scale=t.radius_right_scale * d["radius_scale_right"],
            radius_left_scale=t.radius_left_scale * d["radius_scale_left"],
            track_scale=t.track_scale * d["track_scale"],
        ),
    )


def as_randomisation(value: Randomisation | dict[str, Any] | None) -> Randomisation:
    """A :class:`Randomisation` from itself, a mapping of its fields, or None (off)."""
    if value is None:
        return Randomisation()
    if isinstance(value, Randomisation):
        return value
    from trax_gym.config import from_mapping

    return from_mapping(Randomisation, dict(value), where="randomise")


class DomainRandomisation(gym.Wrapper, gym.utils.RecordConstructorArgs):
    """A TraxEnv on the simulator whose chair is drawn anew at every reset (see the module
    docstring); laser dropouts are applied to the observation's ranges."""

    def __init__(self, env: gym.Env, randomisation: Randomisation | dict[str, Any]):
        from trax_gym.chair import SimChair

        gym.utils.RecordConstructorArgs.__init__(self, randomisation=randomisation)
        gym.Wrapper.__init__(self, env)
        self.randomisation = as_randomisation(randomisation)
        chair = env.unwrapped.chair  # type: ignore[attr-defined]
        if not isinstance(chair, SimChair):
            raise TypeError("domain randomisation needs the simulator (a SimChair)")
        self.chair = chair
        self.base_profile = chair.profile
        self._max_range = float(self.base_profile.laser.max_range)
        self._rng: np.random.Generator | None = None
        self._dropout = 0.0
        self.current: dict[str, float] = {}
        """The draw of the current episode."""

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        if seed is not None:
            self._rng = np.random.default_rng([int(seed), STREAM])
        elif self._rng is None:
            self._rng = np.random.default_rng()
        if self.randomisation.enabled:
            self.current = self.randomisation.draw(self._rng)
            self.chair.use_profile(randomised_profile(self.base_profile, self.current))
            self._dropout = self.current["dropout_probability"]
        obs, info = self.env.reset(seed=seed, options=options)
        info["randomised"] = dict(self.current)
        return self._drop(obs), info

    def step(self, action):
        obs, reward, terminated, truncated, info = self.env.step(action)
        return self._drop(obs), reward, terminated, truncated, info

    def _drop(self, obs: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
        if self._dropout <= 0.0:
            return obs
        assert self._rng is not None
        laser = np.array(obs["laser"], copy=True)
        laser[self._rng.random(laser.shape[0]) < self._dropout] = self._max_range
        return {**obs, "laser": laser}
