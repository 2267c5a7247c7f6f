"""Feasibility and difficulty of a route (start pose + checkpoints) on any map.

:func:`route_verdict` says whether the chair's footprint and turning radius can drive a route
forward, and returns the swept path it found (the *witness path*); :func:`route_metrics` measures
the five difficulty metrics of BARN (Perille et al. 2020, "Benchmarking Metric Ground
Navigation") along the route, with the narrowest door, the narrowest corridor and the sharpest
turn. Both work on generated floors (:mod:`trax_gym.scenarios.buildings`) and on the real maps
of the ``real`` suite alike; the ladder's passages keep their own exact manoeuvre search
(:mod:`trax_gym.scenarios.ladder`), and both share :mod:`trax_gym.scenarios.sweep`.

Lengths in metres, angles in radians (degrees only in printed text).
"""

from __future__ import annotations

import heapq
import itertools
import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy import ndimage
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import dijkstra

from trax_gym.maps import GlobalPath, GridMap
from trax_gym.maps.grid_map import OCCUPIED
from trax_gym.scenarios.sweep import body_points, pose_clearance, steering_limits
from trax_gym.vehicle import VehicleProfile

STEP = 0.3
"""Length of one lattice primitive, along the rear axle's path [m]."""
SAMPLE = 0.03
"""Sampling of each primitive for the footprint check [m]."""
HEADING_BINS = 72
"""Heading cells of the lattice's closed set (5°) [-]."""
CELL = 0.1
"""Position cells of the lattice's closed set [m]."""
MARGIN = 0.05
"""Least clearance of every footprint outline point on the witness path [m] (cell-quantised
as GridMap.clearance_field: about two cells' width on a 0.05 m map). The margin keeps room for a
tracker's error of a few centimetres; a route that only clears with less is called infeasible."""
MAX_EXPANSIONS = 60_000
"""Lattice nodes expanded before the search gives up [-]."""
WEIGHT = 2.0
"""Weight of the heuristic (weighted A*: faster, the path at most this factor longer) [-]."""
RAY_RANGE = 10.0
"""Range of the rays of the visibility metrics [m]."""
RAYS = 36
"""Ray directions of the visibility and dispersion metrics (every 10°) [-]."""
DISPERSION_RADIUS = 3.0
"""Radius within which dispersion counts open and closed rays [m]."""
METRIC_SPACING = 0.1
"""Spacing of the route samples for the metrics [m]."""


@dataclass(frozen=True)
class SweptPath:
    """A forward drive of the ideal tricycle: rear-axle poses and the curvature driven there."""

    poses: np.ndarray
    """Poses (x, y, θ) [k, 3], every ≈ :data:`SAMPLE` of rear-axle travel."""
    curvature: np.ndarray
    """Curvature tan φ / L driven from each pose on [1/m] [k]."""
    clearance: float
    """Least clearance of the footprint outline along the drive [m] (cell-quantised)."""

    @property
    def length(self) -> float:
        d = np.diff(self.poses[:, :2], axis=0)
        return float(np.hypot(d[:, 0], d[:, 1]).sum())


@dataclass(frozen=True)
class Verdict:
    """Whether the route can be driven, why, and the swept path that shows it."""

    feasible: bool
    reason: str
    path: SweptPath | None
    expansions: int
    """Lattice nodes expanded [-] (0 when a necessary condition already failed)."""


def _check_origin(grid: GridMap) -> tuple[float, float]:
    ox, oy, yaw = grid.origin
    if yaw != 0.0:
        raise ValueError(f"map {grid.name!r}: origin yaw {yaw} unsupported (must be 0)")
    return float(ox), float(oy)


