"""Scenarios as data: a map, a global path, a start pose, unmapped obstacles, a profile, a limit.

A scenario file (``envs/*.yaml`` or any user file)::

    name: StraightCorridor                    # the env id becomes trax_gym/StraightCorridor-v0
    description: A straight 12 m corridor.
    map: ../maps/straight_corridor.yaml       # map_server YAML, relative to this file
    checkpoints: [[0.6, 0.9, 0.4], [12.0, 0.9, 0.4]]   # x, y, radius [m], or a path file
    start: [0.6, 0.9, 0.0]                    # x, y, θ of the rear-axle middle [m, m, rad]
    obstacles:                                # optional, fixed: seen only by the laser
      - {kind: box, x: 5.0, y: 0.5, yaw: 0.3, length: 0.6, width: 0.6}
    random_obstacles:                         # optional, drawn at every reset
      count: [1, 3]
      kind: box
      size: [0.45, 0.6]                       # side (box) or diameter (circle) [m]
      along: [3.0, 10.0]                      # distance along the path [m]
      lateral: [-0.6, 0.6]                    # offset left of the path [m]
      min_offset: 0.2                         # least |offset| [m]
      keep_clear: 0.5                         # from the start footprint and the goal [m]
      spacing: 1.0                            # clear distance between obstacles [m]
    profile: trax                             # shipped name or a file, relative to this file
    profile_overrides: {truth: {slip_std: 0.01}}
    time_limit: 90.0                          # [s]; truncation at registration
    assessment: {feasible: true, ...}         # optional, informative: a generator's verdict
                                              # and difficulty metrics (into ``params``)

Every key is checked; an error names the file, the field and the value — the map's, profile's
or path file's own name for a fault inside one of those. Limits: at most :data:`MAX_OBSTACLES`
fixed obstacles and :data:`MAX_RANDOM_OBSTACLES` random ones. Random obstacles are
rejection-sampled (50 tries per obstacle), so a crowded spec may place fewer than a reset drew; a
spec whose probe draw (seed 0) of its high count places fewer than its low count is refused.
"""

from __future__ import annotations

import bisect
import dataclasses
import math
import weakref
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

import numpy as np

from trax_gym.config import ConfigError, check, check_finite, from_mapping, load_yaml
from trax_gym.maps import GlobalPath, GridMap, load_map
from trax_gym.sim.world import Obstacle
from trax_gym.vehicle import VehicleProfile, load_profile

MAX_OBSTACLES = 1000
"""Most fixed obstacles in a scenario file [-]."""
MAX_RANDOM_OBSTACLES = 100
"""Largest ``random_obstacles.count`` [-]: each is rejection-sampled with up to 50 tries."""

_KEYS = (
    "name",
    "description",
    "map",
    "checkpoints",
    "start",
    "obstacles",
    "random_obstacles",
    "profile",
    "profile_overrides",
    "time_limit",
    "assessment",
)


@dataclass(frozen=True)
class RandomObstacles:
    """Unmapped obstacles drawn at reset, placed relative to the global path."""

    count: tuple[int, int]
    """Number of obstacles, [low, high] inclusive."""
    kind: Literal["box", "circle"] = "box"
    size: tuple[float, float] = (0.45, 0.6)
    """Side of a square box, or diameter of a circle [m], [low, high]."""
    along: tuple[float, float] = (2.0, 8.0)
    """Distance along the path from its first checkpoint [m], [low, high]."""
    lateral: tuple[float, float] = (-0.5, 0.5)
    """Offset left of the path [m], [low, high]."""
    min_offset: float = 0.0
    """Least |offset| from the path [m]: above 0, obstacles stand beside the path and leave
    the other side open."""
    keep_clear: float = 0.5
    """Least distance from the start footprint and from the last checkpoint's circle [m]."""
    spacing: float = 0.05
    """Least clear distance between two obstacles [m] (their bounding circles): above the
    chair's width, a draw cannot wall the passage off with two obstacles side by side."""
    movable: bool = False

    def __post_init__(self) -> None:
        lo, hi = self.count
        check(0 <= lo <= hi, "count", list(self.count), "must be [low, high], 0 <= low <= high")
        check(
            hi <= MAX_RANDOM_OBSTACLES,
            "count",
            list(self.count),
            f"over the limit of {MAX_RANDOM_OBSTACLES} obstacles",
        )
        for name in ("size", "along", "lateral"):
            a, b = getattr(self, name)
            check_finite(f"{name}[0]", a)
            check_finite(f"{name}[1]", b)
            check(a <= b, name, [a, b], "must be [low, high] with low <= high")
        check(self.size[0] > 0, "size", list(self.size), "must be > 0")
        check_finite("keep_clear", self.keep_clear, nonneg=True)
        check_finite("min_offset", self.min_offset, nonneg=True)
        check_finite("spacing", self.spacing, nonneg=True)


