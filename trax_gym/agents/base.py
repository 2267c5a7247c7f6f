"""One interface for every controller: scripted planners, classic trackers and RL policies.

An agent is built from the scenario's *prior* — the grid map and the global path, given in
advance as in the thesis (§5.1), and the nominal vehicle profile — and then maps each observation
of :class:`~trax_gym.envs.TraxEnv` to an action (u1, u2). It never sees the simulator's truth,
so the same agent drives the real chair. ``predict`` has stable-baselines3's shape, so one
evaluation loop serves scripted agents and SB3 policies alike.
"""

from __future__ import annotations

import abc
import enum
import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from trax_gym.maps import GlobalPath, GridMap
from trax_gym.vehicle import VehicleProfile


class Status(str, enum.Enum):
    """What an agent is doing."""

    DRIVING = "driving"
    FINISHED = "finished"
    """Inside the last checkpoint's circle (by its own estimate); the chair is stopped."""
    STOPPED = "stopped"
    """No clear way ahead: the chair is stopped and calls for help (thesis Algorithm 1)."""


@dataclass(frozen=True)
class Prior:
    """What an agent knows in advance: the map, the global path, the nominal vehicle."""

    grid: GridMap
    path: GlobalPath
    profile: VehicleProfile

    @classmethod
    def from_scenario(cls, scenario) -> Prior:
        """The prior of a :class:`~trax_gym.scenarios.Scenario` (its map, path and profile)."""
        return cls(grid=scenario.grid, path=scenario.path, profile=scenario.profile)


class Agent(abc.ABC):
    """A controller for one episode at a time. Call :meth:`reset` before each episode."""

    name: str = "agent"

    def __init__(self, prior: Prior):
        self.prior = prior
        self.status = Status.DRIVING

    def reset(self) -> None:
        """Forget the last episode."""
        self.status = Status.DRIVING

    @abc.abstractmethod
    def act(self, observation: dict[str, np.ndarray]) -> np.ndarray:
        """The action (u1, u2) [float32, shape (2,)] for one observation."""

    def predict(
        self,
        observation: dict[str, np.ndarray],
        state: Any = None,
        episode_start: Any = None,
        deterministic: bool = True,
    ) -> tuple[np.ndarray, Any]:
        """stable-baselines3's ``predict``: (action, state). ``episode_start`` truthy resets."""
        if episode_start is not None and np.any(episode_start):
            self.reset()
        return self.act(observation), state

    def parameters(self) -> dict[str, Any]:
        """The agent's parameters, for the benchmark's records."""
        return {}


def laser_origin(profile: VehicleProfile, pose) -> tuple[float, float]:
    """Where the laser sits (x, y) [m] with the chassis at ``pose`` (x, y, θ), by its mount."""
    g = profile.geometry
    c, s = math.cos(pose[2]), math.sin(pose[2])
    return pose[0] + c * g.laser_x - s * g.laser_y, pose[1] + s * g.laser_x + c * g.laser_y


def laser_returns(profile: VehicleProfile, pose, ranges, tolerance: float) -> np.ndarray:
    """World (odometry-frame) points [M, 2] [m] of the laser's returns seen from chassis ``pose``
    (x, y, θ), through the profile's laser mount.

    A real obstacle spans several 1° beams: a return whose neighbouring beams' ranges both differ
    by ``tolerance`` [m] or more is a reflection (a phantom, thesis §1.4) and is dropped, as are
    beams with no return (max range).
    """
    g, spec = profile.geometry, profile.laser
    ranges = np.asarray(ranges, dtype=float)
    hit = ranges < spec.max_range - 1e-6
    near = np.abs(np.diff(ranges)) < tolerance
    neighbour = np.zeros_like(hit)
    neighbour[1:] |= near
    neighbour[:-1] |= near
    hit &= neighbour
    ox, oy = laser_origin(profile, pose)
    a = pose[2] + g.laser_yaw + spec.angles[hit]
    r = ranges[hit]
    return np.column_stack((ox + r * np.cos(a), oy + r * np.sin(a)))


STOP = np.zeros(2, dtype=np.float32)
"""Standing still, wheels straight: (u1, u2) = (0, 0)."""
