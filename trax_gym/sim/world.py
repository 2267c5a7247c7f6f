"""The pymunk world: walls from the grid map, unmapped obstacles, and the chair's body.

Metres, kilograms and seconds throughout; pixels exist only in the renderer.

- Walls: the occupied cells, and the free pockets no chair fits in (:func:`wall_cells`), are
  merged into a small number of axis-aligned rectangles (runs of cells per row, stacked while
  the runs match), each one static polygon — not one per cell. The map's edge is a wall too
  (four thin boxes around it). Their geometry is made once per map (:func:`wall_quads`).
- One world per map and chair per process, reset for every drive: :func:`take_world` gives a
  chair an idle world (one a closed chair gave back) or a new one, and :meth:`World.reset`
  brings pymunk's space back to a new world's state, so a drive is the same bit for bit on a
  reused world as on a new one.
- The chair: one dynamic body whose origin is the middle of the rear axle (the point the tricycle
  model describes), with the footprint as its shape. Each physics step the simulator sets its
  velocity so that, unobstructed, it lands exactly where the tricycle arc (2.15) ends; contacts
  with walls and obstacles then stop or deflect it, as pymunk resolves them. (The command
  drives the chassis through bounded joints, so it follows one physics step late.)
- Obstacles (boxes, circles): static when fixed; dynamic with floor friction (the space's
  velocity damping) when movable, so the chair can push them.
- Contacts of the chair are collected after every step with where (world point) and when.
- The contact-free fast path (:meth:`World.advance`): when the footprint's clearance to the
  walls and the obstacles exceeds the most any footprint point can move in the period (plus
  ``FREE_MARGIN``), and no movable obstacle is sliding, no contact is possible; the period's
  physics steps are then computed in one compiled call exactly as pymunk moves an unobstructed
  body (positions integrate the velocity the joints set in the step before) and the body is
  put there, instead of stepping the space. Other periods step pymunk as before.
"""

from __future__ import annotations

import gc
import math
from dataclasses import dataclass
from typing import Literal

import numpy as np
import pymunk
from numba import njit
from pymunk._chipmunk_cffi import lib

from trax_gym.config import check, check_finite
from trax_gym.maps.grid_map import GridMap, grid_coords

CHAIR_MASS = 150.0
"""Chair with its computer and laser [kg]; assumed (a Trax weighs about 120 kg)."""
FLOOR_DAMPING = 0.02
"""Fraction of a movable obstacle's velocity left after one second of sliding [-]; assumed."""
DRIVE_FORCE = 2.0e5
"""Largest force the drive joint applies to the chassis [N]: enough to follow any commanded
change of speed within one physics step, bounded so that contacts can stop it."""
DRIVE_TORQUE = 2.0e5
"""Largest torque the drive joint applies to the chassis [N m] (as above)."""
FREE_MARGIN = 0.01
"""Clearance [m] the fast path keeps beyond the most the footprint can move in a period."""
OUTLINE_SPACING = 0.05
"""Largest spacing [m] of the footprint outline's sample points for the fast path's test."""
FIELD_SLACK = math.sqrt(2.0) - 0.5
"""[cells] The clearance field (distance between cell centres minus half a cell) overstates the
distance from a cell's centre to an occupied cell by up to 1/√2 − 1/2 cell (diagonal
neighbours), and a point lies up to 1/√2 cell from its cell's centre: field − FIELD_SLACK · res
is a lower bound of any point's distance to the walls."""


@njit(cache=True)
def leaf_update_kernel(leaf, verts, x, y, a, vx, vy):
    """Chipmunk's bounding-box tree bookkeeping of the chassis's leaf, mirrored: the shape's box
    at pose (x, y, a); if the stored (velocity-expanded) box ``leaf`` [l, b, r, t] does not
    contain it, store the new expanded box, as pymunk's step and reindex do, and return True.

    pymunk re-inserts the leaf (and re-makes its collision pairs) exactly then; the order in
    which a later step finds several contacts depends on it, so the fast path replays it.
    """
    c, s = math.cos(a), math.sin(a)
    lo_x = lo_y = math.inf
    hi_x = hi_y = -math.inf
    for k in range(verts.shape[0]):
        px = c * verts[k, 0] + -s * verts[k, 1] + x
        py = s * verts[k, 0] + c * verts[k, 1] + y
        lo_x, hi_x = min(lo_x, px), max(hi_x, px)
        lo_y, hi_y = min(lo_y, py), max(hi_y, py)
    if leaf[0] <= lo_x and leaf[2] >= hi_x and leaf[1] <= lo_y and leaf[3] >= hi_y:
        return False
    ex, ey = (hi_x - lo_x) * 0.1, (hi_y - lo_y) * 0.1
    ux, uy = vx * 0.1, vy * 0.1
    leaf[0], leaf[1] = lo_x + min(-ex, ux), lo_y + min(-ey, uy)
    leaf[2], leaf[3] = hi_x + max(ex, ux), hi_y + max(ey, uy)
    return True