@dataclass(frozen=True, eq=False)
class Scenario:
    """A narrow-passage scenario; built by :func:`load_scenario` or directly (generators)."""

    name: str
    grid: GridMap
    path: GlobalPath
    start: tuple[float, float, float]
    profile: VehicleProfile
    time_limit: float
    """Episode time limit [s]."""
    obstacles: tuple[Obstacle, ...] = ()
    random_obstacles: RandomObstacles | None = None
    description: str = ""
    source: str = ""
    """The file it came from, if any."""
    params: dict[str, Any] = field(default_factory=dict)
    """Generator parameters, if generated (e.g. corridor and door widths)."""

    @property
    def max_episode_steps(self) -> int:
        """The time limit in control periods."""
        return math.ceil(self.time_limit * self.profile.rates.control_hz - 1e-9)

    def validate(self) -> None:
        """Raise ConfigError if a checkpoint lies in a wall, the goal (last checkpoint) in a fixed
        obstacle, or the start pose is in collision.

        An intermediate checkpoint may stand under an obstacle (thesis Fig. 5.1: the chair
        switches segments by the distance rule of §5.2); the goal must be reachable."""
        grid = self.grid
        for i, cp in enumerate(self.path.checkpoints):
            if grid.is_occupied(np.array([cp.x, cp.y])):
                raise ConfigError(
                    "checkpoint centre lies in a wall or outside the map",
                    field=f"checkpoints[{i}]",
                    value=[cp.x, cp.y, cp.radius],
                    source=self.source,
                )
            last = i == len(self.path.checkpoints) - 1
            if last and _obstacles_hit(self.obstacles, np.array([[cp.x, cp.y]])):
                raise ConfigError(
                    "the goal (last checkpoint) lies inside a fixed obstacle: it cannot be reached",
                    field=f"checkpoints[{i}]",
                    value=[cp.x, cp.y, cp.radius],
                    source=self.source,
                )
        corners = footprint_points(self.profile, self.start)
        if grid.is_occupied(corners).any() or _obstacles_hit(self.obstacles, corners):
            raise ConfigError(
                "the chair's footprint at the start pose is in collision",
                field="start",
                value=list(self.start),
                source=self.source,
            )

    def draw_obstacles(self, rng: np.random.Generator) -> tuple[Obstacle, ...]:
        """The fixed obstacles plus a draw of the random ones (rejection-sampled clear of walls,
        the start footprint, the goal and each other).

        The tests of a candidate run cheapest first (goal, the other obstacles, the start
        footprint, then the walls) and an Obstacle is built only for one that passed the first
        three; the decision is the same conjunction in any order, so a seed draws the same
        obstacles as the plain loop.
        """
        spec = self.random_obstacles
        if spec is None:
            return self.obstacles
        n = int(rng.integers(spec.count[0], spec.count[1] + 1))
        placed: list[Obstacle] = []
        start_pts = _start_points(self)
        along = _along_table(self)
        (scx, scy), start_radius = _start_circle(self)
        goal = self.path.checkpoints[-1]
        box = spec.kind == "box"
        for _ in range(50 * max(n, 1)):
            if len(placed) == n:
                break
            s = rng.uniform(*spec.along)
            off = rng.uniform(*spec.lateral)
            size = rng.uniform(*spec.size)
            if abs(off) < spec.min_offset:
                continue
            x, y, heading = _point_along(along, s)
            x, y = x - off * math.sin(heading), y + off * math.cos(heading)
            yaw = rng.uniform(-math.pi, math.pi)
            reach = 0.5 * size * (math.sqrt(2.0) if box else 1.0)
            if math.hypot(x - goal.x, y - goal.y) < reach + goal.radius + spec.keep_clear:
                continue
            if any(math.hypot(x - o.x, y - o.y) < reach + _reach(o) + spec.spacing for o in placed):
                continue
            # The start footprint: no point of it is nearer than the distance to the circle
            # around it; only a candidate that comes close enough is tested point by point.
            near = reach + spec.keep_clear
            if math.hypot(x - scx, y - scy) - start_radius <= near + 1e-9 and (
                np.min(np.hypot(*(start_pts - [x, y]).T)) < near
            ):
                continue
            if box:
                ob = Obstacle(
                    kind="box", x=x, y=y, yaw=yaw, length=size, width=size, movable=spec.movable
                )
            else:
                ob = Obstacle(kind="circle", x=x, y=y, radius=size / 2, movable=spec.movable)
            if not _clear_of_walls(self.grid, ob, reach):
                continue
            placed.append(ob)
        return self.obstacles + tuple(placed)


