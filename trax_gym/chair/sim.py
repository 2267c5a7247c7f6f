"""SimChair: the simulated Trax — actuator model, tricycle kinematics, pymunk world, sensors.

One control period (``1 / control_hz``) of :meth:`SimChair.advance`:

1. the Permobil controller model turns the held (u1, u2) into speed V and steering angle φ at
   each physics step (delays, slew rate, acceleration phase, slow-down in turns, drift);
2. each physics step, the chassis is given the velocity that ends the tricycle arc (2.15)–(2.16)
   of (V, φ) from its actual pose, and pymunk steps it (walls and obstacles stop it; the chassis
   follows one physics step late, see :mod:`trax_gym.sim.world`);
3. the encoders read the true wheel motion at the encoder rate, quantised, and odometry integrates
   them with the NOMINAL parameters (2.1)–(2.9);
4. the laser scans from its mount on the true pose.

All randomness comes from generators spawned from the seed of :meth:`reset`: the same seed
replays a drive bit for bit.
"""

from __future__ import annotations

import math
import weakref
from dataclasses import dataclass

import numpy as np
from numba import njit

from trax_gym.chair.base import Chair, SensorFrame, validate_controls
from trax_gym.config import ConfigError
from trax_gym.maps.grid_map import GridMap
from trax_gym.models.controller import DriveDraw, PermobilController
from trax_gym.models.kinematics import arc_core, tricycle_increment
from trax_gym.sim.encoders import encoder_odometry_kernel, encoder_parameters
from trax_gym.sim.laser import Laser
from trax_gym.sim.world import Contact, Obstacle, take_world
from trax_gym.vehicle.profile import VehicleProfile


@njit(cache=True)
def tricycle_displacements(v, phi, wheelbase, dt, out):
    """Body-frame displacement (dx, dy, dθ) of each tick's tricycle arc (2.15)–(2.16) from
    speeds v [n] and steering angles φ [n] into ``out`` [n, 3]: ``tricycle_step`` from the
    origin, in one compiled call (the same arithmetic, without a ufunc's dispatch)."""
    for k in range(v.shape[0]):
        s, dtheta = tricycle_increment(v[k], phi[k], wheelbase, dt)
        out[k, 0], out[k, 1], out[k, 2] = arc_core(0.0, 0.0, 0.0, s, dtheta)


@dataclass(frozen=True, eq=False)
class GroundTruth:
    """What only the simulator knows, for metrics and tests (never for agents).

    time [s]; pose (x, y, θ) of the rear-axle middle; speed V [m/s] and steering angle φ [rad]
    of the actuator model; contacts during the last period; drive: the per-drive draw.
    (Obstacle poses: ``SimChair.world.obstacle_poses()``.)
    """

    time: float
    pose: np.ndarray
    speed: float
    steering_angle: float
    contacts: tuple[Contact, ...]
    drive: DriveDraw


