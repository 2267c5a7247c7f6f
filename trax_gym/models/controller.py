"""The unknown Permobil controller between the joystick signals (u1, u2) and the wheels.

The thesis could not see inside Permobil's control system; it saw its effects (§4.2–§4.3):

- the steady speed for a given u1 differs from drive to drive (≥ 0.12 m/s apart at large u1);
- the acceleration phase is roughly first order for u1 ≈ 0.22–0.30 and roughly linear for small
  u1, with a length that differs from drive to drive;
- the chair slows down while turning (tip-over protection), following u2 after a non-constant
  delay;
- the steering angle responds to u2 after a delay and moves at a limited rate (§5.3);
- driving straight, it drifts left or right unpredictably (hence the dead band).

This module models each effect with named parameters (the profile's ``acceleration``,
``speed_spread``, ``turn_slowdown`` and ``steering`` sections). Per-drive quantities are drawn at
:meth:`PermobilController.reset` from the generator passed in; every effect switches off with
its neutral value (the ``ideal`` profile). The per-tick dynamics run in one compiled kernel.

Per tick of length dt (the physics rate), with ``u2_s``, ``u2_t`` the u2 delayed by the steering
delay and by the drive's turn delay:

    V_t  = V(u1) · f_drive · (1 − max_drop · |φ(u2_t)| / φ_max)           target speed
    V   ← V + clip(V_t − V, ±ramp dt)            accelerating with u1 < linear_below_u1
    V   ← V_t + (V − V_t) exp(−dt/τ_drive)       otherwise (exact first-order step)
    φ_t  = φ(u2_s, u1) from (4.6), or the drive's current drift angle inside the dead band
    φ   ← φ + clip(φ_t − φ, ±slew dt)

Where the profile gives the steering a delay and slew rate per side (``steering.sides``, as
``identify`` writes them), a movement of the wheels on the left (the larger of |φ|, |φ_t| on the
left, φ > 0) takes the left delay and slew, one on the right the right ones: the command delayed
by the left delay moves the wheels where it moves them on the left, else the one delayed by the
right delay where it moves them on the right, else the wheels hold. With equal sides this is the
model above, computed by the same instructions.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit

from trax_gym.config import check, check_finite
from trax_gym.models.speed import SpeedModel, steady_speed_core
from trax_gym.models.steering import (
    P_DEAD,
    SteeringModel,
    coupling_gain,
    steering_angle_core,
)


def _check_interval(field: str, value: tuple[float, float], *, nonneg: bool = True) -> None:
    lo, hi = value
    check_finite(f"{field}[0]", lo, nonneg=nonneg)
    check_finite(f"{field}[1]", hi, nonneg=nonneg)
    check(lo <= hi, field, list(value), "must be [low, high] with low <= high")


@dataclass(frozen=True)
class Acceleration:
    """The acceleration phase (§4.2.2); per-drive values drawn uniformly from the intervals."""

    time_constant: tuple[float, float]
    """First-order time constant τ [s], [low, high]; 0 means the speed jumps to its target."""
    ramp_rate: tuple[float, float]
    """Acceleration of the linear phase for small u1 [m/s²], [low, high]; .inf for instant."""
    linear_below_u1: float
    """u1 [-] below which acceleration is a linear ramp instead of first order."""

    def __post_init__(self) -> None:
        _check_interval("time_constant", self.time_constant)
        lo, hi = self.ramp_rate
        check(
            0 < lo <= hi, "ramp_rate", list(self.ramp_rate), "must be [low, high], 0 < low <= high"
        )
        check_finite("linear_below_u1", self.linear_below_u1, nonneg=True)


@dataclass(frozen=True)
class SpeedSpread:
    """Drive-to-drive spread of the steady speed (§4.2.1, Fig. 4.4)."""

    steady_speed_factor: tuple[float, float]
    """Factor on V(u1) drawn once per drive, [low, high] [-]; [1, 1] switches it off."""

    def __post_init__(self) -> None:
        _check_interval("steady_speed_factor", self.steady_speed_factor)
        check(
            self.steady_speed_factor[0] > 0,
            "steady_speed_factor",
            self.steady_speed_factor,
            "must be > 0",
        )


@dataclass(frozen=True)
class TurnSlowdown:
    """Slow-down while turning (§4.3.1, Figs. 4.7–4.8)."""

    max_drop: float
    """Fraction of the target speed lost at full lock [-]; 0 switches it off."""
    delay: tuple[float, float]
    """Delay from a change of u2 to the change of speed [s], [low, high], drawn per drive."""

    def __post_init__(self) -> None:
        check_finite("max_drop", self.max_drop, nonneg=True)
        check(self.max_drop < 1, "max_drop", self.max_drop, "must be < 1")
        _check_interval("delay", self.delay)


@dataclass(frozen=True)
class DriveDraw:
    """The per-drive randomness of one drive, drawn at reset."""

    speed_factor: float
    time_constant: float
    ramp_rate: float
    turn_delay: float


# Controller state vector layout.
S_V, S_PHI, S_DRIFT, S_IN_DEAD, S_HEAD = range(5)
N_STATE = 5
# Controller parameter vector layout (fixed per chair, except the K_DRIVE_* draws per drive).
K_A1, K_A2, K_U1_STOP, K_U1_SAT, K_PHI_LMAX, K_PHI_RMAX, K_MAX_DROP = range(7)
K_STEER_DELAY, K_TURN_DELAY, K_SLEW, K_LINEAR_BELOW, K_DRIFT_STD = range(7, 12)
K_SPEED_FACTOR, K_TAU, K_RAMP = range(12, 15)
K_PER_SIDE, K_DELAY_L, K_DELAY_R, K_SLEW_L, K_SLEW_R = range(15, 20)
N_K = 20


@njit(cache=True)
def side_of(phi: float, target: float) -> int:
    """+1 (left) or −1 (right): the side a movement of the wheels from φ to ``target`` [rad]
    belongs to — that of the larger angle, ties to the right (as the identification assigns a
    step to a side, :mod:`trax_gym.calibration.dynamics`)."""
    return 1 if max(phi, target) > -min(phi, target) else -1


@njit(cache=True, inline="always")
def wheel_step(phi, target_left, target_right, step_left, step_right):
    """The wheels' angle [rad] after one step from φ: towards the command acting on the left
    (``target_left``, the one sent the left delay ago) at most ``step_left`` where that is a
    movement on the left (:func:`side_of`), else towards the right's at most ``step_right``
    where that is one on the right; else they hold. The agents' models of the wheels (the
    planner's, the shield's) step by this rule."""
    if target_left != phi and max(phi, target_left) > -min(phi, target_left):
        return phi + min(max(target_left - phi, -step_left), step_left)
    if target_right != phi and max(phi, target_right) <= -min(phi, target_right):
        return phi + min(max(target_right - phi, -step_right), step_right)
    return phi


@njit(cache=True, inline="always")
def speed_step(v, v_target, ramped, ramp, decay, dt):
    """The speed [m/s] after one step of ``dt`` [s] from ``v`` towards ``v_target``: the linear
    ramp of ``ramp`` [m/s²] where ``ramped`` (accelerating with u1 below linear_below_u1) and
    the chair speeds up, else the exact first-order step (``decay`` = exp(−dt/τ)). The
    simulator's controller and the shield's pessimistic model of it step by this rule."""
    if ramped and v_target > v:
        return min(v_target, v + ramp * dt)
    return v_target + (v - v_target) * decay


@njit(cache=True)
def _command_angle(u2, u1, state, steer_p):
    """φ commanded by a delayed (u1, u2) without changing the state: the tansig (4.6), or the
    current drift angle inside the dead band."""
    if abs(u2 * coupling_gain(u1, steer_p)) < steer_p[P_DEAD]:
        return state[S_DRIFT]
    return steering_angle_core(u2, u1, steer_p)


@njit(cache=True)
def controller_kernel(
    state, u1_hist, u2_hist, k, steer_p, u1, u2, n_ticks, dt, drift_normal, v_out, phi_out
):
    """Advance the controller ``n_ticks`` ticks of ``dt`` [s] under constant (u1, u2).

    ``state`` and the u1/u2 history rings are updated in place; ``k`` holds the parameters
    (layout K_*), ``steer_p`` the steering model's vector. The speed [m/s] and steering angle
    [rad] at the end of each tick are written to ``v_out`` and ``phi_out``.
    """
    n_hist = u2_hist.shape[0]
    tau = k[K_TAU]
    decay = math.exp(-dt / tau) if tau > 0.0 else 0.0
    steer_delay, turn_delay = int(k[K_STEER_DELAY]), int(k[K_TURN_DELAY])
    for tick in range(n_ticks):
        head = (int(state[S_HEAD]) + 1) % n_hist
        state[S_HEAD] = head
        u1_hist[head] = u1
        u2_hist[head] = u2
        i_s = (head - steer_delay) % n_hist
        i_t = (head - turn_delay) % n_hist
        u1_s, u2_s, u2_t = u1_hist[i_s], u2_hist[i_s], u2_hist[i_t]
        slew = k[K_SLEW]
        hold = False
        if k[K_PER_SIDE] != 0.0:
            # Per side: the command delayed by the left delay moves the wheels if it moves them
            # on the left, the one delayed by the right delay if it moves them on the right;
            # when neither does, the wheels hold.
            i_l = (head - int(k[K_DELAY_L])) % n_hist
            i_r = (head - int(k[K_DELAY_R])) % n_hist
            phi_now = state[S_PHI]
            phi_l = _command_angle(u2_hist[i_l], u1_hist[i_l], state, steer_p)
            phi_r = _command_angle(u2_hist[i_r], u1_hist[i_r], state, steer_p)
            if phi_l != phi_now and side_of(phi_now, phi_l) > 0:
                i_s, slew = i_l, k[K_SLEW_L]
            elif phi_r != phi_now and side_of(phi_now, phi_r) < 0:
                i_s, slew = i_r, k[K_SLEW_R]
            else:
                hold = True
            u1_s, u2_s = u1_hist[i_s], u2_hist[i_s]

        # Speed: target with the drive's factor and the (delayed) slow-down in turns.
        v_ss = k[K_SPEED_FACTOR] * steady_speed_core(
            u1, k[K_A1], k[K_A2], k[K_U1_STOP], k[K_U1_SAT]
        )
        phi_t = steering_angle_core(u2_t, u1, steer_p)
        lock = phi_t / k[K_PHI_LMAX] if phi_t > 0.0 else phi_t / k[K_PHI_RMAX]
        v_target = v_ss * (1.0 - k[K_MAX_DROP] * lock)
        v = speed_step(state[S_V], v_target, u1 < k[K_LINEAR_BELOW], k[K_RAMP], decay, dt)
        state[S_V] = v

        # Steering: delayed command, drift inside the dead band, slew-rate limit.
        phi = state[S_PHI]
        if not hold:
            if abs(u2_s * coupling_gain(u1_s, steer_p)) < steer_p[P_DEAD]:
                if state[S_IN_DEAD] == 0.0:
                    state[S_DRIFT] = k[K_DRIFT_STD] * drift_normal
                    state[S_IN_DEAD] = 1.0
                phi_cmd = state[S_DRIFT]
            else:
                state[S_IN_DEAD] = 0.0
                phi_cmd = steering_angle_core(u2_s, u1_s, steer_p)
            step = slew * dt
            phi = phi + min(max(phi_cmd - phi, -step), step)
            state[S_PHI] = phi

        v_out[tick] = v
        phi_out[tick] = phi


class PermobilController:
    """Stateful model of the chair's own controller; one instance per simulated chair.

    Arguments are the profile's sections; ``tick`` is the physics time step [s]. Construct, then
    :meth:`reset` with a generator before :meth:`advance`.
    """

    def __init__(
        self,
        speed: SpeedModel,
        steering: SteeringModel,
        acceleration: Acceleration,
        spread: SpeedSpread,
        slowdown: TurnSlowdown,
        tick: float,
    ):
        self.speed, self.steering = speed, steering
        self.acceleration, self.spread, self.slowdown = acceleration, spread, slowdown
        self.tick = tick
        k = np.zeros(N_K)
        k[K_A1], k[K_A2], k[K_U1_STOP], k[K_U1_SAT] = (
            speed.a1,
            speed.a2,
            speed.u1_stop,
            speed.u1_sat,
        )
        k[K_PHI_LMAX], k[K_PHI_RMAX] = steering.phi_left_max, steering.phi_right_max
        k[K_MAX_DROP], k[K_SLEW] = slowdown.max_drop, steering.side_slew("left")
        k[K_STEER_DELAY] = round(steering.side_delay("left") / tick)
        k[K_LINEAR_BELOW], k[K_DRIFT_STD] = acceleration.linear_below_u1, steering.drift_std
        if not steering.symmetric:
            k[K_PER_SIDE] = 1.0
            k[K_DELAY_L] = round(steering.side_delay("left") / tick)
            k[K_DELAY_R] = round(steering.side_delay("right") / tick)
            k[K_SLEW_L], k[K_SLEW_R] = steering.side_slew("left"), steering.side_slew("right")
        self._k = k
        self._steer_p = np.array(steering.vector)
        longest = max(steering.side_delay("left"), steering.side_delay("right"))
        n_hist = round(max(longest, slowdown.delay[1]) / tick) + 2
        self._u1_hist = np.zeros(n_hist)
        self._u2_hist = np.zeros(n_hist)
        self._state = np.zeros(N_STATE)
        self.drive: DriveDraw | None = None

    def reset(self, rng: np.random.Generator, *, speed: float = 0.0, phi: float = 0.0) -> DriveDraw:
        """Start a new drive: draw its randomness, clear the histories, set speed and angle."""

        def draw(interval: tuple[float, float]) -> float:
            lo, hi = interval
            return float(rng.uniform(lo, hi)) if hi > lo else float(lo)

        self.drive = DriveDraw(
            speed_factor=draw(self.spread.steady_speed_factor),
            time_constant=draw(self.acceleration.time_constant),
            ramp_rate=draw(self.acceleration.ramp_rate),
            turn_delay=draw(self.slowdown.delay),
        )
        k, d = self._k, self.drive
        k[K_SPEED_FACTOR], k[K_TAU], k[K_RAMP] = d.speed_factor, d.time_constant, d.ramp_rate
        k[K_TURN_DELAY] = round(d.turn_delay / self.tick)
        self._u1_hist[:] = 0.0
        self._u2_hist[:] = 0.0
        self._state[:] = 0.0
        self._state[S_V], self._state[S_PHI] = speed, phi
        # The drive starts straight, inside the dead band, with a drift of its own.
        self._state[S_IN_DEAD] = 1.0
        self._state[S_DRIFT] = self.steering.drift_std * float(rng.standard_normal())
        return self.drive

    @property
    def speed_now(self) -> float:
        """Current speed [m/s]."""
        return float(self._state[S_V])

    @property
    def steering_angle_now(self) -> float:
        """Current steering angle [rad]."""
        return float(self._state[S_PHI])

    def advance(
        self,
        u1: float,
        u2: float,
        n_ticks: int,
        drift_normal: float,
        v_out: np.ndarray,
        phi_out: np.ndarray,
    ) -> None:
        """Run ``n_ticks`` ticks under (u1, u2); writes speeds [m/s] and angles [rad] per tick.

        ``drift_normal`` is a standard-normal draw used if the steering enters the dead band.
        """
        if self.drive is None:
            raise RuntimeError("PermobilController.advance() before reset()")
        controller_kernel(
            self._state,
            self._u1_hist,
            self._u2_hist,
            self._k,
            self._steer_p,
            u1,
            u2,
            n_ticks,
            self.tick,
            drift_normal,
            v_out,
            phi_out,
        )