_START_POINTS: weakref.WeakKeyDictionary[Scenario, np.ndarray] = weakref.WeakKeyDictionary()


def _start_points(scenario: Scenario) -> np.ndarray:
    """The start footprint's outline points [k, 2] (computed once per scenario)."""
    pts = _START_POINTS.get(scenario)
    if pts is None:
        pts = _START_POINTS[scenario] = footprint_points(scenario.profile, scenario.start)
    return pts


def _start_circle(scenario: Scenario) -> tuple[tuple[float, float], float]:
    """A circle around the start footprint's outline points: (centre, radius) [m]."""
    circle = _START_CIRCLES.get(scenario)
    if circle is None:
        pts = _start_points(scenario)
        centre = pts.mean(axis=0)
        radius = float(np.max(np.hypot(*(pts - centre).T)))
        circle = _START_CIRCLES[scenario] = ((float(centre[0]), float(centre[1])), radius)
    return circle


_START_CIRCLES: weakref.WeakKeyDictionary[Scenario, tuple] = weakref.WeakKeyDictionary()
_ALONG: weakref.WeakKeyDictionary[Scenario, tuple] = weakref.WeakKeyDictionary()


def _along_table(scenario: Scenario) -> tuple[list[float], list[float], list[float], list]:
    """What :func:`point_along` derives from the path, as plain floats (once per scenario):
    the segments' end distances, lengths and headings, and the checkpoint centres."""
    table = _ALONG.get(scenario)
    if table is None:
        path = scenario.path
        table = _ALONG[scenario] = (
            np.cumsum(path.segment_lengths).tolist(),
            np.asarray(path.segment_lengths, dtype=float).tolist(),
            np.asarray(path.theta_ref, dtype=float).tolist(),
            np.asarray(path.points, dtype=float).tolist(),
        )
    return table


def _point_along(table, s: float) -> tuple[float, float, float]:
    """:func:`point_along` from :func:`_along_table`'s floats: the same arithmetic, the same
    result to the bit, without an array sum and search per call."""
    ends, lengths, theta, points = table
    i = min(bisect.bisect_left(ends, s), len(ends) - 1)
    into = s - (ends[i] - lengths[i])
    th = theta[i]
    p = points[i]
    return p[0] + into * math.cos(th), p[1] + into * math.sin(th), th


_FIELD_SLACK = math.sqrt(2.0) - 0.5
"""[cells] The clearance field (cell-centre distance transform minus half a cell) overstates
the distance from a cell's centre by up to (1/√2 − 1/2) cell (diagonal neighbours), and a point
lies up to 1/√2 cell from its cell's centre: field − this slack bounds any point's clearance."""


def _clear_of_walls(grid: GridMap, ob: Obstacle, reach: float) -> bool:
    """Whether the obstacle's outline and centre lie on free cells of the map (the draw's wall
    test). Decided from the clearance field at the centre where that is conclusive (every point
    within ``reach`` free, or the centre occupied), from the outline's cells otherwise."""
    res, ox, oy, c, s = grid.frame
    dx, dy = ob.x - ox, ob.y - oy
    col = math.floor((c * dx + s * dy) / res)
    row = math.floor((-s * dx + c * dy) / res)
    rows, cols = grid.shape
    if not (0 <= row < rows and 0 <= col < cols) or grid.occupied[row, col]:
        return False
    if grid.clearance_field[row, col] - _FIELD_SLACK * res > reach:
        return True
    return not grid.is_occupied(obstacle_outline(ob)).any()