class SimChair(Chair):
    """The simulated chair on a grid map, with optional unmapped obstacles.

    Arguments: ``grid`` the map; ``profile`` the vehicle; ``start_pose`` (x, y, θ) used by
    :meth:`reset` unless it is given one; ``obstacles`` placed at every reset unless
    :meth:`reset` is given others. Construction takes a world (an idle one of the same map
    and footprint, else a new one: :func:`~trax_gym.sim.world.take_world`) but does not reset
    it; :meth:`close`, or the chair's end, gives it back.
    """

    def __init__(
        self,
        grid: GridMap,
        profile: VehicleProfile,
        *,
        start_pose=(0.0, 0.0, 0.0),
        obstacles: tuple[Obstacle, ...] = (),
    ):
        self.grid, self.profile = grid, profile
        self.start_pose = _pose(start_pose, "start_pose")
        self.default_obstacles = tuple(obstacles)
        rates = profile.rates
        self._n_physics = rates.physics_substeps
        self._n_encoder = rates.encoder_substeps
        self._dt = 1.0 / rates.physics_hz
        self.world = take_world(grid, profile.geometry.corners)
        self._give_back = weakref.finalize(self, self.world.give_back)
        self._give_back.atexit = False
        self.laser = Laser(grid, profile.laser)
        self.controller = controller_for(profile, self._dt)
        self._encoder_p = encoder_parameters(profile)
        self._v = np.empty(self._n_physics)
        self._phi = np.empty(self._n_physics)
        self._poses = np.empty((self._n_physics + 1, 3))
        self._disp = np.empty((self._n_physics, 3))
        self._no_slip = np.zeros((0, 2))
        self._u = (0.0, 0.0)
        self._rng_drive: np.random.Generator | None = None
        self._frame: SensorFrame | None = None

    def use_profile(self, profile: VehicleProfile) -> None:
        """Drive with ``profile``'s controller, odometry truth and laser from the next
        :meth:`reset` on (domain randomisation, :mod:`trax_gym.rl.randomise`). The world is
        built for this chair's footprint and rates, so ``profile`` must share them."""
        if profile.geometry != self.profile.geometry or profile.rates != self.profile.rates:
            raise ValueError(
                f"profile {profile.name!r}: its geometry and rates must be the chair's own "
                f"({self.profile.name!r}); build a new SimChair for another chassis"
            )
        self.profile = profile
        self.controller = controller_for(profile, self._dt)
        self._encoder_p = encoder_parameters(profile)
        self.laser = Laser(self.grid, profile.laser)  # the map's fields are cached per grid
        self._rng_drive = None  # not driveable until the next reset draws the new drive

    # -- Chair interface -------------------------------------------------------------------------

    @property
    def control_period(self) -> float:
        return 1.0 / self.profile.rates.control_hz

    def reset(self, *, seed: int | None = None, pose=None, obstacles=None) -> SensorFrame:
        """Start a drive at rest at ``pose`` (default: the start pose); draw its randomness.

        Raises ConfigError, changing nothing, if the footprint at the pose is in collision.
        """
        if not self._give_back.alive:
            raise RuntimeError("SimChair.reset() after close(): make a new chair")
        pose = self.start_pose if pose is None else _pose(pose, "pose")
        obstacles = self.default_obstacles if obstacles is None else tuple(obstacles)
        self.world.reset(pose, obstacles)
        if self.world.footprint_collides(pose):
            self._rng_drive = None  # not driveable until a good reset
            raise ConfigError(
                "the chair's footprint there overlaps a wall or an obstacle",
                field="start_pose",
                value=list(pose),
            )
        seeds = np.random.SeedSequence(seed).spawn(3)
        rng_drive, rng_laser, self._rng_slip = (np.random.default_rng(s) for s in seeds)
        self.laser.seed(rng_laser)
        self._rng_drive = rng_drive
        self.drive = self.controller.reset(rng_drive)
        self._wheel_angle = np.zeros(2)
        self._counts = np.zeros(2, dtype=np.int64)
        self._odom = np.array(pose, dtype=float)
        self._u = (0.0, 0.0)
        self._contacts: tuple[Contact, ...] = ()
        self._frame = self._make_frame(0.0, np.zeros(2))
        return self._frame

    def apply_controls(self, u1: float, u2: float) -> None:
        """Hold (u1, u2) over the next period; any finite values (the models saturate)."""
        self._u = validate_controls(u1, u2)

    def advance(self) -> SensorFrame:
        velocity = self.advance_world()
        self._frame = self._make_frame(self.world.time, velocity)
        return self._frame

    def advance_world(self) -> np.ndarray:
        """The physics half of :meth:`advance`: one control period of controller, world and
        encoders, without the laser scan. Returns the odometry velocity (V, ω) of the period."""
        if self._rng_drive is None:
            raise RuntimeError("SimChair.advance() before reset()")
        u1, u2 = self._u
        n, dt = self._n_physics, self._dt
        self.controller.advance(
            u1, u2, n, float(self._rng_drive.standard_normal()), self._v, self._phi
        )
        # Body-frame displacement of each tick's tricycle arc (2.15)–(2.16).
        disp = self._disp
        tricycle_displacements(self._v, self._phi, self.profile.geometry.wheelbase, dt, disp)
        world, poses = self.world, self._poses
        n_contacts = len(world.contacts)
        world.advance(disp, dt, poses)
        self._contacts = tuple(world.contacts[n_contacts:])
        slip_std = self.profile.truth.slip_std
        slip = (
            self._rng_slip.standard_normal((n * self._n_encoder, 2))
            if slip_std > 0
            else self._no_slip
        )
        s_odo, dth_odo = encoder_odometry_kernel(
            poses,
            self._n_encoder,
            self._encoder_p,
            slip,
            self._wheel_angle,
            self._counts,
            self._odom,
        )
        period = n * dt
        return np.array([s_odo / period, dth_odo / period])

    def close(self) -> None:
        """Give the world back for the next chair of this map (no drive after this)."""
        self._rng_drive = None
        self._give_back()

    # -- sensors and truth -----------------------------------------------------------------------

    def laser_pose(self, pose=None) -> tuple[float, float, float]:
        """World pose of the laser for chassis pose (default: the true pose now)."""
        x, y, th = self.world.chair_pose if pose is None else pose
        g = self.profile.geometry
        c, s = math.cos(th), math.sin(th)
        return (
            x + c * g.laser_x - s * g.laser_y,
            y + s * g.laser_x + c * g.laser_y,
            th + g.laser_yaw,
        )

    def _make_frame(self, time: float, velocity: np.ndarray) -> SensorFrame:
        circles, segments = self.world.obstacle_geometry()
        ranges = self.laser.scan(self.laser_pose(), circles, segments)
        return SensorFrame(
            time=time,
            odom_pose=self._odom.copy(),
            odom_velocity=velocity,
            encoder_counts=self._counts.copy(),
            laser_ranges=ranges,
            laser_time=time,
        )

    @property
    def odometry_pose(self) -> np.ndarray:
        """The odometry pose (x, y, θ) now: the chair's own array, not a copy (read only)."""
        return self._odom

    @property
    def period_contacts(self) -> tuple[Contact, ...]:
        """The contacts of the last control period (as ``truth().contacts``, without the rest
        of the truth)."""
        return self._contacts

    @property
    def frame(self) -> SensorFrame:
        """The latest frame."""
        if self._frame is None:
            raise RuntimeError("no frame before reset()")
        return self._frame

    def truth(self) -> GroundTruth:
        """The simulator's ground truth now."""
        return GroundTruth(
            time=self.world.time,
            pose=np.array(self.world.chair_pose),
            speed=self.controller.speed_now,
            steering_angle=self.controller.steering_angle_now,
            contacts=self._contacts,
            drive=self.drive,
        )


def _pose(value, field: str) -> tuple[float, float, float]:
    try:
        x, y, th = (float(v) for v in value)
    except (TypeError, ValueError):
        raise ConfigError("must be three numbers [x, y, θ]", field=field, value=value) from None
    if not all(map(math.isfinite, (x, y, th))):
        raise ConfigError("must be finite", field=field, value=list(value))
    return x, y, th


def controller_for(profile: VehicleProfile, dt: float) -> PermobilController:
    """The Permobil controller model of ``profile`` at control period ``dt`` [s]."""
    return PermobilController(
        profile.speed,
        profile.steering,
        profile.acceleration,
        profile.speed_spread,
        profile.turn_slowdown,
        dt,
    )