@njit(cache=True)
def free_arc_kernel(x, y, a, vx, vy, w, disp, dt, r_max, poses, commands, leaf, verts):
    """The physics steps of one period as pymunk moves an unobstructed chassis, into poses
    [n + 1, 3] and the drive's velocities into commands [n, 3]; returns (vx, vy, ω) at the end,
    the most any point of a body of radius ``r_max`` [m] about its origin moved [m], and the last
    step whose bookkeeping re-inserted the chassis's leaf (-1: none; see leaf_update_kernel,
    which it applies to ``leaf`` with the vertices ``verts``).

    Per step k (as :meth:`World.step` and pymunk's step): the drive sets the velocity that
    carries the body frame's displacement ``disp[k]`` (dx, dy, dθ) from the heading the next
    step starts at, a + ω·dt; pymunk first moves the body by the velocity it has (set in the
    step before), then its joints give it the new one.
    """
    n = disp.shape[0]
    poses[0, 0], poses[0, 1], poses[0, 2] = x, y, a
    reach = 0.0
    last = -1  # the last step that re-inserts the leaf (its velocity in commands[n])
    for k in range(n):
        heading = a + w * dt
        c, s = math.cos(heading), math.sin(heading)
        dx, dy, dth = disp[k, 0], disp[k, 1], disp[k, 2]
        cvx = (c * dx - s * dy) / dt
        cvy = (s * dx + c * dy) / dt
        cw = dth / dt
        commands[k, 0], commands[k, 1], commands[k, 2] = cvx, cvy, cw
        reach += (math.hypot(vx, vy) + abs(w) * r_max) * dt
        x = x + vx * dt
        y = y + vy * dt
        a = a + w * dt
        if leaf_update_kernel(leaf, verts, x, y, a, vx, vy):
            last = k
            commands[n, 0], commands[n, 1] = vx, vy
        vx, vy, w = cvx, cvy, cw
        poses[k + 1, 0], poses[k + 1, 1], poses[k + 1, 2] = x, y, a
    return vx, vy, w, reach, last


@njit(cache=True)
def _point_segment(px, py, x1, y1, ex, ey, length2):
    """Distance [m] from (px, py) to the segment from (x1, y1) along (ex, ey), |e|² = length2."""
    u = ((px - x1) * ex + (py - y1) * ey) / length2 if length2 > 0.0 else 0.0
    u = min(max(u, 0.0), 1.0)
    return math.hypot(px - x1 - u * ex, py - y1 - u * ey)


@njit(cache=True)
def footprint_clearance_kernel(
    field,
    resolution,
    ox,
    oy,
    cos_yaw,
    sin_yaw,
    outline,
    half_gap,
    r_max,
    x,
    y,
    th,
    circles,
    segments,
):
    """A lower bound [m] of the distance from the footprint's outline at pose (x, y, θ) to the
    walls (clearance field; 0 off the map) and the obstacles (circles [k, 3], edges [m, 4]).

    ``outline`` [k, 2] are points along the footprint's edges in the body frame, at most
    2 · ``half_gap`` apart: every outline point is within half_gap of one of them.
    """
    rows, cols = field.shape
    c, s = math.cos(th), math.sin(th)
    slack = FIELD_SLACK * resolution
    n = outline.shape[0]
    px = np.empty(n)
    py = np.empty(n)
    best = math.inf
    for k in range(n):
        bx, by = outline[k, 0], outline[k, 1]
        px[k] = x + c * bx - s * by
        py[k] = y + s * bx + c * by
        gx, gy = grid_coords(resolution, ox, oy, cos_yaw, sin_yaw, px[k], py[k])
        col, row = math.floor(gx), math.floor(gy)
        best = min(best, field[row, col] - slack if 0 <= row < rows and 0 <= col < cols else 0.0)
    # Obstacles: an element farther from the body's origin than best + r_max cannot be nearer
    # than best to any outline point (all lie within r_max of the origin); skip it.
    for i in range(circles.shape[0]):
        cx, cy, r = circles[i, 0], circles[i, 1], circles[i, 2]
        if math.hypot(x - cx, y - cy) - r - r_max >= best:
            continue
        for k in range(n):
            best = min(best, math.hypot(px[k] - cx, py[k] - cy) - r)
    for i in range(segments.shape[0]):
        x1, y1, x2, y2 = segments[i, 0], segments[i, 1], segments[i, 2], segments[i, 3]
        ex, ey = x2 - x1, y2 - y1
        length2 = ex * ex + ey * ey
        if _point_segment(x, y, x1, y1, ex, ey, length2) - r_max >= best:
            continue
        for k in range(n):
            best = min(best, _point_segment(px[k], py[k], x1, y1, ex, ey, length2))
    return best - half_gap