def _reach(ob: Obstacle) -> float:
    return ob.radius if ob.kind == "circle" else 0.5 * math.hypot(ob.length, ob.width)


def obstacle_outline(ob: Obstacle, n: int = 12) -> np.ndarray:
    """The obstacle's outline as a polygon [k, 2] in the world frame, counter-clockwise: a box's
    corners with its edge midpoints between them, or n points on a circle."""
    if ob.kind == "circle":
        a = np.linspace(0.0, 2.0 * math.pi, n, endpoint=False)
        return np.column_stack((ob.x + ob.radius * np.cos(a), ob.y + ob.radius * np.sin(a)))
    corners = ob.vertices()
    mids = 0.5 * (corners + np.roll(corners, -1, axis=0))
    v = np.stack((corners, mids), axis=1).reshape(-1, 2)
    c, s = math.cos(ob.yaw), math.sin(ob.yaw)
    return np.column_stack((ob.x + c * v[:, 0] - s * v[:, 1], ob.y + s * v[:, 0] + c * v[:, 1]))


def footprint_points(profile: VehicleProfile, pose, spacing: float = 0.05) -> np.ndarray:
    """Points on the chair's footprint outline at pose, every ``spacing`` metres [k, 2]."""
    corners = profile.geometry.corners
    pts = []
    for a, b in zip(corners, np.roll(corners, -1, axis=0)):
        k = max(1, math.ceil(np.hypot(*(b - a)) / spacing))
        pts.append(a + np.linspace(0.0, 1.0, k, endpoint=False)[:, None] * (b - a))
    body = np.concatenate(pts)
    c, s = math.cos(pose[2]), math.sin(pose[2])
    return np.column_stack(
        (pose[0] + c * body[:, 0] - s * body[:, 1], pose[1] + s * body[:, 0] + c * body[:, 1])
    )


def _obstacles_hit(obstacles: tuple[Obstacle, ...], points: np.ndarray) -> bool:
    for ob in obstacles:
        d = points - [ob.x, ob.y]
        if ob.kind == "circle":
            if np.any(np.hypot(d[:, 0], d[:, 1]) <= ob.radius):
                return True
            continue
        c, s = math.cos(ob.yaw), math.sin(ob.yaw)
        u, v = c * d[:, 0] + s * d[:, 1], -s * d[:, 0] + c * d[:, 1]
        if np.any((np.abs(u) <= ob.length / 2) & (np.abs(v) <= ob.width / 2)):
            return True
    return False


def point_along(path: GlobalPath, s: float) -> tuple[float, float, float]:
    """(x, y, heading) at distance s [m] along the path through its checkpoint centres."""
    ends = np.cumsum(path.segment_lengths)
    i = min(int(np.searchsorted(ends, s)), path.n_segments - 1)
    into = s - (ends[i] - path.segment_lengths[i])
    th = float(path.theta_ref[i])
    p = path.points[i]
    return float(p[0] + into * math.cos(th)), float(p[1] + into * math.sin(th)), th


def load_scenario(path: str | Path) -> Scenario:
    """Load and validate a scenario file; the map and profile are resolved relative to it."""
    path = Path(path)
    data = load_yaml(path)
    src = str(path)
    try:
        return _from_mapping(data, path.parent, src)
    except ConfigError as exc:
        raise exc.located(source=src) from None