def _geodesic(grid: GridMap, free: np.ndarray, goal: tuple[float, float]) -> np.ndarray:
    """Shortest 8-connected distance [m] over the cells ``free`` from the cell of ``goal`` (inf
    where it cannot be reached)."""
    rows, cols = free.shape
    ox, oy = _check_origin(grid)
    res = grid.resolution
    idx = np.full(free.shape, -1, dtype=np.int64)
    nodes = np.flatnonzero(free.ravel())
    idx.ravel()[nodes] = np.arange(nodes.size)
    gr = min(max(int((goal[1] - oy) / res), 0), rows - 1)
    gc = min(max(int((goal[0] - ox) / res), 0), cols - 1)
    out = np.full(free.shape, np.inf)
    if idx[gr, gc] < 0:
        return out
    src, dst, w = [], [], []
    for dr, dc in ((0, 1), (1, 0), (1, 1), (1, -1)):
        a = idx[max(0, -dr) : rows - max(0, dr), max(0, -dc) : cols - max(0, dc)]
        b = idx[max(0, dr) : rows - max(0, -dr), max(0, dc) : cols - max(0, -dc)]
        ok = (a >= 0) & (b >= 0)
        src.append(a[ok])
        dst.append(b[ok])
        w.append(np.full(int(ok.sum()), res * math.hypot(dr, dc)))
    s, d, ww = np.concatenate(src), np.concatenate(dst), np.concatenate(w)
    graph = coo_matrix((ww, (s, d)), shape=(nodes.size, nodes.size)).tocsr()
    dist = dijkstra(graph, directed=False, indices=int(idx[gr, gc]))
    out.ravel()[nodes] = dist
    return out


class _Lattice:
    """Forward primitives of the ideal tricycle: arcs of STEP at five steering angles."""

    def __init__(self, profile: VehicleProfile):
        right, left = steering_limits(profile)
        self.phi = np.array([-right, -0.5 * right, 0.0, 0.5 * left, left])
        self.kappa = np.tan(self.phi) / profile.geometry.wheelbase
        n = math.ceil(STEP / SAMPLE)
        s = np.linspace(0.0, STEP, n + 1)[1:]
        k = self.kappa[:, None]
        dth = k * s
        safe = np.where(np.abs(k) > 1e-12, k, 1.0)
        dx = np.where(np.abs(k) > 1e-12, np.sin(dth) / safe, s)
        dy = np.where(np.abs(k) > 1e-12, (1.0 - np.cos(dth)) / safe, 0.0)
        self.offsets = np.stack((dx, dy, dth), axis=-1)  # [5, n, 3] in the start's frame


