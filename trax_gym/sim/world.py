"""The pymunk world: walls from the grid map, unmapped obstacles, and the chair's body.

Metres, kilograms and seconds throughout; pixels exist only in the renderer.

- Walls: the occupied cells are merged into a small number of axis-aligned rectangles (runs of
  cells per row, stacked while the runs match), each one static polygon — not one per cell.
  The map's edge is a wall too (four thin boxes around it).
- The chair: one dynamic body whose origin is the middle of the rear axle (the point the tricycle
  model describes), with the footprint as its shape. Each physics step the simulator sets its
  velocity so that, unobstructed, it lands exactly where the tricycle arc (2.15) ends; contacts
  with walls and obstacles then stop or deflect it, as pymunk resolves them. (The command
  drives the chassis through bounded joints, so it follows one physics step late.)
- Obstacles (boxes, circles): static when fixed; dynamic with floor friction (the space's
  velocity damping) when movable, so the chair can push them.
- Contacts of the chair are collected after every step with where (world point) and when.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

import numpy as np
import pymunk

from trax_gym.config import check, check_finite
from trax_gym.maps.grid_map import GridMap

CHAIR_MASS = 150.0
"""Chair with its computer and laser [kg]; assumed (a Trax weighs about 120 kg)."""
FLOOR_DAMPING = 0.02
"""Fraction of a movable obstacle's velocity left after one second of sliding [-]; assumed."""
DRIVE_FORCE = 2.0e5
"""Largest force the drive joint applies to the chassis [N]: enough to follow any commanded
change of speed within one physics step, bounded so that contacts can stop it."""
DRIVE_TORQUE = 2.0e5
"""Largest torque the drive joint applies to the chassis [N m] (as above)."""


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
    from the row below extends it, others start new ones.
    """
    occ = np.asarray(occupied, dtype=bool)
    rows, cols = occ.shape
    done: list[tuple[int, int, int, int]] = []
    open_rects: dict[tuple[int, int], int] = {}  # (col0, col1) -> row0
    padded = np.zeros(cols + 2, dtype=np.int8)
    for r in range(rows + 1):
        runs: set[tuple[int, int]] = set()
        if r < rows:
            padded[1:-1] = occ[r]
            edges = np.flatnonzero(np.diff(padded))
            runs = {(int(a), int(b)) for a, b in zip(edges[::2], edges[1::2])}
        for key in list(open_rects):
            if key not in runs:
                done.append((open_rects.pop(key), r, key[0], key[1]))
        for key in runs:
            open_rects.setdefault(key, r)
    return done


class World:
    """The pymunk space for one map, with the chair and the obstacles.

    ``footprint`` is the chair's polygon in its body frame [n, 2] [m]. Construction builds the
    static walls; :meth:`reset` places the chair and the obstacles.
    """

    WALL, CHAIR, OBSTACLE = 1, 2, 3

    def __init__(self, grid: GridMap, footprint: np.ndarray):
        self.grid = grid
        self.space = pymunk.Space()
        self.space.collision_slop = 0.0005
        self.space.iterations = 15
        self._walls = self._build_walls(grid)
        self.space.add(*self._walls)
        # The body's origin and centre of gravity are the rear-axle middle, the point the
        # tricycle model moves; mass and moment are set on the body (a shape with mass would
        # move the centre of gravity to the footprint's centroid).
        pts = _points(footprint)
        centroid = np.mean(np.asarray(footprint, dtype=float), axis=0)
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
        self.space.add(self.control_body, pivot, gear)
        self.space.damping = FLOOR_DAMPING
        self.space.add(self.chair_body, self.chair_shape)
        self.obstacles: tuple[Obstacle, ...] = ()
        self._any_movable = False
        self._outlines: tuple[np.ndarray, np.ndarray] | None = None
        self._obstacle_bodies: list[pymunk.Body] = []
        self._obstacle_shapes: list[pymunk.Shape] = []
        self._shape_label: dict[pymunk.Shape, str] = {}
        self.time = 0.0
        self.contacts: list[Contact] = []

    @property
    def wall_count(self) -> int:
        """Number of static wall shapes (merged rectangles plus the four map edges)."""
        return len(self._walls)

    def _build_walls(self, grid: GridMap) -> list[pymunk.Shape]:
        res = grid.resolution
        body = self.space.static_body
        shapes: list[pymunk.Shape] = []
        w, h = grid.size
        t = max(res, 0.05)
        boxes = [
            (r0 * res, r1 * res, c0 * res, c1 * res)
            for r0, r1, c0, c1 in merge_rectangles(grid.occupied)
        ]
        boxes += [(-t, 0, -t, w + t), (h, h + t, -t, w + t), (0, h, -t, 0), (0, h, w, w + t)]
        for y0, y1, x0, x1 in boxes:
            corners = grid.to_world(np.array([[x0, y0], [x1, y0], [x1, y1], [x0, y1]]))
            shape = pymunk.Poly(body, _points(corners))
            shape.friction = 0.5
            shape.collision_type = self.WALL
            shapes.append(shape)
        return shapes

    def reset(self, pose, obstacles: tuple[Obstacle, ...] = ()) -> None:
        """Place the chair at pose (x, y, θ) at rest and replace the obstacles."""
        for b in self._obstacle_bodies:
            if b is not self.space.static_body:
                self.space.remove(b)
        for s in self._obstacle_shapes:
            self.space.remove(s)
        self._obstacle_bodies, self._obstacle_shapes = [], []
        self._shape_label = {s: "wall" for s in self._walls}
        for i, ob in enumerate(obstacles):
            body, shape = self._make_obstacle(ob)
            self._obstacle_bodies.append(body)
            self._obstacle_shapes.append(shape)
            self._shape_label[shape] = f"obstacle:{i}"
        self.obstacles = tuple(obstacles)
        self._any_movable = any(ob.movable for ob in obstacles)
        self._outlines = None
        self.chair_body.position = (float(pose[0]), float(pose[1]))
        self.chair_body.angle = float(pose[2])
        self.chair_body.velocity = (0.0, 0.0)
        self.chair_body.angular_velocity = 0.0
        self.control_body.velocity = (0.0, 0.0)
        self.control_body.angular_velocity = 0.0
        self.space.reindex_shapes_for_body(self.chair_body)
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
        return body, shape

    @property
    def chair_pose(self) -> tuple[float, float, float]:
        """True pose (x, y, θ) of the rear-axle middle [m, m, rad]."""
        p = self.chair_body.position
        return p.x, p.y, self.chair_body.angle

    def step(self, dx: float, dy: float, dtheta: float, dt: float) -> None:
        """Drive the chair by the body-frame displacement (dx, dy) [m] and turn dθ [rad] over
        one step of dt [s], unless something stops it; record its contacts.

        pymunk moves bodies before it solves the joints and contacts of a step, so the command
        set now moves the chassis during the next step, from the heading that step starts at
        (predicted from the current yaw rate): the chassis follows one physics step late.
        """
        body = self.chair_body
        heading = body.angle + body.angular_velocity * dt
        c, s = math.cos(heading), math.sin(heading)
        control = self.control_body
        control.velocity = ((c * dx - s * dy) / dt, (s * dx + c * dy) / dt)
        control.angular_velocity = dtheta / dt
        self.space.step(dt)
        self.time += dt
        body.each_arbiter(self._record_contact)

    def _record_contact(self, arbiter: pymunk.Arbiter) -> None:
        a, b = arbiter.shapes
        other = b if a is self.chair_shape else a
        label = self._shape_label.get(other, "unknown")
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
        elif self._any_movable:
            self._write_outlines(movable_only=True)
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
