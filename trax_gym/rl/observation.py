"""Observation variants for learning, versioned: what a policy sees, built only from what the
real chair knows (odometry, laser, the path given in advance, its own last command).

``TraxEnv``'s own observation is a Dict with the absolute odometry pose, the raw 181 ranges and
four path features. It suits scripted agents, but absolute coordinates tie a policy to one map and
181 correlated ranges make a wide, slow first layer. The variants here are vectors in a fixed
scale, so no running normalisation statistics need shipping with a policy:

``v1`` (float32, 32 values, each roughly within [−1, 1]):

======  ===================================================================================
index   value
======  ===================================================================================
0–18    laser: the 181 ranges min-pooled into 19 sectors right → left, ``min(r, 4 m) / 4 m``
19      speed V / 1 m/s (odometry)
20      curvature κ · L (odometry; L the nominal wheelbase)
21      cross-track Δl / 1 m, clipped to ±2
22–23   sin, cos of θ − θ_ref (the segment's heading)
24–25   next checkpoint in the body frame (x, y) / 5 m, clipped to ±2
26–27   the checkpoint after it in the body frame (x, y) / 5 m, clipped to ±2 (the goal repeats)
28      whether the next checkpoint is the goal (0 or 1)
29      remaining path length / 20 m, clipped to 2
30–31   the last command (u1, u2) scaled to [−1, 1] over the policy's action box
======  ===================================================================================

``v2`` (float32, 58 values): ``v1`` and a memory of the recent past — a frame stack of what
the chair cannot see of its own actuators. The steering answers u2 after a delay (0.2 s, up to
0.35 s on the identified chairs) and turns at a limited slew rate (full lock to full lock takes
about 1.4 s at 0.8 rad/s); the speed lags u1 with τ up to about 1 s. Over the last second the
commands in flight and the measured motion tell where the wheels are going; the last command of
``v1`` alone does not:

======  ===================================================================================
index   value
======  ===================================================================================
0–31    ``v1``
32–49   the 9 commands before the last, newest first, (u1, u2) each scaled as 30–31
50–57   speed V / 1 m/s and curvature κ · L of the 4 frames before this one, newest first
======  ===================================================================================

At an episode's start the command history holds the stop command and the motion history zeros
(the chair starts at rest). ``v1`` stays as it was, so the policies trained on it still load.

``raw`` (float32, 190 values): TraxEnv's own observation flattened — pose (3), velocity (2), the
181 ranges, the four path features — unscaled. It is kept as the baseline that ``v1`` is measured
against (``benchmarks/rl_observation.py``).

The segment followed is tracked from the odometry pose with the thesis's switching rule (§5.2),
exactly as ``TraxEnv`` does, so a policy agent outside any wrapper computes the same vector.
"""

from __future__ import annotations

import math

import numpy as np
from gymnasium import spaces

from trax_gym.agents.base import Prior

VERSIONS = ("v1", "v2", "raw")
SECTORS = 19
LASER_SCALE = 4.0
"""Ranges beyond this [m] read as 'far' (the chair moves < 1 m/s; 4 m is seconds ahead)."""
CHECKPOINT_SCALE = 5.0
REMAINING_SCALE = 20.0
V1_SIZE = 32
COMMAND_HISTORY = 9
"""Commands before the last one that ``v2`` keeps (with the last: one second at 10 Hz)."""
MOTION_HISTORY = 4
"""Frames before the current one whose (V, κ L) ``v2`` keeps."""
V2_SIZE = V1_SIZE + 2 * COMMAND_HISTORY + 2 * MOTION_HISTORY


def check_action_box(low: np.ndarray, high: np.ndarray, inner: spaces.Space) -> None:
    """Raise ValueError unless the learning action box [low, high] lies inside the env's action
    space ``inner`` (a Box) and is not empty in either component."""
    assert isinstance(inner, spaces.Box)
    if not (np.all(low >= inner.low - 1e-9) and np.all(high <= inner.high + 1e-9)):
        raise ValueError(
            f"action box {low.tolist()}…{high.tolist()} must lie inside the env's "
            f"{inner.low.tolist()}…{inner.high.tolist()}"
        )
    if not np.all(high > low):
        raise ValueError("action_high must exceed action_low in both components")