@njit(cache=True)
def free_period_kernel(
    field, frame, outline, half_gap, r_max, circles, segments,
    x, y, a, vx, vy, w, disp, dt, poses, commands, leaf, verts,
):  # fmt: skip
    """One period on the fast path if it is contact-free: the footprint's clearance at the
    start pose (:func:`footprint_clearance_kernel`, ``frame`` the map frame as
    ``GridMap.frame`` gives it) against the period's reach (:func:`free_arc_kernel`, on a copy
    of ``leaf``). Returns (free, vx, vy, ω, last): where free, ``poses``, ``commands`` and
    ``leaf`` hold the period's steps as free_arc_kernel leaves them; where not, ``leaf`` is
    untouched (pymunk steps the period). Also returned, for the caller to put the body there
    without reading the arrays back: the end pose (x, y, a) and, where the leaf is re-inserted
    (last >= 0), the pose and velocity of that step (x, y, a, vx, vy)."""
    clear = footprint_clearance_kernel(
        field, frame[0], frame[1], frame[2], frame[3], frame[4], outline, half_gap, r_max,
        x, y, a, circles, segments,
    )  # fmt: skip
    trial = leaf.copy()
    vx, vy, w, reach, last = free_arc_kernel(
        x, y, a, vx, vy, w, disp, dt, r_max, poses, commands, trial, verts
    )
    free = clear > reach + FREE_MARGIN
    if free:
        leaf[:] = trial
    n = disp.shape[0]
    k = max(last, 0) + 1  # the re-inserting step's pose (unused where last < 0)
    end = (poses[n, 0], poses[n, 1], poses[n, 2])
    replay = (poses[k, 0], poses[k, 1], poses[k, 2], commands[n, 0], commands[n, 1])
    return free, vx, vy, w, last, end, replay


@dataclass(frozen=True)
class Obstacle:
    """An unmapped obstacle (a chair, a table, a box): seen by the laser, not in the map."""

    kind: Literal["box", "circle"]
    x: float
    """Centre x [m]."""
    y: float
    """Centre y [m]."""
    yaw: float = 0.0
    """Heading of a box [rad]."""
    length: float = 0.0
    """Box extent along its yaw [m]."""
    width: float = 0.0
    """Box extent across its yaw [m]."""
    radius: float = 0.0
    """Circle radius [m]."""
    movable: bool = False
    """Whether the chair can push it."""
    mass: float = 20.0
    """Mass of a movable obstacle [kg]."""

    def __post_init__(self) -> None:
        check(self.kind in ("box", "circle"), "kind", self.kind, "must be 'box' or 'circle'")
        for name in ("x", "y", "yaw"):
            check_finite(name, getattr(self, name))
        if self.kind == "box":
            check_finite("length", self.length, positive=True)
            check_finite("width", self.width, positive=True)
        else:
            check_finite("radius", self.radius, positive=True)
        check_finite("mass", self.mass, positive=True)

    def vertices(self) -> np.ndarray:
        """Box corners in its own frame [4, 2] [m]."""
        a, b = 0.5 * self.length, 0.5 * self.width
        return np.array([[-a, -b], [a, -b], [a, b], [-a, b]])


@dataclass(frozen=True)
class Contact:
    """A contact of the chair: simulation time [s], world point [m], what it touched."""

    time: float
    x: float
    y: float
    other: str
    """'wall' or 'obstacle:<index>'."""


def _points(xy: np.ndarray) -> list[tuple[float, float]]:
    """Vertices as pymunk wants them."""
    return [(float(x), float(y)) for x, y in np.asarray(xy, dtype=float)]


def merge_rectangles(occupied: np.ndarray) -> list[tuple[int, int, int, int]]:
    """Cover the occupied cells with few rectangles (row0, row1, col0, col1), end-exclusive.

    Row by row, maximal runs of occupied cells are found; a run that matches an open rectangle
    from the row below extends it, others start new ones. In the order they end (by row, then
    column); compiled (:func:`merge_rectangles_kernel`).
    """
    occ = np.ascontiguousarray(occupied, dtype=np.bool_)
    if occ.ndim != 2 or occ.size == 0:
        return []
    return [tuple(r) for r in merge_rectangles_kernel(occ).tolist()]  # type: ignore[misc]


