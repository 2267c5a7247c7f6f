"""TraxVectorEnv: n simulated chairs of one scenario stepped side by side in one process.

:func:`make_vec` is Gymnasium's ``VectorEnv`` API over n :class:`~trax_gym.envs.TraxEnv` s of
one shared :class:`~trax_gym.scenarios.Scenario` (one map, one clearance field, one set of laser
fields). A step runs each chair's control period (the Permobil controller model, the tricycle
arc in its pymunk world, the encoders and odometry — per chair, as :class:`SimChair` does) and
then, in ONE compiled call for all n chairs, what a ``TraxEnv.step`` computes after the physics:
the 181-beam scans from each laser mount (the same ray marching, the same noise draws), the
segment switching of the true and the odometry pose (§5.2), the observation, the reward and its
terms. Only the two distances that ``TraxEnv`` takes with Python's ``math.hypot`` (to the
segment's end checkpoint, and the goal test) stay in Python: a compiled ``hypot`` rounds
differently in the last bit, and the episodes must be the same bit for bit.

It gives exactly the episodes of n ``gymnasium.make`` envs reset with the same seeds:
observations, rewards, terminations and truncations are equal bit for bit, across autoresets
(``tests/test_vector.py``).

Autoreset: Gymnasium's ``AutoresetMode.SAME_STEP``. When sub-env i ends (terminated, or
truncated at the registered ``max_episode_steps``), the step returns the first observation of its
next episode in row i, and the last observation of the ended one in ``infos["final_obs"][i]``
(its info in ``infos["final_info"]``, masked by ``infos["_final_obs"]``). The next episode is
reset without a seed (it continues the sub-env's generator, as ``env.reset()`` does), unless a
``reseed`` function gives one.

Infos are lean, as arrays over the n sub-envs (Gymnasium's layout, each key with its ``_key``
mask): ``is_success``, ``collision``, ``time``, ``true_pose``, ``segment``, ``true_segment``,
``cross_track``, ``progress`` and ``reward_terms`` (progress, cross_track, collision) — the
values ``TraxEnv``'s info holds under those names. The clearance and the contact list (metrics)
are left out: use ``TraxEnv`` for metrics.

>>> import trax_gym
>>> envs = trax_gym.make_vec("StraightCorridor", 4)
>>> obs, infos = envs.reset(seed=0)
>>> obs, rewards, terminations, truncations, infos = envs.step(envs.action_space.sample())
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space
from numba import njit

from trax_gym.chair import SimChair
from trax_gym.chair.base import validate_controls
from trax_gym.maps.path import F_BEFORE, F_LENGTH, segment_frame_core, switch_segment_core
from trax_gym.models.kinematics import wrap_core
from trax_gym.scenarios import Scenario
from trax_gym.sim.laser import scan_kernel

INFO_KEYS = ("time", "segment", "true_segment", "cross_track", "progress", "is_success")
"""Scalar keys of ``TraxEnv``'s info that the vector env's infos carry (with ``true_pose``,
``collision`` and ``reward_terms``)."""
TERMS = ("progress", "cross_track", "collision")


@njit(cache=True)
def step_kernel(
    occupied,
    safe,
    frame,
    angles,
    beam_cos,
    beam_sin,
    max_range,
    noise_std,
    phantom_probability,
    laser_mount,
    true_poses,
    odom,
    velocity,
    contact,
    circles,
    circle_start,
    segments,
    segment_start,
    normals,
    uniforms,
    path_frames,
    path_circles,
    theta_ref,
    bounds,
    dt,
    cross_weight,
    collision_penalty,
    segment,
    true_segment,
    progress,
    ranges,
    obs_pose,
    obs_velocity,
    obs_laser,
    obs_path,
    clamped,
    rewards,
    terms,
    cross_track,
):
    """After the physics of one control period of n chairs: their scans, observations and
    rewards, as ``SimChair._make_frame`` and ``TraxEnv.step`` compute them one by one.

    Per chair i: the laser pose from the true pose and the mount (x, y, yaw);
    ``scan_kernel`` with its obstacles (rows ``circle_start[i]:circle_start[i + 1]`` of
    ``circles``, likewise ``segments``) and its noise rows; the odometry segment and the true
    segment switched (§5.2); the observation's pose, velocity, laser and path features (the
    path's third feature, the distance to the segment's end, is left to the caller with the
    clamped odometry position in ``clamped`` — see the module's notes); progress, cross-track
    and collision terms and their sum. ``bounds`` [14]: x_lo, y_lo, x_hi, y_hi of the pose,
    the four path features' lows and their highs (the observation box's float32 values), then
    the clip of |V| and of |κ| (``VELOCITY_LIMITS``).
    """
    n = true_poses.shape[0]
    res, map_x, map_y, map_cos, map_sin = frame[0], frame[1], frame[2], frame[3], frame[4]
    mount_x, mount_y, mount_yaw = laser_mount[0], laser_mount[1], laser_mount[2]
    n_segments = path_frames.shape[0]
    for i in range(n):
        x, y, th = true_poses[i, 0], true_poses[i, 1], true_poses[i, 2]
        c, s = math.cos(th), math.sin(th)
        # The arguments of Laser._run's call, from SimChair.laser_pose's mount arithmetic: keep
        # them in step with it (tests/test_vector.py compares the scans bit for bit).
        scan_kernel(
            occupied,
            safe,
            res,
            map_x,
            map_y,
            map_cos,
            map_sin,
            x + c * mount_x - s * mount_y,
            y + s * mount_x + c * mount_y,
            th + mount_yaw,
            angles,
            beam_cos,
            beam_sin,
            max_range,
            circles[circle_start[i] : circle_start[i + 1]],
            segments[segment_start[i] : segment_start[i + 1]],
            noise_std,
            phantom_probability,
            normals[i],
            uniforms[i],
            ranges[i],
        )
        for b in range(ranges.shape[1]):
            obs_laser[i, b] = ranges[i, b]
        # The observation (TraxEnv._observation), on the odometry pose.
        ox = min(max(odom[i, 0], bounds[0]), bounds[2])
        oy = min(max(odom[i, 1], bounds[1]), bounds[3])
        oth = wrap_core(odom[i, 2])
        v, w = velocity[i, 0], velocity[i, 1]
        kappa = w / v if abs(v) > 1e-6 else 0.0
        seg = switch_segment_core(path_frames, path_circles, segment[i], odom[i, 0], odom[i, 1])
        segment[i] = seg
        _, dl = segment_frame_core(path_frames, seg, ox, oy)
        nxt = theta_ref[min(seg + 1, n_segments - 1)]
        obs_pose[i, 0], obs_pose[i, 1], obs_pose[i, 2] = ox, oy, oth
        obs_velocity[i, 0] = min(max(v, -bounds[12]), bounds[12])
        obs_velocity[i, 1] = min(max(kappa, -bounds[13]), bounds[13])
        obs_path[i, 0] = min(max(dl, bounds[4]), bounds[8])
        obs_path[i, 1] = min(max(wrap_core(oth - theta_ref[seg]), bounds[5]), bounds[9])
        obs_path[i, 3] = min(max(wrap_core(nxt - oth), bounds[7]), bounds[11])
        clamped[i, 0], clamped[i, 1] = ox, oy
        # The reward (TraxEnv.step), on the true pose.
        tseg = switch_segment_core(path_frames, path_circles, true_segment[i], x, y)
        true_segment[i] = tseg
        along, tdl = segment_frame_core(path_frames, tseg, x, y)
        now = path_frames[tseg, F_BEFORE] + min(max(along, 0.0), path_frames[tseg, F_LENGTH])
        gained = now - progress[i]
        cross = -cross_weight * abs(tdl) * dt
        hit = -collision_penalty if contact[i] else 0.0
        progress[i] = now
        terms[i, 0], terms[i, 1], terms[i, 2] = gained, cross, hit
        rewards[i] = gained + cross + hit
        cross_track[i] = tdl


class TraxVectorEnv(VectorEnv):
    """n :class:`TraxEnv` s of one scenario as one Gymnasium ``VectorEnv`` (see the module).

    Arguments: ``scenario`` a :class:`Scenario`, a scenario file or a shipped scenario's name;
    ``num_envs``; ``max_episode_steps`` the time limit in control periods (None: none);
    ``reseed`` an optional function of the sub-env index giving the seed of each autoreset
    (None from it: continue the sub-env's generator).
    """

    metadata = {"autoreset_mode": AutoresetMode.SAME_STEP, "render_modes": []}  # noqa: RUF012

    def __init__(
        self,
        scenario: Scenario | str | Path,
        num_envs: int,
        *,
        max_episode_steps: int | None = None,
        reseed: Callable[[int], int | None] | None = None,
    ):
        from trax_gym.envs.trax_env import (
            U1_RANGE,
            U2_RANGE,
            VELOCITY_LIMITS,
            TraxEnv,
            resolve_scenario,
        )

        if not isinstance(num_envs, (int, np.integer)) or isinstance(num_envs, bool):
            raise ValueError(f"num_envs must be a positive integer, got {num_envs!r}")
        if num_envs < 1:
            raise ValueError(f"num_envs must be a positive integer, got {num_envs}")
        if max_episode_steps is not None and max_episode_steps < 1:
            raise ValueError(f"max_episode_steps must be >= 1 or None, got {max_episode_steps}")
        self.scenario = resolve_scenario(scenario)
        n = self.num_envs = int(num_envs)
        self.envs = [TraxEnv(self.scenario) for _ in range(n)]
        self.chairs: list[SimChair] = [env.chair for env in self.envs]  # type: ignore[misc]
        self.max_episode_steps = max_episode_steps
        self.reseed = reseed
        first = self.envs[0]
        self.single_observation_space = first.observation_space
        self.single_action_space = first.action_space
        self.observation_space = batch_space(self.single_observation_space, n)
        self.action_space = batch_space(self.single_action_space, n)
        self.render_mode = None
        # What step_kernel needs of the scenario, once.
        profile = self.scenario.profile
        laser = self.chairs[0].laser
        g = profile.geometry
        self._laser = laser
        self._mount = np.array([g.laser_x, g.laser_y, g.laser_yaw], dtype=float)
        self._map_frame = np.array(self.scenario.grid.frame, dtype=float)
        path = self.scenario.path
        self._path_frames = np.ascontiguousarray(path.frames)
        self._path_circles = np.ascontiguousarray(path.circles)
        self._theta_ref = np.ascontiguousarray(path.theta_ref, dtype=float)
        (x_lo, y_lo), (x_hi, y_hi) = first._pose_bounds
        lows, highs = first._path_bounds
        self._bounds = np.array(
            [x_lo, y_lo, x_hi, y_hi, *lows, *highs, *VELOCITY_LIMITS], dtype=float
        )
        self._ends = [(cp.x, cp.y) for cp in path.checkpoints[1:]]
        goal = path.checkpoints[-1]
        self._goal = (goal.x, goal.y, goal.radius, path.n_segments - 1)
        # TraxEnv.step clamps to the float64 bounds (not the action box's float32 ones).
        self._u_lo = np.array([[U1_RANGE[0], U2_RANGE[0]]], dtype=np.float64)
        self._u_hi = np.array([[U1_RANGE[1], U2_RANGE[1]]], dtype=np.float64)
        self._dt = first.dt
        beams = profile.laser.beams
        # State of the episodes and buffers of the step, per sub-env.
        self._segment = np.zeros(n, dtype=np.int64)
        self._true_segment = np.zeros(n, dtype=np.int64)
        self._progress = np.zeros(n)
        self._elapsed = np.zeros(n, dtype=np.int64)
        self._true = np.empty((n, 3))
        self._contact = np.zeros(n, dtype=np.bool_)
        self._normals = np.empty((n, beams), dtype=np.float32)
        self._uniforms = np.empty((n, beams), dtype=np.float32)
        self._ranges = np.empty((n, beams))
        self._clamped = np.empty((n, 2))
        self._terms = np.empty((n, 3))
        self._cross = np.empty(n)
        self._obs = {
            key: np.zeros((n, *box.shape), dtype=np.float32)
            for key, box in self.single_observation_space.items()  # type: ignore[attr-defined]
        }
        self._starts = np.zeros(n + 1, dtype=np.int64), np.zeros(n + 1, dtype=np.int64)
        self._outlines: list[np.ndarray] | None = None
        self._movable = np.zeros(n, dtype=np.bool_)
        self._no_obstacles = np.zeros((0, 3)), np.zeros((0, 4))
        self._closed = False

    # -- Gymnasium VectorEnv API -----------------------------------------------------------------

    def reset(
        self,
        *,
        seed: int | Sequence[int | None] | None = None,
        options: dict[str, Any] | None = None,
    ):
        """Reset every sub-env: ``seed`` an int (sub-env i gets seed + i), a list of n seeds
        (None: unseeded), or None; ``options`` go to every sub-env's reset."""
        if self._closed:
            raise RuntimeError("reset() after close(): make a new vector env")
        n = self.num_envs
        if seed is None:
            seeds: list[int | None] = [None] * n
        elif isinstance(seed, (int, np.integer)) and not isinstance(seed, bool):
            seeds = [int(seed) + i for i in range(n)]
        else:
            seeds = list(seed)  # type: ignore[arg-type]
            if len(seeds) != n:
                raise ValueError(f"seed: a list of {n} seeds (one per sub-env), got {len(seeds)}")
        infos: dict[str, Any] = self._blank_infos()
        for i in range(n):
            self._reset_one(i, seeds[i], options, infos)
        return self._copy_obs(), infos

    def step(self, actions):
        """One control period of every chair: (obs, rewards, terminations, truncations, infos),
        with SAME_STEP autoresets (see the module)."""
        if self._closed:
            raise RuntimeError("step() after close(): make a new vector env")
        n = self.num_envs
        a = np.asarray(actions, dtype=np.float64)
        if a.shape != (n, 2):
            raise ValueError(f"actions must have shape ({n}, 2) = n × (u1, u2), got {a.shape}")
        if not np.isfinite(a).all():  # as TraxEnv: raised before anything moves
            bad = int(np.flatnonzero(~np.isfinite(a).all(axis=1))[0])
            validate_controls(a[bad, 0], a[bad, 1])
        # The clamp of TraxEnv.step (min/max of float64, elementwise the same).
        u = np.minimum(np.maximum(a, self._u_lo), self._u_hi).tolist()
        rows: tuple[list[Any], ...] = ([], [], [], [], [], [])
        velocities, poses, odometry, contacts, normals, uniforms = rows
        for i, chair in enumerate(self.chairs):
            u1, u2 = u[i]
            chair.apply_controls(u1, u2)
            velocities.append(chair.advance_world())
            poses.append(chair.world.chair_pose)
            odometry.append(chair.odometry_pose)
            contacts.append(bool(chair.period_contacts))
            noise = chair.laser.noise_rows()
            normals.append(noise[0])
            uniforms.append(noise[1])
        # One stacking call per quantity (not n row copies); the kernel reads these.
        self._true = true = np.array(poses)
        velocity, odom = np.array(velocities), np.array(odometry)
        self._contact = contact = np.array(contacts, dtype=np.bool_)
        self._normals, self._uniforms = np.array(normals), np.array(uniforms)
        # The obstacles' outlines: gathered again only after a reset, or each step where one
        # can be pushed (fixed ones keep their arrays and values from the reset on).
        if self._outlines is None or self._movable.any():
            self._outlines = self._obstacles(
                [chair.world.obstacle_geometry() for chair in self.chairs]
            )
        all_circles, all_segments = self._outlines
        laser, spec = self._laser, self._laser.spec
        obs = self._obs
        rewards = np.empty(n)
        step_kernel(
            laser._occupied,
            laser._safe,
            self._map_frame,
            laser._angles,
            laser._cos,
            laser._sin,
            spec.max_range,
            spec.range_noise_std,
            spec.phantom_probability,
            self._mount,
            true,
            odom,
            velocity,
            contact,
            all_circles,
            self._starts[0],
            all_segments,
            self._starts[1],
            self._normals,
            self._uniforms,
            self._path_frames,
            self._path_circles,
            self._theta_ref,
            self._bounds,
            self._dt,
            self.envs[0].CROSS_TRACK_WEIGHT,
            self.envs[0].COLLISION_PENALTY,
            self._segment,
            self._true_segment,
            self._progress,
            self._ranges,
            obs["pose"],
            obs["velocity"],
            obs["laser"],
            obs["path"],
            self._clamped,
            rewards,
            self._terms,
            self._cross,
        )
        # The two distances TraxEnv takes with Python's math.hypot (see the module's notes).
        hypot = math.hypot
        gx, gy, gr, last = self._goal
        lo, hi = float(self._bounds[6]), float(self._bounds[10])
        path_obs = obs["path"]
        success = np.zeros(n, dtype=np.bool_)
        segment = self._segment.tolist()
        true_segment = self._true_segment.tolist()
        clamped = self._clamped.tolist()
        true_list = true.tolist()
        for i in range(n):
            ex, ey = self._ends[segment[i]]
            x, y = clamped[i]
            path_obs[i, 2] = min(max(hypot(ex - x, ey - y), lo), hi)
            tx, ty, _ = true_list[i]
            success[i] = true_segment[i] == last and hypot(tx - gx, ty - gy) <= gr
        terminations = success | contact
        self._elapsed += 1
        if self.max_episode_steps is None:
            truncations = np.zeros(n, dtype=np.bool_)
        else:
            truncations = self._elapsed >= self.max_episode_steps
        infos = self._step_infos(success)
        ended = np.flatnonzero(terminations | truncations)
        if ended.size:
            final_obs = np.full(n, None, dtype=object)
            final = {key: value.copy() for key, value in obs.items()}
            for i in ended.tolist():
                final_obs[i] = {key: value[i] for key, value in final.items()}
            infos["final_info"] = _select(infos, ended, n)
            infos["final_obs"] = final_obs
            infos["_final_obs"] = infos["_final_info"] = _mask(ended, n)
            for i in ended.tolist():
                seed = self.reseed(i) if self.reseed is not None else None
                self._reset_one(i, seed, None, infos)
        return self._copy_obs(), rewards, terminations, truncations, infos

    def close_extras(self, **kwargs: Any) -> None:
        if not self._closed:
            for env in self.envs:
                env.close()
        self._closed = True

    def render(self):
        gym.logger.warn("TraxVectorEnv does not render; render a TraxEnv")
        return None

    # -- helpers ---------------------------------------------------------------------------------

    def _reset_one(self, i: int, seed: int | None, options, infos: dict[str, Any]) -> None:
        """Reset sub-env i through TraxEnv.reset (the same draws) and take over its state."""
        env = self.envs[i]
        obs, info = env.reset(seed=seed, options=options)
        for key, value in obs.items():
            self._obs[key][i] = value
        self._segment[i] = env._segment
        self._true_segment[i] = env._true_segment
        self._progress[i] = env._progress
        self._elapsed[i] = 0
        self._outlines = None
        self._movable[i] = any(ob.movable for ob in self.chairs[i].world.obstacles)
        for key in INFO_KEYS:
            infos[key][i] = info[key]
        infos["true_pose"][i] = info["true_pose"]
        infos["collision"][i] = info["collision"]
        for name in TERMS:
            infos["reward_terms"][name][i] = info["reward_terms"][name]

    def _blank_infos(self) -> dict[str, Any]:
        n = self.num_envs
        mask = np.ones(n, dtype=np.bool_)
        infos: dict[str, Any] = {
            "time": np.zeros(n),
            "segment": np.zeros(n, dtype=np.int64),
            "true_segment": np.zeros(n, dtype=np.int64),
            "cross_track": np.zeros(n),
            "progress": np.zeros(n),
            "is_success": np.zeros(n, dtype=np.bool_),
            "collision": np.zeros(n, dtype=np.bool_),
            "true_pose": np.zeros((n, 3)),
            "reward_terms": {name: np.zeros(n) for name in TERMS},
        }
        for key in list(infos):
            infos[f"_{key}"] = mask
        for name in TERMS:
            infos["reward_terms"][f"_{name}"] = mask
        return infos

    def _step_infos(self, success: np.ndarray) -> dict[str, Any]:
        n = self.num_envs
        mask = np.ones(n, dtype=np.bool_)
        terms = self._terms
        infos: dict[str, Any] = {
            "time": np.array([chair.world.time for chair in self.chairs]),
            "segment": self._segment.copy(),
            "true_segment": self._true_segment.copy(),
            "cross_track": self._cross.copy(),
            "progress": self._progress.copy(),
            "is_success": success,
            "collision": self._contact.copy(),
            "true_pose": self._true.copy(),
            "reward_terms": {name: terms[:, k].copy() for k, name in enumerate(TERMS)},
        }
        for key in list(infos):
            infos[f"_{key}"] = mask
        for name in TERMS:
            infos["reward_terms"][f"_{name}"] = mask
        return infos

    def _obstacles(self, geometry: list[tuple[np.ndarray, np.ndarray]]):
        """All chairs' obstacle outlines (circles, segments) in two arrays, with each chair's
        first rows in ``_starts``."""
        out = []
        circles, segments = [g[0] for g in geometry], [g[1] for g in geometry]
        for parts, start, empty in zip((circles, segments), self._starts, self._no_obstacles):
            counts = [p.shape[0] for p in parts]
            if not any(counts):
                start[:] = 0
                out.append(empty)
                continue
            np.cumsum(counts, out=start[1:])
            out.append(np.concatenate(parts))
        return out

    def _copy_obs(self) -> dict[str, np.ndarray]:
        return {key: value.copy() for key, value in self._obs.items()}


def _mask(rows: np.ndarray, n: int) -> np.ndarray:
    mask = np.zeros(n, dtype=np.bool_)
    mask[rows] = True
    return mask


def _select(infos: dict[str, Any], rows: np.ndarray, n: int) -> dict[str, Any]:
    """A copy of batched infos, masked to ``rows`` (the ``final_info`` of ended sub-envs)."""
    out: dict[str, Any] = {}
    mask = _mask(rows, n)
    for key, value in infos.items():
        if key.startswith("_"):
            continue
        if isinstance(value, dict):
            out[key] = _select(value, rows, n)
        else:
            out[key] = value.copy()
        out[f"_{key}"] = mask
    return out


def make_vec(name_or_file: Scenario | str | Path, n: int, **kwargs: Any) -> TraxVectorEnv:
    """n chairs on one scenario as a Gymnasium ``VectorEnv`` (:class:`TraxVectorEnv`).

    ``name_or_file``: a registered id (``trax_gym/LTurn-v0``), a shipped scenario's, ladder
    level's or building's name (``LTurn``, ``Ladder07``), a scenario file, or a Scenario. The
    time limit is the registered ``max_episode_steps`` (a file's or a Scenario's own time limit);
    ``max_episode_steps=`` overrides it (None: none). Other keywords: see TraxVectorEnv.
    """
    import trax_gym  # noqa: F401 - registers the ids

    if isinstance(name_or_file, Scenario):
        kwargs.setdefault("max_episode_steps", name_or_file.max_episode_steps)
        return TraxVectorEnv(name_or_file, n, **kwargs)
    text = str(name_or_file)
    if text.endswith((".yaml", ".yml")) or Path(text).is_file():
        from trax_gym.scenarios import load_scenario

        scenario = load_scenario(text)  # errors name the file, the field and the value
        kwargs.setdefault("max_episode_steps", scenario.max_episode_steps)
        return TraxVectorEnv(scenario, n, **kwargs)
    env_id = text if text.startswith("trax_gym/") else f"trax_gym/{text}-v0"
    if env_id not in gym.registry:
        raise ValueError(
            f"unknown scenario {text!r}: neither a registered id ({env_id}) nor a scenario file"
        )
    spec = gym.registry[env_id]
    if spec.entry_point != "trax_gym.envs.trax_env:TraxEnv":
        raise ValueError(f"{env_id} is not a simulated scenario (entry point {spec.entry_point})")
    kwargs.setdefault("max_episode_steps", spec.max_episode_steps)
    return TraxVectorEnv(spec.kwargs["scenario"], n, **kwargs)