def route_verdict(
    grid: GridMap,
    path: GlobalPath,
    start: tuple[float, float, float],
    profile: VehicleProfile,
    *,
    margin: float = MARGIN,
    max_expansions: int = MAX_EXPANSIONS,
) -> Verdict:
    """Whether the chair can drive the route forward from ``start`` through every checkpoint.

    1. Width (necessary): the footprint holds the disc of radius w/2 (w its width) centred at
       x_c = (front − rear_overhang)/2 on its centre line, so that point must stay where the
       clearance is ≥ w/2 − one cell (cell quantisation). If no
       such cells join the start to each checkpoint in turn, the route is infeasible — whatever
       the steering (reason "no gap of the footprint's width …").
    2. Path: a weighted A* (weight :data:`WEIGHT`) over a lattice of forward arcs of
       :data:`STEP` at the steering angles −φ_R, −φ_R/2, 0, φ_L/2, φ_L (the locks of the
       profile's steering model; curvature κ = tan φ / L), from the start pose; a node is the
       pose and the segment being followed, switched as the environment does (§5.2 rules (a)
       and (b), :meth:`GlobalPath.switch_segment`); the closed set is cells of
       :data:`CELL` × 5° per segment. An arc is kept when every footprint outline point
       (corners, every ≤ 0.1 m along the edges, abreast of the rear axle) at every
       :data:`SAMPLE` of it has clearance ≥ ``margin`` on the map. The heuristic is the
       8-connected geodesic distance to the next checkpoint over the cells with clearance ≥
       the rear overhang, plus the checkpoint-to-checkpoint lengths still ahead. The goal is
       the environment's: on the last segment, inside the last checkpoint's circle.

    Feasible when the search reaches the goal; the witness path is then ``Verdict.path``.
    Infeasible when the width test fails (certain), or the search exhausts its lattice or
    :data:`MAX_EXPANSIONS` (no forward drive of this lattice with this margin was found: a
    finer lattice, reversing or less margin may still pass a borderline case). Unmapped
    obstacles are not on the map, so they do not count (as in the ladder's verdict).
    """
    ox, oy = _check_origin(grid)
    res = grid.resolution
    field = grid.clearance_field
    g = profile.geometry
    hw = 0.5 * g.width
    x_c = 0.5 * (g.front - g.rear_overhang)
    disc = field >= hw - 0.71 * res  # a cell centre is within res·√2/2 of its points
    labels, _ = ndimage.label(disc, structure=np.ones((3, 3)))
    cps = path.checkpoints

    def label_at(x: float, y: float) -> int:
        r, c = int((y - oy) / res), int((x - ox) / res)
        if 0 <= r < labels.shape[0] and 0 <= c < labels.shape[1]:
            return int(labels[r, c])
        return 0

    here = label_at(start[0] + x_c * math.cos(start[2]), start[1] + x_c * math.sin(start[2]))
    if here == 0:
        return Verdict(False, "the footprint does not fit at the start pose", None, 0)
    rr, cc = np.nonzero(labels == here)
    cx, cy = ox + (cc + 0.5) * res, oy + (rr + 0.5) * res
    for i, cp in enumerate(cps):
        # the centre x_c lies within radius + x_c of a checkpoint its rear axle is in
        if not np.any(np.hypot(cx - cp.x, cy - cp.y) <= cp.radius + x_c):
            return Verdict(
                False,
                f"no gap of the footprint's width ({g.width:.2f} m) leads to checkpoint {i} "
                f"({cp.x:.2f}, {cp.y:.2f})",
                None,
                0,
            )

    body = body_points(profile, 0.1)
    lattice = _Lattice(profile)
    rear_free = field >= g.rear_overhang
    geo = [_geodesic(grid, rear_free, (cp.x, cp.y)) for cp in cps]
    seg_len = path.segment_lengths
    ahead = np.concatenate((np.cumsum(seg_len[::-1])[::-1][1:], [0.0]))  # after checkpoint i+1

    def heuristic(x: float, y: float, seg: int) -> float:
        r = min(max(int((y - oy) / res), 0), field.shape[0] - 1)
        c = min(max(int((x - ox) / res), 0), field.shape[1] - 1)
        d = geo[seg + 1][r, c]
        if not math.isfinite(d):
            d = math.hypot(x - cps[seg + 1].x, y - cps[seg + 1].y) + 5.0
        return float(d + ahead[seg])

    seg0 = path.switch_segment(0, start[:2])
    nodes: list[tuple[float, float, float, int, int, int, float]] = [
        (float(start[0]), float(start[1]), float(start[2]), seg0, -1, -1, math.inf)
    ]  # x, y, θ, segment, parent, primitive, least clearance so far
    if path.reached_goal(start[:2], seg0):
        return Verdict(True, "ok: the start is at the goal", _swept(nodes, 0, lattice), 0)
    heap = [(WEIGHT * heuristic(*start[:2], seg0), 0.0, 0)]
    closed: set[tuple[int, int, int, int]] = set()
    expansions = 0
    n_prim = lattice.offsets.shape[0]
    while heap and expansions < max_expansions:
        _, cost, i = heapq.heappop(heap)
        x, y, th, seg, _, _, clear = nodes[i]
        key = (seg, round(x / CELL), round(y / CELL), round(th / (2 * math.pi) * HEADING_BINS))
        if key in closed:
            continue
        closed.add(key)
        expansions += 1
        c, s = math.cos(th), math.sin(th)
        off = lattice.offsets
        px = x + c * off[..., 0] - s * off[..., 1]
        py = y + s * off[..., 0] + c * off[..., 1]
        pth = th + off[..., 2]
        cl = pose_clearance(field, px, py, pth, body, res, (ox, oy)).min(axis=1)
        for j in range(n_prim):
            if cl[j] < margin:
                continue
            sg = seg
            goal = False
            for k in range(px.shape[1]):
                sg = path.switch_segment(sg, (px[j, k], py[j, k]))
                if path.reached_goal((px[j, k], py[j, k]), sg):
                    goal = True
                    break
            t = math.atan2(math.sin(pth[j, -1]), math.cos(pth[j, -1]))
            nodes.append((float(px[j, -1]), float(py[j, -1]), t, sg, i, j, min(clear, cl[j])))
            if goal:
                swept = _swept(nodes, len(nodes) - 1, lattice)
                return Verdict(
                    True,
                    f"ok: forward drive of {swept.length:.1f} m clears by {swept.clearance:.2f} m",
                    swept,
                    expansions,
                )
            step_cost = STEP * (1.0 + 0.2 * abs(lattice.phi[j]) / 0.6)
            g_new = cost + step_cost
            f_new = g_new + WEIGHT * heuristic(float(px[j, -1]), float(py[j, -1]), sg)
            heapq.heappush(heap, (f_new, g_new, len(nodes) - 1))
    why = "exhausted the lattice" if not heap else f"gave up after {expansions} expansions"
    return Verdict(
        False,
        f"no forward drive clears by {margin:.2f} m (the search {why})",
        None,
        expansions,
    )