class LearningObservation:
    """The ``v1`` or ``v2`` feature vector (see the module docstring), from a TraxEnv observation.

    ``action_low``/``action_high``: the policy's action box in chair units, used to scale the
    last command. Call :meth:`reset` at each episode start and :meth:`record` with every
    command sent.
    """

    def __init__(self, prior: Prior, action_low, action_high, version: str = "v1"):
        if version not in VERSIONS:
            raise ValueError(f"unknown observation version {version!r}; known: {VERSIONS}")
        self.prior = prior
        self.path = prior.path
        self.wheelbase = prior.profile.geometry.wheelbase
        self.low = np.asarray(action_low, dtype=np.float64)
        self.high = np.asarray(action_high, dtype=np.float64)
        beams = prior.profile.laser.beams
        self._bounds = np.linspace(0, beams, SECTORS + 1).round().astype(int)[:-1]
        self._remaining_after = np.concatenate(
            (np.cumsum(self.path.segment_lengths[::-1])[::-1][1:], [0.0])
        )
        self.version = version
        if version == "raw":
            from trax_gym.envs.trax_env import TraxEnv

            self._raw_space = TraxEnv.observation_space_for(prior)
            self.space = spaces.flatten_space(self._raw_space)
        else:
            size = V2_SIZE if version == "v2" else V1_SIZE
            self.space = spaces.Box(-2.0, 2.0, (size,), np.float32)
        self.reset()

    def reset(self) -> None:
        self.segment = 0
        self.last_command = np.array([self.low[0], 0.5 * (self.low[1] + self.high[1])])
        self._commands = np.tile(self._scaled(self.last_command), COMMAND_HISTORY)
        """The older commands, scaled, newest first (v2)."""
        self._motion = np.zeros(2 * MOTION_HISTORY)
        """(V, κ L) of the frames before the current, newest first (v2)."""
        self._motion_now: np.ndarray | None = None

    def _scaled(self, command: np.ndarray) -> np.ndarray:
        return 2.0 * (command - self.low) / (self.high - self.low) - 1.0

    def record(self, command) -> None:
        """Remember the command (u1, u2) just sent, in chair units."""
        if self.version == "v2":
            self._commands[2:] = self._commands[:-2].copy()
            self._commands[:2] = self._scaled(self.last_command)
        self.last_command = np.asarray(command, dtype=np.float64)

    def replace_last(self, command) -> None:
        """The chair got ``command`` (u1, u2), not the one last recorded (a shield replaced it)."""
        self.last_command = np.asarray(command, dtype=np.float64)

    def __call__(self, obs: dict[str, np.ndarray]) -> np.ndarray:
        x, y, th = (float(v) for v in obs["pose"])
        path = self.path
        self.segment = path.switch_segment(self.segment, (x, y))
        if self.version == "raw":
            return np.asarray(spaces.flatten(self._raw_space, obs), dtype=np.float32)
        seg = self.segment
        out = np.empty(V2_SIZE if self.version == "v2" else V1_SIZE, dtype=np.float64)
        ranges = np.minimum(np.asarray(obs["laser"], dtype=np.float64), LASER_SCALE)
        out[:SECTORS] = np.minimum.reduceat(ranges, self._bounds) / LASER_SCALE
        v, kappa = (float(a) for a in obs["velocity"])
        out[19] = v
        out[20] = kappa * self.wheelbase
        along, dl = path.point_frame(seg, x, y)
        out[21] = max(-2.0, min(2.0, dl))
        dth = th - float(path.theta_ref[seg])
        out[22], out[23] = math.sin(dth), math.cos(dth)
        cps = path.checkpoints
        c, s = math.cos(th), math.sin(th)
        for k, index in enumerate((seg + 1, min(seg + 2, len(cps) - 1))):
            dx, dy = cps[index].x - x, cps[index].y - y
            out[24 + 2 * k] = (c * dx + s * dy) / CHECKPOINT_SCALE
            out[25 + 2 * k] = (-s * dx + c * dy) / CHECKPOINT_SCALE
        np.clip(out[24:28], -2.0, 2.0, out=out[24:28])
        out[28] = 1.0 if seg + 1 == len(cps) - 1 else 0.0
        left = max(float(path.segment_lengths[seg]) - max(along, 0.0), 0.0)
        out[29] = min((left + self._remaining_after[seg]) / REMAINING_SCALE, 2.0)
        out[30:32] = self._scaled(self.last_command)
        if self.version == "v2":
            # The motion history moves on by one frame per call: one call per frame, as
            # LearningEnv and PolicyAgent make.
            if self._motion_now is not None:
                self._motion[2:] = self._motion[:-2].copy()
                self._motion[:2] = self._motion_now
            self._motion_now = out[19:21].copy()
            out[V1_SIZE : V1_SIZE + 2 * COMMAND_HISTORY] = self._commands
            out[V1_SIZE + 2 * COMMAND_HISTORY :] = self._motion
        return out.astype(np.float32)
