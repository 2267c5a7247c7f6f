"""Map-based localisation for any agent: the agent drives on the laser-corrected pose.

:class:`Localized` wraps an agent. Each period it feeds the observation to a
:class:`~trax_gym.localization.MapLocalizer` and hands the inner agent the same observation with
``pose`` replaced by the localised pose and ``path`` — the features derived from the pose (Δl,
θ − θ_ref, distance to the segment's end checkpoint, next heading; the env's table) — computed
again from it, on a segment that follows the switching rules (§5.2) on the localised pose. The
laser ranges and the measured velocity pass unchanged. Nothing of the simulator's truth is used,
so the wrapped agent runs the same on the real chair. Benchmark names end in ``+loc``
(:mod:`trax_gym.agents.registry`), e.g. ``base-trajectory+loc`` or ``ppo+shield+loc`` (the
shield, inside, then checks the localised pose too).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from trax_gym.agents.base import Agent, Prior
from trax_gym.localization import LocalizerParams, MapLocalizer
from trax_gym.maps import GlobalPath


def _wrap(angle: float) -> float:
    return (angle + math.pi) % (2.0 * math.pi) - math.pi


def path_features(path: GlobalPath, pose, segment: int) -> np.ndarray:
    """The observation's ``path`` entry [4] for ``pose`` (x, y, θ) on ``segment``: (Δl [m] to
    the segment, > 0 left of it; θ − θ_ref [rad]; distance to the segment's end checkpoint [m];
    heading of the next segment relative to θ [rad], the last segment's if there is none)."""
    x, y, th = float(pose[0]), float(pose[1]), float(pose[2])
    _, dl = path.point_frame(segment, x, y)
    end = path.checkpoints[segment + 1]
    theta_ref = path.theta_ref
    nxt = float(theta_ref[min(segment + 1, path.n_segments - 1)])
    return np.array(
        (
            dl,
            _wrap(th - float(theta_ref[segment])),
            math.hypot(end.x - x, end.y - y),
            _wrap(nxt - th),
        )
    )


class LocalizedPose:
    """The observation with its pose localised: ``pose`` replaced by the map-localised pose and
    ``path`` computed again from it, on a segment that follows the switching rules (§5.2) on
    that pose; laser and velocity pass unchanged. One per episode stream: :meth:`reset` before
    each episode. The wrapper below, a learned policy whose card says ``localized``
    (:class:`~trax_gym.rl.agent.PolicyAgent`) and the learning env that trains such a policy
    (:func:`~trax_gym.rl.envs.make_learning_env`) all see the chair through this one class."""

    def __init__(self, prior: Prior, params: LocalizerParams | None = None):
        self.prior = prior
        self.localizer = MapLocalizer(params)
        self.reset()

    def reset(self) -> None:
        self._started = False
        self.segment = 0
        self.pose: np.ndarray | None = None
        """The last localised pose (x, y, θ) [m, m, rad]."""
        self.unused = 0
        """Periods whose scan matched too few returns to correct the pose (odometry alone)."""

    def __call__(self, observation: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
        if not self._started:
            self.localizer.reset(self.prior, observation["pose"])
            self._started = True
        pose = self.localizer.update(observation)
        if self.localizer.matched == 0:
            self.unused += 1
        self.pose = pose
        path = self.prior.path
        self.segment = path.switch_segment(self.segment, pose[:2])
        return {
            **observation,
            "pose": pose.astype(np.float32),
            "path": path_features(path, pose, self.segment).astype(np.float32),
        }


class Localized(Agent):
    """Any agent driving on the localised pose (the module's wrapper)."""

    def __init__(self, inner: Agent, prior: Prior, params: LocalizerParams | None = None):
        super().__init__(prior)
        self.inner = inner
        self.name = f"{inner.name}+loc"
        self.localized = LocalizedPose(prior, params)
        self.reset()

    def reset(self) -> None:
        super().reset()
        self.inner.reset()
        self.localized.reset()

    @property
    def localizer(self) -> MapLocalizer:
        return self.localized.localizer

    @property
    def pose(self) -> np.ndarray | None:
        """The last localised pose (x, y, θ) [m, m, rad]."""
        return self.localized.pose

    @property
    def segment(self) -> int:
        return self.localized.segment

    def parameters(self) -> dict[str, Any]:
        return {
            "inner": self.inner.name,
            **self.inner.parameters(),
            "localization": self.localizer.parameters(),
        }

    def stats(self) -> dict[str, int]:
        """The inner agent's counts and ``scans_unused``: periods whose scan matched too few
        returns to correct the pose (odometry alone)."""
        inner = self.inner.stats() if hasattr(self.inner, "stats") else {}
        return {**inner, "scans_unused": self.localized.unused}

    def localize(self, observation: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
        """The observation as the inner agent sees it: localised ``pose`` and ``path``."""
        return self.localized(observation)

    def overridden(self, command) -> None:
        """A wrapper outside sent ``command`` instead: passed on to an inner agent that models
        its own commands (:meth:`BaseTrajectoryPlanner.overridden`)."""
        if hasattr(self.inner, "overridden"):
            self.inner.overridden(command)

    def drop_brake(self) -> None:
        """A shield outside answers for collisions: passed on to an inner learned policy
        (:meth:`PolicyAgent.drop_brake`)."""
        if hasattr(self.inner, "drop_brake"):
            self.inner.drop_brake()

    def act(self, observation: dict[str, np.ndarray]) -> np.ndarray:
        action = self.inner.act(self.localize(observation))
        self.status = self.inner.status
        return action