def _swept(nodes, last: int, lattice: _Lattice) -> SweptPath:
    chain = []
    i = last
    while i >= 0:
        chain.append(i)
        i = nodes[i][4]
    chain.reverse()
    x0, y0, th0 = nodes[chain[0]][:3]
    poses = [np.array([[x0, y0, th0]])]
    kappa: list[np.ndarray] = []
    for a, b in itertools.pairwise(chain):
        x, y, th = nodes[a][:3]
        j = nodes[b][5]
        off = lattice.offsets[j]
        c, s = math.cos(th), math.sin(th)
        poses.append(
            np.column_stack(
                (
                    x + c * off[:, 0] - s * off[:, 1],
                    y + s * off[:, 0] + c * off[:, 1],
                    th + off[:, 2],
                )
            )
        )
        kappa.append(np.full(off.shape[0], lattice.kappa[j]))
    all_poses = np.concatenate(poses)
    all_poses[:, 2] = np.unwrap(all_poses[:, 2])
    curv = np.concatenate([*kappa, np.zeros(1)]) if kappa else np.zeros(1)
    clear = min(float(nodes[k][6]) for k in chain[1:]) if len(chain) > 1 else math.inf
    return SweptPath(poses=all_poses, curvature=curv, clearance=clear)


# -- difficulty metrics -------------------------------------------------------------------------


def _rays(grid: GridMap, points: np.ndarray, angles: np.ndarray, reach: float) -> np.ndarray:
    """Free length [m] of rays from points [n, 2] at angles [m] up to ``reach`` → [n, m]
    (marched every half cell; a ray ends half a step before its first occupied or unknown cell,
    the map's edge or at ``reach``; the edge is found to ± a quarter cell)."""
    step = 0.5 * grid.resolution
    s = step * np.arange(1, math.ceil(reach / step) + 1)
    px = points[:, 0, None, None] + np.cos(angles)[None, :, None] * s
    py = points[:, 1, None, None] + np.sin(angles)[None, :, None] * s
    hit = grid.is_occupied(np.stack((px, py), axis=-1))
    first = np.where(hit.any(axis=-1), hit.argmax(axis=-1), s.size)
    return np.where(first < s.size, s[np.minimum(first, s.size - 1)] - 0.5 * step, reach)