def _from_mapping(data: dict[str, Any], base: Path, src: str) -> Scenario:
    from trax_gym.config import reject_unknown

    reject_unknown(data.keys(), _KEYS, "")
    for key in ("name", "map", "checkpoints", "start", "time_limit"):
        if key not in data:
            raise ConfigError("missing required key", field=key)
    name = data["name"]
    if not isinstance(name, str) or not name.isidentifier():
        raise ConfigError(
            "must be an identifier-like name (letters, digits, _)", field="name", value=name
        )
    map_ref = data["map"]
    if not isinstance(map_ref, str):
        raise ConfigError("must be the path of a map_server YAML file", field="map", value=map_ref)
    map_path = base / map_ref
    if not map_path.is_file():
        raise ConfigError("map file not found", field="map", value=str(map_path))
    grid = load_map(map_path)
    checkpoints = data["checkpoints"]
    if isinstance(checkpoints, str):  # a path file of its own, relative to the scenario
        path_file = base / checkpoints
        if not path_file.is_file():
            raise ConfigError("path file not found", field="checkpoints", value=str(path_file))
        path = GlobalPath.from_yaml(path_file)
    else:
        path = GlobalPath.from_mapping({"checkpoints": checkpoints})
    start = data["start"]
    if (
        not isinstance(start, list)
        or len(start) != 3
        or not all(
            isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)
            for v in start
        )
    ):
        raise ConfigError("must be three finite numbers [x, y, θ]", field="start", value=start)
    profile_ref = data.get("profile", "trax")
    if not isinstance(profile_ref, str):
        raise ConfigError("must be a profile name or file", field="profile", value=profile_ref)
    as_file = base / profile_ref
    if as_file.suffix in (".yaml", ".yml") and not as_file.is_file():
        raise ConfigError("profile file not found", field="profile", value=str(as_file))
    try:
        profile = load_profile(as_file if as_file.suffix in (".yaml", ".yml") else profile_ref)
    except ConfigError as exc:
        raise exc.located(prefix="profile") from None
    overrides = data.get("profile_overrides") or {}
    if not isinstance(overrides, dict):
        raise ConfigError("must be a mapping", field="profile_overrides", value=overrides)
    try:
        profile = profile.with_overrides(overrides)
    except ConfigError as exc:
        raise exc.located(prefix="profile_overrides") from None
    obstacles = []
    items = data.get("obstacles") or []
    if not isinstance(items, list):
        raise ConfigError("must be a list of obstacles", field="obstacles", value=items)
    if len(items) > MAX_OBSTACLES:
        raise ConfigError(
            f"{len(items)} obstacles, over the limit of {MAX_OBSTACLES}", field="obstacles"
        )
    for i, item in enumerate(items):
        obstacles.append(from_mapping(Obstacle, item, where=f"obstacles[{i}]"))
    random_spec = None
    if data.get("random_obstacles") is not None:
        random_spec = from_mapping(
            RandomObstacles, data["random_obstacles"], where="random_obstacles"
        )
    time_limit = data["time_limit"]
    if (
        isinstance(time_limit, bool)
        or not isinstance(time_limit, (int, float))
        or not (math.isfinite(time_limit) and time_limit > 0)
    ):
        raise ConfigError("must be a number of seconds > 0", field="time_limit", value=time_limit)
    assessment = data.get("assessment") or {}
    if not isinstance(assessment, dict):
        raise ConfigError("must be a mapping", field="assessment", value=assessment)
    scenario = Scenario(
        name=name,
        grid=grid,
        path=path,
        start=(float(start[0]), float(start[1]), float(start[2])),
        profile=profile,
        time_limit=float(time_limit),
        obstacles=tuple(obstacles),
        random_obstacles=random_spec,
        description=str(data.get("description", "")),
        source=src,
        params=dict(assessment),
    )
    scenario.validate()
    if random_spec is not None:
        _check_fit(scenario, random_spec)
    return scenario


def _check_fit(scenario: Scenario, spec: RandomObstacles) -> None:
    """Refuse a spec that cannot fit its low count: a probe draw (seed 0) of the high count must
    place at least the low count. (Rejection sampling may place fewer than a reset drew.)"""
    lo, hi = spec.count
    probe = dataclasses.replace(
        scenario, random_obstacles=dataclasses.replace(spec, count=(hi, hi))
    )
    placed = len(probe.draw_obstacles(np.random.default_rng(0))) - len(scenario.obstacles)
    if placed < lo:
        raise ConfigError(
            f"only {placed} of {hi} obstacles fit in a probe draw (seed 0), fewer than the low "
            f"count {lo}: lower count, widen along/lateral, or lower size/spacing/keep_clear",
            field="random_obstacles.count",
            value=list(spec.count),
        )