@njit(cache=True)
def merge_rectangles_kernel(occ):
    """:func:`merge_rectangles` of a boolean [rows, cols] array, as an int64 array [n, 4]."""
    rows, cols = occ.shape
    out = np.empty((rows * cols // 2 + cols + 1, 4), np.int64)
    n = 0
    # The open rectangles are the runs of the row before: (col0, col1, row0), by column.
    open_c = np.empty((cols // 2 + 2, 3), np.int64)
    n_open = 0
    runs = np.empty((cols // 2 + 2, 2), np.int64)
    new_open = np.empty_like(open_c)
    for r in range(rows + 1):
        n_runs = 0
        if r < rows:
            c = 0
            while c < cols:
                if occ[r, c]:
                    start = c
                    while c < cols and occ[r, c]:
                        c += 1
                    runs[n_runs, 0], runs[n_runs, 1] = start, c
                    n_runs += 1
                else:
                    c += 1
        i = j = n_new = 0
        while i < n_open or j < n_runs:
            if (
                j < n_runs
                and i < n_open
                and open_c[i, 0] == runs[j, 0]
                and open_c[i, 1] == runs[j, 1]
            ):
                new_open[n_new] = open_c[i]  # continues
                n_new += 1
                i += 1
                j += 1
            elif j >= n_runs or (i < n_open and open_c[i, 0] <= runs[j, 0]):
                out[n, 0], out[n, 1] = open_c[i, 2], r  # ends below this row
                out[n, 2], out[n, 3] = open_c[i, 0], open_c[i, 1]
                n += 1
                i += 1
            else:
                new_open[n_new, 0], new_open[n_new, 1], new_open[n_new, 2] = (
                    runs[j, 0],
                    runs[j, 1],
                    r,
                )
                n_new += 1
                j += 1
        open_c, new_open = new_open, open_c
        n_open = n_new
    return out[:n]


_GROWN_TABLE = 5
"""Shapes at which a chipmunk hash set's table first grows (from 5 bins to 13)."""


def hold_radius(footprint: np.ndarray) -> float:
    """Radius [m] of a disc inside the footprint polygon [n, 2] (convex, counter-clockwise):
    the least distance from its vertices' mean to its edges. Wherever the chair stands, the
    disc's centre is at least this far from every wall."""
    poly = np.asarray(footprint, dtype=float)
    centre = poly.mean(axis=0)
    edges = np.roll(poly, -1, axis=0) - poly
    cross = edges[:, 0] * (centre[1] - poly[:, 1]) - edges[:, 1] * (centre[0] - poly[:, 0])
    return float(max(0.0, np.min(cross / np.hypot(edges[:, 0], edges[:, 1]))))


def wall_cells(grid: GridMap, radius: float) -> np.ndarray:
    """The cells the walls are built from [rows, cols]: the occupied ones, and the free pockets
    no chair with a disc of ``radius`` [m] inside its footprint fits in (:func:`hold_radius`).

    A pocket is a 4-connected region of free cells (cells meeting at a corner only are not
    connected: nothing with an area passes between them). Every point of a disc of that radius
    has clearance ≥ radius, and the field at the cell of the disc's centre is at least that
    minus √½ cell (a point is at most that far from its cell's centre; the field never
    understates): a pocket whose greatest clearance is below is never driven in. A chair
    outside it can overlap it only through an occupied cell, so filling it changes no drive;
    it drops the walls of noise islands and sealed-off gaps of real maps.
    """
    occupied = grid.occupied
    threshold = radius - math.sqrt(0.5) * grid.resolution
    if threshold <= 0.5 * grid.resolution:  # every free cell has at least that
        return occupied
    cells = np.array(occupied)
    fill_pockets_kernel(cells, grid.clearance_field, threshold)
    cells.setflags(write=False)
    return cells


@njit(cache=True)
def fill_pockets_kernel(cells, field, threshold):
    """Mark occupied, in ``cells`` (bool [rows, cols], in place), each 4-connected region of free
    cells whose greatest ``field`` value is below ``threshold``; returns how many regions."""
    rows, cols = cells.shape
    seen = np.zeros((rows, cols), np.bool_)
    stack = np.empty(rows * cols, np.int32)  # MAX_MAP_CELLS < 2**31
    filled = 0
    for start in range(rows * cols):
        r0, c0 = divmod(start, cols)
        if cells[r0, c0] or seen[r0, c0]:
            continue
        seen[r0, c0] = True
        top, best = 1, -np.inf
        stack[0] = start
        while top > 0:  # the region: its greatest field value
            top -= 1
            r, c = divmod(stack[top], cols)
            best = max(best, field[r, c])
            for rr, cc in ((r - 1, c), (r + 1, c), (r, c - 1), (r, c + 1)):
                if 0 <= rr < rows and 0 <= cc < cols and not cells[rr, cc] and not seen[rr, cc]:
                    seen[rr, cc] = True
                    stack[top] = rr * cols + cc
                    top += 1
        if best >= threshold:
            continue
        filled += 1
        cells[r0, c0] = True
        top = 1
        stack[0] = start
        while top > 0:  # the same region again, filled as it is walked
            top -= 1
            r, c = divmod(stack[top], cols)
            for rr, cc in ((r - 1, c), (r + 1, c), (r, c - 1), (r, c + 1)):
                if 0 <= rr < rows and 0 <= cc < cols and not cells[rr, cc]:
                    cells[rr, cc] = True
                    stack[top] = rr * cols + cc
                    top += 1
    return filled


def wall_quads(grid: GridMap, radius: float) -> np.ndarray:
    """World corners [n, 4, 2] [m] of the walls' boxes: :func:`merge_rectangles` of
    :func:`wall_cells`, then four thin boxes along the map's edge. Made once per map and
    radius (:func:`trax_gym.sim.cache.per_grid`); read-only."""
    from trax_gym.sim.cache import per_grid

    return per_grid(grid, ("wall quads", radius), lambda: _wall_quads(grid, radius))


def _wall_quads(grid: GridMap, radius: float) -> np.ndarray:
    res = grid.resolution
    w, h = grid.size
    t = max(res, 0.05)
    boxes = [
        (r0 * res, r1 * res, c0 * res, c1 * res)
        for r0, r1, c0, c1 in merge_rectangles(wall_cells(grid, radius))
    ]
    boxes += [(-t, 0, -t, w + t), (h, h + t, -t, w + t), (0, h, -t, 0), (0, h, w, w + t)]
    # All corners into the world in one call (the same arithmetic per corner as one by one).
    b = np.array(boxes, dtype=float).reshape(-1, 4)
    y0, y1, x0, x1 = b.T
    corners = grid.to_world(
        np.stack((np.column_stack((x0, x1, x1, x0)), np.column_stack((y0, y0, y1, y1))), -1)
    )
    corners.setflags(write=False)
    return corners


def _add_walls(space: pymunk.Space, quads: np.ndarray) -> list[pymunk.Shape]:
    """One static polygon per box of :func:`wall_quads`, added to ``space``.

    Python's cycle collector is paused meanwhile: thousands of pymunk objects made in a row
    would set it off again and again, and each pass walks every live object (the other
    worlds' shapes too): up to three times the build's time, for no garbage.
    """
    shapes: list[pymunk.Shape] = []
    paused = gc.isenabled()
    gc.disable()
    try:
        body = space.static_body
        for quad in quads.tolist():
            shape = pymunk.Poly(body, [tuple(p) for p in quad])
            shape.friction = 0.5
            shape.collision_type = World.WALL
            shapes.append(shape)
        space.add(*shapes)
    finally:
        if paused:
            gc.enable()
    return shapes


def _outline_samples(polygon: np.ndarray) -> tuple[np.ndarray, float]:
    """Points along a polygon's edges [k, 2], at most OUTLINE_SPACING apart, with half the
    largest gap between neighbours [m]."""
    pts, gap = [], 0.0
    for p, q in zip(polygon, np.roll(polygon, -1, axis=0)):
        k = max(1, math.ceil(float(np.hypot(*(q - p))) / OUTLINE_SPACING))
        pts.append(p + np.linspace(0.0, 1.0, k, endpoint=False)[:, None] * (q - p))
        gap = max(gap, float(np.hypot(*(q - p))) / k)
    return np.ascontiguousarray(np.concatenate(pts)), 0.5 * gap


class World:
    """The pymunk space for one map, with the chair and the obstacles.

    ``footprint`` is the chair's polygon in its body frame [n, 2] [m]. Construction builds the
    static walls; :meth:`reset` places the chair and the obstacles.
    """

    WALL, CHAIR, OBSTACLE = 1, 2, 3

    def __init__(self, grid: GridMap, footprint: np.ndarray):
        self.grid = grid
        self.footprint = np.array(footprint, dtype=float)
        """The chair's polygon in its body frame [n, 2] [m]."""
        self._outline, self._half_gap = _outline_samples(self.footprint)
        self._r_max = float(np.max(np.hypot(*self.footprint.T)))
        self.fast_path = True
        """Whether :meth:`advance` may take the contact-free fast path (False: always pymunk)."""
        self._commands = np.empty((65, 3))
        self._frame = np.array(grid.frame, dtype=float)  # as the fast path's kernel takes it
        self.free_periods = 0
        """Periods :meth:`advance` computed on the fast path since construction."""
        self.obstacles: tuple[Obstacle, ...] = ()
        self._any_movable = False
        self._movable_bodies: list[pymunk.Body] = []
        self._outlines: tuple[np.ndarray, np.ndarray] | None = None
        self._outlines_stale = True
        """Whether movable obstacles may have moved since their outlines were written (only
        pymunk's steps move them; the fast path runs only while they are at rest)."""
        self._obstacle_bodies: list[pymunk.Body] = []
        self._obstacle_shapes: list[pymunk.Shape] = []
        self._shape_label: dict[pymunk.Shape, str] = {}
        self._idle = False
        self._build_space()
        self._verts = np.array([tuple(v) for v in self.chair_shape.get_vertices()], dtype=float)
        self._leaf = np.full(4, np.nan)  # the chassis's leaf box in pymunk's tree, mirrored
        leaf_update_kernel(self._leaf, self._verts, 0.0, 0.0, 0.0, 0.0, 0.0)
        self.time = 0.0
        self.contacts: list[Contact] = []

    def _build_space(self) -> None:
        """A new pymunk space with the walls (their geometry made once per map and chair,
        :func:`wall_quads`) and the chair at the origin."""
        self.space = pymunk.Space()
        self.space.collision_slop = 0.0005
        self.space.iterations = 15
        self.space.damping = FLOOR_DAMPING
        self._walls = _add_walls(self.space, wall_quads(self.grid, hold_radius(self.footprint)))
        self._wall_ids = lib.cpSpaceGetShapeIDCounter(self.space._space)
        """pymunk's shape counter after the walls: the number the chair's shape gets."""
        self._dynamic_peak = 1
        """Most shapes the space's tree of moving shapes has held at once (see _renew)."""
        self._added: list[pymunk.Body | pymunk.Shape | pymunk.Constraint] = []
        """What was added to the space after the walls, in order (removed in reverse)."""
        self._add_chair()

    def _add_chair(self) -> None:
        """New chassis and drive bodies, shape and joints, at the origin at rest, added to the
        space in the order of a new world (the walls are there already)."""
        footprint = self.footprint
        # The body's origin and centre of gravity are the rear-axle middle, the point the
        # tricycle model moves; mass and moment are set on the body (a shape with mass would
        # move the centre of gravity to the footprint's centroid).
        pts = _points(footprint)
        centroid = np.mean(footprint, axis=0)
        moment = pymunk.moment_for_poly(CHAIR_MASS, pts) + CHAIR_MASS * float(centroid @ centroid)
        self.chair_body = pymunk.Body(mass=CHAIR_MASS, moment=moment)
        self.chair_body.center_of_gravity = (0.0, 0.0)
        self.chair_shape = pymunk.Poly(self.chair_body, pts)
        self.chair_shape.friction = 0.5
        self.chair_shape.collision_type = self.CHAIR
        # The drive: a kinematic control body whose velocity is set each step, joined to the
        # chassis by a pivot (velocity of the rear-axle middle) and a gear (yaw rate) with
        # bounded force and no position correction — pymunk's top-down vehicle idiom. The
        # contact solver can overrule them at a wall; no Python callback runs inside a step.
        self.control_body = pymunk.Body(body_type=pymunk.Body.KINEMATIC)
        pivot = pymunk.PivotJoint(self.control_body, self.chair_body, (0.0, 0.0), (0.0, 0.0))
        gear = pymunk.GearJoint(self.control_body, self.chair_body, 0.0, 1.0)
        for joint, limit in ((pivot, DRIVE_FORCE), (gear, DRIVE_TORQUE)):
            joint.max_bias = 0.0
            joint.max_force = limit
        self._cb, self._ctl = self.chair_body._body, self.control_body._body  # chipmunk's
        self._added = [self.control_body, pivot, gear, self.chair_body, self.chair_shape]
        for item in self._added:
            self.space.add(item)

    def _renew(self, moving: int) -> None:
        """Bring the space back to the state of a new world (walls only) and add a new chair.

        pymunk's space keeps state from one drive to the next: the number it gives the next
        shape (shape numbers order its hash sets), the collision pairs cached in its bounding-
        box trees, the contacts and impulses of recent steps, the joints' impulses and the last
        step's length (which scales them). Everything added after the walls is removed in the
        reverse order of its adding, which leaves the trees as they were with the walls alone;
        the shape counter and the last step length are set back; the chair's bodies, shape and
        joints are made anew. A drive on a renewed world is then the drive on a new one, bit
        for bit (tests/test_world_reuse.py).

        One thing cannot be set back: the table of the tree of moving shapes (the chair and the
        ``moving`` obstacles) grows at five shapes and never shrinks, and the order of its
        updates follows the table. A space whose table has grown is built anew.
        """
        self._obstacle_bodies, self._obstacle_shapes = [], []
        if self._dynamic_peak >= _GROWN_TABLE:
            self._build_space()
        else:
            space = self.space
            for item in reversed(self._added):
                space.remove(item)
            lib.cpSpaceSetShapeIDCounter(space._space, self._wall_ids)
            lib.cpSpaceSetCurrentTimeStep(space._space, 0.0)
            self._add_chair()
        self._dynamic_peak = max(self._dynamic_peak, 1 + moving)
        self._leaf[:] = np.nan
        leaf_update_kernel(self._leaf, self._verts, 0.0, 0.0, 0.0, 0.0, 0.0)

    def __getstate__(self) -> dict:
        # chipmunk's pointers do not pickle; the bodies do (pymunk pickles them), and the
        # pointers are theirs again after unpickling.
        state = self.__dict__.copy()
        del state["_cb"], state["_ctl"]
        return state

    def __setstate__(self, state: dict) -> None:
        self.__dict__.update(state)
        self._cb, self._ctl = self.chair_body._body, self.control_body._body

    def give_back(self) -> None:
        """Hand the world to the next chair of this map and footprint (:func:`take_world`);
        the chair that gave it back must not use it again. Twice is once."""
        if not self._idle:
            self._idle = True
            _idle_worlds(self.grid, self.footprint).append(self)

    @property
    def wall_count(self) -> int:
        """Number of static wall shapes (merged rectangles plus the four map edges)."""
        return len(self._walls)

    def reset(self, pose, obstacles: tuple[Obstacle, ...] = ()) -> None:
        """Place the chair at pose (x, y, θ) at rest and replace the obstacles: the space as a
        new world's (see :meth:`_renew`), so that a drive does not depend on the drives before
        it on this world."""
        self._renew(sum(ob.movable for ob in obstacles))
        self._shape_label = {}
        for i, ob in enumerate(obstacles):
            body, shape = self._make_obstacle(ob)
            self._obstacle_bodies.append(body)
            self._obstacle_shapes.append(shape)
            self._shape_label[shape] = f"obstacle:{i}"
        self.obstacles = tuple(obstacles)
        self._any_movable = any(ob.movable for ob in obstacles)
        self._movable_bodies = [
            b for ob, b in zip(self.obstacles, self._obstacle_bodies) if ob.movable
        ]
        self._outlines = None
        self._outlines_stale = True
        self.chair_body.position = (float(pose[0]), float(pose[1]))
        self.chair_body.angle = float(pose[2])
        self.chair_body.velocity = (0.0, 0.0)
        self.chair_body.angular_velocity = 0.0
        self.control_body.velocity = (0.0, 0.0)
        self.control_body.angular_velocity = 0.0
        self.space.reindex_shapes_for_body(self.chair_body)
        leaf_update_kernel(self._leaf, self._verts, *self.chair_pose, 0.0, 0.0)
        self.time = 0.0
        self.contacts = []

    def _make_obstacle(self, ob: Obstacle) -> tuple[pymunk.Body, pymunk.Shape]:
        # A movable obstacle is slowed by the space's damping (floor friction).
        body = pymunk.Body() if ob.movable else pymunk.Body(body_type=pymunk.Body.STATIC)
        body.position = (ob.x, ob.y)
        body.angle = ob.yaw
        if ob.kind == "box":
            shape: pymunk.Shape = pymunk.Poly(body, _points(ob.vertices()))
        else:
            shape = pymunk.Circle(body, ob.radius)
        shape.friction = 0.5
        shape.collision_type = self.OBSTACLE
        if ob.movable:
            shape.mass = ob.mass
        self.space.add(body, shape)
        self._added += (body, shape)
        return body, shape

    @property
    def chair_pose(self) -> tuple[float, float, float]:
        """True pose (x, y, θ) of the rear-axle middle [m, m, rad]."""
        p = lib.cpBodyGetPosition(self._cb)
        return p.x, p.y, lib.cpBodyGetAngle(self._cb)

    def step(self, dx: float, dy: float, dtheta: float, dt: float) -> None:
        """Drive the chair by the body-frame displacement (dx, dy) [m] and turn dθ [rad] over
        one step of dt [s], unless something stops it; record its contacts.

        pymunk moves bodies before it solves the joints and contacts of a step, so the command
        set now moves the chassis during the next step, from the heading that step starts at
        (predicted from the current yaw rate): the chassis follows one physics step late.
        """
        cb = self._cb
        heading = lib.cpBodyGetAngle(cb) + lib.cpBodyGetAngularVelocity(cb) * dt
        c, s = math.cos(heading), math.sin(heading)
        ctl = self._ctl
        lib.cpBodySetVelocity(ctl, ((c * dx - s * dy) / dt, (s * dx + c * dy) / dt))
        lib.cpBodySetAngularVelocity(ctl, dtheta / dt)
        self.space.step(dt)
        self._outlines_stale = True  # movable obstacles may have moved
        self.time += dt
        self.chair_body.each_arbiter(self._record_contact)

    def advance(self, disp: np.ndarray, dt: float, poses: np.ndarray) -> None:
        """Drive the chair through one period of physics steps of dt [s]: ``disp`` [n, 3] the
        body-frame displacement and turn (dx, dy, dθ) of each step (as :meth:`step` takes
        them); the poses before and after each step go into ``poses`` [n + 1, 3].

        Takes the contact-free fast path where it is exact (see the module's notes): the same
        poses, to rounding, as n calls of :meth:`step`, and no contacts.
        """
        # The chassis's state through chipmunk's own accessors (pymunk's properties cost
        # three times as much each, and they run several times a period).
        cb = self._cb
        p, v = lib.cpBodyGetPosition(cb), lib.cpBodyGetVelocity(cb)
        x, y, a, w = p.x, p.y, lib.cpBodyGetAngle(cb), lib.cpBodyGetAngularVelocity(cb)
        if self.fast_path and not (
            self._movable_bodies
            and any(
                b.velocity != (0.0, 0.0) or b.angular_velocity != 0.0 for b in self._movable_bodies
            )
        ):
            circles, segments = self.obstacle_geometry()
            free, vx, vy, w_end, last, end, replay = free_period_kernel(
                self.grid.clearance_field, self._frame, self._outline, self._half_gap, self._r_max,
                circles, segments, x, y, a, v.x, v.y, w, disp, dt, poses, self._commands,
                self._leaf, self._verts,
            )  # fmt: skip
            if free:
                if last >= 0:
                    # Replay the last re-insertion of the chassis's leaf that the skipped steps
                    # would have made: its box from that step's pose and velocity.
                    lib.cpBodySetPosition(cb, replay[:2])
                    lib.cpBodySetAngle(cb, replay[2])
                    lib.cpBodySetVelocity(cb, replay[3:])
                    self.space.reindex_shapes_for_body(self.chair_body)
                lib.cpBodySetPosition(cb, end[:2])
                lib.cpBodySetAngle(cb, end[2])
                lib.cpBodySetVelocity(cb, (vx, vy))
                lib.cpBodySetAngularVelocity(cb, w_end)
                for _ in range(disp.shape[0]):
                    self.time += dt
                self.free_periods += 1
                return
        poses[0] = x, y, a
        leaf, verts = self._leaf, self._verts
        for k, (dx, dy, dth) in enumerate(disp.tolist()):
            self.step(dx, dy, dth, dt)
            p = lib.cpBodyGetPosition(cb)
            angle = lib.cpBodyGetAngle(cb)
            poses[k + 1] = p.x, p.y, angle
            leaf_update_kernel(leaf, verts, p.x, p.y, angle, v.x, v.y)
            v = lib.cpBodyGetVelocity(cb)

    def _record_contact(self, arbiter: pymunk.Arbiter) -> None:
        a, b = arbiter.shapes
        other = b if a is self.chair_shape else a
        label = self._shape_label.get(other) or (
            "wall" if other.collision_type == self.WALL else "unknown"
        )
        for point in arbiter.contact_point_set.points:
            p = point.point_a if a is self.chair_shape else point.point_b
            self.contacts.append(Contact(self.time, p.x, p.y, label))

    def footprint_collides(self, pose) -> bool:
        """Whether the chair's footprint at pose (x, y, θ) overlaps a wall or an obstacle."""
        c, s = math.cos(pose[2]), math.sin(pose[2])
        verts = [
            (pose[0] + c * x - s * y, pose[1] + s * x + c * y)
            for x, y in self.chair_shape.get_vertices()
        ]
        probe = pymunk.Poly(None, verts)
        probe.update(pymunk.Transform.identity())  # a body-less shape needs its bounds set
        hits = self.space.shape_query(probe)
        return any(h.shape is not self.chair_shape for h in hits)

    def obstacle_geometry(self) -> tuple[np.ndarray, np.ndarray]:
        """Current obstacle outlines for the laser: circles [k, 3], segments [m, 4] [m].

        The arrays are allocated and filled at reset; each call updates only the rows of
        movable obstacles, in place.
        """
        if self._outlines is None:
            n_circles = sum(ob.kind == "circle" for ob in self.obstacles)
            self._outlines = (
                np.zeros((n_circles, 3)),
                np.zeros((4 * (len(self.obstacles) - n_circles), 4)),
            )
            self._write_outlines(movable_only=False)
        elif self._any_movable and self._outlines_stale:
            self._write_outlines(movable_only=True)
        self._outlines_stale = False
        return self._outlines

    def _write_outlines(self, *, movable_only: bool) -> None:
        assert self._outlines is not None
        circles, segments = self._outlines
        i_c = i_s = 0
        for ob, body in zip(self.obstacles, self._obstacle_bodies):
            update = ob.movable or not movable_only
            if ob.kind == "circle":
                if update:
                    circles[i_c] = body.position.x, body.position.y, ob.radius
                i_c += 1
                continue
            if update:
                x, y, a = body.position.x, body.position.y, body.angle
                c, s = math.cos(a), math.sin(a)
                hl, hw = 0.5 * ob.length, 0.5 * ob.width
                corners = [
                    (x + c * u - s * v, y + s * u + c * v)
                    for u, v in ((-hl, -hw), (hl, -hw), (hl, hw), (-hl, hw))
                ]
                for j in range(4):
                    segments[i_s + j] = (*corners[j], *corners[(j + 1) % 4])
            i_s += 4

    def obstacle_poses(self) -> np.ndarray:
        """Current obstacle poses [k, 3] (x, y, yaw)."""
        return np.array(
            [(b.position.x, b.position.y, b.angle) for b in self._obstacle_bodies], dtype=float
        ).reshape(-1, 3)


def _idle_worlds(grid: GridMap, footprint: np.ndarray) -> list[World]:
    from trax_gym.sim.cache import per_grid

    key = ("idle worlds", np.asarray(footprint, dtype=float).tobytes())
    return per_grid(grid, key, list)


def take_world(grid: GridMap, footprint: np.ndarray) -> World:
    """A world of ``grid`` for a chair of ``footprint``: one this process built before and
    that its chair gave back (:meth:`World.give_back`), else a new one. Every drive on it is
    the drive on a new world (:meth:`World.reset`), so a benchmark worker builds the walls of
    a map once, and a training run once per env it steps at the same time."""
    idle = _idle_worlds(grid, footprint)
    if idle:
        world = idle.pop()
        world.fast_path, world.free_periods, world._idle = True, 0, False
        return world
    return World(grid, footprint)