def route_samples(path: GlobalPath, spacing: float = METRIC_SPACING) -> np.ndarray:
    """Points every ≈ spacing along the checkpoint polyline, with its heading [k, 3]."""
    out = []
    for i in range(path.n_segments):
        a, b = path.points[i], path.points[i + 1]
        n = max(1, math.ceil(float(np.hypot(*(b - a))) / spacing))
        t = np.linspace(0.0, 1.0, n, endpoint=False)[:, None]
        p = a + t * (b - a)
        out.append(np.column_stack((p, np.full(n, path.theta_ref[i]))))
    end = path.points[-1]
    out.append(np.array([[end[0], end[1], path.theta_ref[-1]]]))
    return np.concatenate(out)


def route_metrics(
    grid: GridMap, path: GlobalPath, doors: list[tuple[float, float]] | None = None
) -> dict[str, Any]:
    """BARN's five difficulty metrics along the route, and its narrowest places.

    The route is the polyline through the checkpoint centres (where the person giving the
    chair its path meant it to go), sampled every :data:`METRIC_SPACING`: points p_1 … p_n.
    With d(p) the distance from p to the nearest occupied or unknown cell (exact Euclidean
    distance transform of the map) and r(p, α) the free length of the ray from p at angle α
    (up to :data:`RAY_RANGE`), over α_j = 2πj / 36:

    - ``distance_to_closest_obstacle`` = (1/n) Σ_i d(p_i) [m] (BARN: the lower, the harder);
    - ``average_visibility`` = (1/n) Σ_i (1/36) Σ_j r(p_i, α_j) [m];
    - ``dispersion`` = (1/n) Σ_i Σ_j [o_j(p_i) ≠ o_{j+1}(p_i)] [-], with o_j(p) = [r(p, α_j) ≥
      ρ] open within ρ = :data:`DISPERSION_RADIUS` (cyclic in j): how many times the view
      alternates between open and closed around the point — the openings to choose from;
    - ``characteristic_dimension`` = (1/n) Σ_i min over the axes β ∈ {0, 45°, 90°, 135°} of
      r(p_i, β) + r(p_i, β + π) [m]: the width of the tightest axis through the point;
    - ``tortuosity`` = L / |p_n − p_1| − 1 [-] with L the route's length: 0 for a straight
      route (the arc–chord ratio less one; BARN's worlds are start-to-goal paths too).

    Besides: ``narrowest_door`` [m], the least cross-section r(p, θ + π/2) + r(p, θ − π/2)
    across the route at the given door points (None without doors), ``narrowest_corridor``
    [m], the least cross-section at the samples farther than 0.6 m from every door (and 0.6 m
    from the route's ends; samples on an occupied cell, a speck the route passes over, are
    skipped), and ``sharpest_turn`` [deg], the largest heading change at a
    checkpoint. Values are rounded to mm, 0.01 and 0.1°.
    """
    pts = route_samples(path)
    xy = pts[:, :2]
    free = ~grid.occupied
    edt = ndimage.distance_transform_edt(np.pad(free, 1, constant_values=False))[1:-1, 1:-1]
    row, col, inside = grid.cell_index(xy)
    d = np.where(inside, edt[np.clip(row, 0, None), np.clip(col, 0, None)] * grid.resolution, 0.0)
    angles = 2.0 * math.pi * np.arange(RAYS) / RAYS
    r = _rays(grid, xy, angles, RAY_RANGE)
    open_ = r >= DISPERSION_RADIUS
    dispersion = (open_ != np.roll(open_, -1, axis=1)).sum(axis=1)
    axes = np.arange(0, RAYS // 2, RAYS // 8)  # 0°, 45°, 90°, 135°
    char = (r[:, axes] + r[:, axes + RAYS // 2]).min(axis=1)
    chord = float(np.hypot(*(path.points[-1] - path.points[0])))
    tortuosity = path.length / chord - 1.0 if chord > 1e-9 else math.inf

    def cross(p: np.ndarray) -> np.ndarray:
        p = p[~grid.is_occupied(p[:, :2])]  # a sample on a speck has no cross-section
        if len(p) == 0:
            return np.zeros(1)
        a = np.column_stack((p[:, 2] + 0.5 * math.pi, p[:, 2] - 0.5 * math.pi))
        both = np.concatenate([_rays(grid, p[i : i + 1, :2], a[i], 4.0) for i in range(len(p))])
        return both.sum(axis=1)

    door_w = None
    near_door = np.zeros(len(pts), dtype=bool)
    if doors:
        dp = np.asarray(doors, dtype=float)
        dist = np.hypot(xy[:, None, 0] - dp[None, :, 0], xy[:, None, 1] - dp[None, :, 1])
        nearest = dist.argmin(axis=0)
        door_w = float(cross(pts[nearest]).min())
        near_door = (dist < 0.6).any(axis=1)
    along = np.concatenate(([0.0], np.cumsum(np.hypot(*np.diff(xy, axis=0).T))))
    corridor = ~near_door & (along > 0.6) & (along < along[-1] - 0.6)
    corr_w = float(cross(pts[corridor]).min()) if corridor.any() else None
    turns = np.diff(path.theta_ref)
    turns = np.abs((turns + math.pi) % (2 * math.pi) - math.pi)
    return {
        "distance_to_closest_obstacle": round(float(d.mean()), 3),
        "average_visibility": round(float(r.mean()), 3),
        "dispersion": round(float(dispersion.mean()), 2),
        "characteristic_dimension": round(float(char.mean()), 3),
        "tortuosity": round(float(tortuosity), 3),
        "narrowest_door": None if door_w is None else round(door_w, 3),
        "narrowest_corridor": None if corr_w is None else round(corr_w, 3),
        "sharpest_turn": round(math.degrees(float(turns.max())) if turns.size else 0.0, 1),
    }


# -- the witness --------------------------------------------------------------------------------


WITNESS_U1 = 0.15
"""Speed signal of the witness drive [-] (≈ 0.15 m/s on the ideal profile)."""
WITNESS_GAINS = (4.0, 4.0)
"""Gains (k_e [1/m²], k_θ [1/m]) of the witness's path-tracking law (critically damped in
arc length, 0.5 m)."""


@dataclass(frozen=True)
class WitnessResult:
    """How the witness drive ended."""

    success: bool
    outcome: str
    """``success``, ``collision`` or ``timeout``."""
    time: float
    """Simulated time [s]."""
    max_error: float
    """Largest distance of the true rear axle from the swept path [m]."""


def witness_drive(scenario, swept: SweptPath, *, profile: str = "ideal") -> WitnessResult:
    """Drive the scenario's map with the ``ideal`` profile along the verdict's swept path.

    A scripted drive, no planner: unmapped obstacles are left out (the verdict concerns the
    map), and the tracking law reads the simulator's true pose. At every control period it
    takes the reference pose nearest the rear axle (searched forward from the last one) and
    steers with curvature κ = κ_ref(s + v·T) − k_e e − k_θ e_θ (e the lateral error left of the
    path, e_θ the heading error; κ_ref one control period ahead, since the steering acts from
    the next period on), φ = atan(L κ) within the locks, u2 from the profile's inverse steering
    model; u1 = :data:`WITNESS_U1`. Ends as the environment does: success in the last
    checkpoint's circle on the last segment, a collision on any contact, or the time limit.
    """
    import dataclasses

    from trax_gym.chair import SimChair
    from trax_gym.envs.trax_env import TraxEnv
    from trax_gym.vehicle import load_profile

    prof = load_profile(profile)
    sc = dataclasses.replace(scenario, profile=prof, obstacles=(), random_obstacles=None)
    env = TraxEnv(sc)
    try:
        env.reset(seed=0)
        chair = env.chair
        assert isinstance(chair, SimChair)
        right, left = steering_limits(prof)
        wheelbase = prof.geometry.wheelbase
        v = float(prof.speed.steady_speed(WITNESS_U1))
        lead = max(1, round(v * env.dt / SAMPLE))
        ref = swept.poses
        j = 0
        worst = 0.0
        k_e, k_th = WITNESS_GAINS
        steps = sc.max_episode_steps
        for _ in range(steps):
            x, y, th = (float(a) for a in chair.truth().pose)
            window = ref[j : j + 40]
            d = np.hypot(window[:, 0] - x, window[:, 1] - y)
            j += int(d.argmin())
            worst = max(worst, float(d.min()))
            xr, yr, thr = ref[j]
            e = -(x - xr) * math.sin(thr) + (y - yr) * math.cos(thr)
            e_th = math.atan2(math.sin(th - thr), math.cos(th - thr))
            kappa = float(swept.curvature[min(j + lead, len(ref) - 1)]) - k_e * e - k_th * e_th
            phi = min(max(math.atan(wheelbase * kappa), -right), left)
            u2 = float(prof.steering.u2_for_angle(phi, WITNESS_U1))
            _, _, terminated, _, info = env.step(np.array([WITNESS_U1, u2], dtype=np.float32))
            if terminated:
                ok = bool(info["is_success"]) and not info["collision"]
                outcome = "success" if ok else ("collision" if info["collision"] else "stop")
                return WitnessResult(ok, outcome, float(chair.truth().time), worst)
        return WitnessResult(False, "timeout", float(chair.truth().time), worst)
    finally:
        env.close()


def with_fixed_obstacles(scenario) -> GridMap:
    """The scenario's map with its fixed unmapped obstacles burnt in as occupied cells (every
    cell whose centre lies within the obstacle grown by half a cell's diagonal, so no part of
    an obstacle falls between cells); the map itself when it has none. Random obstacles are
    drawn per episode and stay out."""
    grid = scenario.grid
    if not scenario.obstacles:
        return grid
    centres = grid.cell_centres()
    grow = grid.resolution * math.sqrt(0.5)
    burnt = grid.occupied.copy()
    for ob in scenario.obstacles:
        d = centres - (ob.x, ob.y)
        if ob.kind == "circle":
            burnt |= np.hypot(d[..., 0], d[..., 1]) <= ob.radius + grow
            continue
        c, s = math.cos(ob.yaw), math.sin(ob.yaw)
        u = np.abs(c * d[..., 0] + s * d[..., 1])
        v = np.abs(-s * d[..., 0] + c * d[..., 1])
        burnt |= (u <= ob.length / 2 + grow) & (v <= ob.width / 2 + grow)
    cells = np.where(burnt & ~grid.occupied, OCCUPIED, grid.cells).astype(np.int8)
    return GridMap(cells, grid.resolution, grid.origin, name=grid.name)


def route_assessment(
    scenario, doors: list[tuple[float, float]] | None = None
) -> tuple[dict[str, Any], SweptPath | None]:
    """A scenario's verdict (on its map with the fixed obstacles burnt in,
    :func:`with_fixed_obstacles`) and its difficulty metrics (on the map alone), as the flat
    mapping a scenario file keeps under ``assessment``; and the witness path (None when
    infeasible)."""
    grid = with_fixed_obstacles(scenario)
    verdict = route_verdict(grid, scenario.path, scenario.start, scenario.profile)
    out: dict[str, Any] = {
        "feasible": verdict.feasible,
        "reason": verdict.reason,
        "profile": scenario.profile.name,
        "witness_length": round(verdict.path.length, 2) if verdict.path else None,
        "witness_clearance": round(verdict.path.clearance, 3) if verdict.path else None,
    }
    out.update(route_metrics(scenario.grid, scenario.path, doors))
    return out, verdict.path
