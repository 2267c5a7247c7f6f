"""The 180° laser: 181 ranges by compiled ray marching on the map's distance field.

Each beam walks the occupancy grid cell by cell (Amanatides–Woo traversal) and finds the exact
entry into the first occupied cell; wherever the clearance field guarantees free space ahead it
jumps by that distance instead, so open rooms cost a few steps per beam. Unmapped obstacles
(circles and polygon edges) are intersected analytically and the nearer hit wins. The chair
itself is in neither, so it never sees itself. Noise and phantom returns (§1.4) are added from
the generator passed in.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from trax_gym.maps.grid_map import GridMap
from trax_gym.models.kinematics import wrap_core
from trax_gym.sim.cache import per_grid
from trax_gym.vehicle.profile import LaserSpec

_JUMP_MIN = 0.5  # [cells] of guaranteed clearance before jumping instead of stepping


@njit(cache=True)
def _march(occupied, safe, gx, gy, dx, dy, t_max):
    """Distance [cells] along unit ray (dx, dy) from grid point (gx, gy) to the first occupied
    cell or the map's edge; t_max if none is met before it.

    Where the clearance field guarantees ``safe[row, col]`` cells of free space around any point
    of the current cell, jump by that much; elsewhere walk cell by cell with integer indices
    (Amanatides–Woo), which is exact and cannot stall on a cell boundary.
    """
    rows, cols = occupied.shape
    step_c = 1 if dx > 0.0 else -1
    step_r = 1 if dy > 0.0 else -1
    delta_x = abs(1.0 / dx) if dx != 0.0 else np.inf
    delta_y = abs(1.0 / dy) if dy != 0.0 else np.inf
    t = 0.0
    while t < t_max:
        x = gx + t * dx
        y = gy + t * dy
        col = math.floor(x)
        row = math.floor(y)
        if row < 0 or row >= rows or col < 0 or col >= cols or occupied[row, col]:
            return t
        s = safe[row, col]
        if s >= _JUMP_MIN:
            t += s
            continue
        # Walk the cells until a wall, the range, or open space to jump through.
        next_x = t + ((col + 1.0 - x) / dx if dx > 0.0 else (col - x) / dx) if dx != 0.0 else np.inf
        next_y = t + ((row + 1.0 - y) / dy if dy > 0.0 else (row - y) / dy) if dy != 0.0 else np.inf
        while True:
            if next_x < next_y:
                t = next_x
                next_x += delta_x
                col += step_c
            else:
                t = next_y
                next_y += delta_y
                row += step_r
            if t >= t_max:
                return t_max
            if row < 0 or row >= rows or col < 0 or col >= cols or occupied[row, col]:
                return t
            s = safe[row, col]
            if s >= _JUMP_MIN:
                t += s  # valid from anywhere in this cell, its boundary included
                break
    return t_max


@njit(cache=True)
def _ray_circle(ox, oy, dx, dy, cx, cy, r):
    """Smallest t ≥ 0 [m] at which the ray meets the circle, or inf."""
    fx, fy = ox - cx, oy - cy
    b = fx * dx + fy * dy
    c = fx * fx + fy * fy - r * r
    if c <= 0.0:
        return 0.0  # the laser is inside the obstacle
    disc = b * b - c
    if disc < 0.0:
        return np.inf
    t = -b - math.sqrt(disc)
    return t if t >= 0.0 else np.inf


@njit(cache=True)
def _ray_segment(ox, oy, dx, dy, x1, y1, x2, y2):
    """t ≥ 0 [m] at which the ray crosses the segment, or inf."""
    ex, ey = x2 - x1, y2 - y1
    den = dx * ey - dy * ex
    if den == 0.0:
        return np.inf
    wx, wy = x1 - ox, y1 - oy
    t = (wx * ey - wy * ex) / den
    u = (wx * dy - wy * dx) / den
    if t >= 0.0 and 0.0 <= u <= 1.0:
        return t
    return np.inf


@njit(cache=True)
def _beam_window(rel_lo, rel_hi, a0, da, n):
    """Beam indices [i_lo, i_hi] whose angles (a0 + i·da, relative to the heading) fall inside
    the relative angle interval [rel_lo, rel_hi]; empty when i_lo > i_hi."""
    i_lo = max(0, math.ceil((rel_lo - a0) / da - 1e-9))
    i_hi = min(n - 1, math.floor((rel_hi - a0) / da + 1e-9))
    return i_lo, i_hi


@njit(cache=True)
def scan_kernel(
    occupied,
    safe,
    resolution,
    map_x,
    map_y,
    map_cos,
    map_sin,
    ox,
    oy,
    heading,
    angles,
    beam_cos,
    beam_sin,
    max_range,
    circles,
    segments,
    noise_std,
    phantom_probability,
    normals,
    uniforms,
    out,
):
    """Ranges [m] of all beams from laser pose (ox, oy, heading) into ``out``.

    ``angles`` must be evenly spaced; ``beam_cos``, ``beam_sin`` are their cosines and sines
    (precomputed once): each beam's direction is that unit vector rotated by the heading (into
    the world, for the obstacles) and by heading − map yaw (into the grid), two trig calls per
    scan instead of four per beam. The map is ray-marched for every beam; each obstacle is
    intersected only with the beams inside its angular extent as seen from the laser.
    Per beam i, a return (range < max_range) gets ``noise_std · normals[i]`` added (clipped to
    [0, max_range]); if ``uniforms[i] < phantom_probability`` the beam reads a phantom at
    ``uniforms[i] / phantom_probability`` of its range instead (given the trigger, that ratio is
    itself uniform on [0, 1), so one draw serves both).
    """
    n = angles.shape[0]
    a0 = angles[0]
    da = (angles[n - 1] - a0) / (n - 1)
    # Laser origin in the map's grid frame.
    qx = (map_cos * (ox - map_x) + map_sin * (oy - map_y)) / resolution
    qy = (-map_sin * (ox - map_x) + map_cos * (oy - map_y)) / resolution
    t_max = max_range / resolution
    ch, sh = math.cos(heading), math.sin(heading)
    # The heading in the grid frame: rotate by −(map yaw).
    gc = map_cos * ch + map_sin * sh
    gs = map_cos * sh - map_sin * ch
    for i in range(n):
        bc, bs = beam_cos[i], beam_sin[i]
        gdx = gc * bc - gs * bs
        gdy = gs * bc + gc * bs
        out[i] = min(_march(occupied, safe, qx, qy, gdx, gdy, t_max) * resolution, max_range)
    for k in range(circles.shape[0]):
        cx, cy, r = circles[k, 0], circles[k, 1], circles[k, 2]
        d = math.hypot(cx - ox, cy - oy)
        if d - r >= max_range:
            continue
        centre = wrap_core(math.atan2(cy - oy, cx - ox) - heading)
        half = math.asin(r / d) if d > r else math.pi
        i_lo, i_hi = (0, n - 1) if d <= r else _beam_window(centre - half, centre + half, a0, da, n)
        for i in range(i_lo, i_hi + 1):
            bc, bs = beam_cos[i], beam_sin[i]
            dx, dy = ch * bc - sh * bs, sh * bc + ch * bs
            out[i] = min(out[i], _ray_circle(ox, oy, dx, dy, cx, cy, r))
    for k in range(segments.shape[0]):
        s = segments[k]
        r1 = wrap_core(math.atan2(s[1] - oy, s[0] - ox) - heading)
        r2 = wrap_core(math.atan2(s[3] - oy, s[2] - ox) - heading)
        lo, hi = min(r1, r2), max(r1, r2)
        if hi - lo > math.pi:  # the segment passes behind the laser: test every beam
            i_lo, i_hi = 0, n - 1
        else:
            i_lo, i_hi = _beam_window(lo, hi, a0, da, n)
        for i in range(i_lo, i_hi + 1):
            bc, bs = beam_cos[i], beam_sin[i]
            dx, dy = ch * bc - sh * bs, sh * bc + ch * bs
            out[i] = min(out[i], _ray_segment(ox, oy, dx, dy, s[0], s[1], s[2], s[3]))
    for i in range(n):
        r = out[i]
        if noise_std > 0.0 and r < max_range:
            r = min(max(r + noise_std * normals[i], 0.0), max_range)
        if uniforms[i] < phantom_probability:
            r *= uniforms[i] / phantom_probability
        out[i] = r


def _fields(grid: GridMap) -> tuple[np.ndarray, np.ndarray]:
    """(occupied, safe): the cells the beams stop in, and the free distance [cells] a beam may
    jump from any point of a cell (built once per map, see trax_gym.sim.cache)."""
    occupied = np.ascontiguousarray(grid.occupied, dtype=np.bool_)
    # Conservative free distance [cells] from any point of a cell. The clearance field is
    # the distance between cell centres minus half a cell, which overstates the distance to
    # a diagonal neighbour's corner by up to 1/√2 − 1/2 cell; the point lies up to 1/√2 cell
    # from its cell's centre: field + 1/2 − √2 bounds it. (Until issue 14 the bound was
    # field − 1/√2, which let a jump pass up to 0.21 cell into a cell's corner.)
    safe = np.ascontiguousarray(grid.clearance_field / grid.resolution + 0.5 - math.sqrt(2.0))
    return occupied, safe


class Laser:
    """A laser scanner over one grid map. ``scan`` is cheap; construction prepares the fields.

    Noise comes from the generator given to :meth:`seed`, drawn in blocks of ``block`` scans
    (one NumPy call per block instead of three per scan); the same generator gives the same
    scans.
    """

    def __init__(self, grid: GridMap, spec: LaserSpec, *, block: int = 64):
        self.grid, self.spec = grid, spec
        self._occupied, self._safe = per_grid(grid, "laser", lambda: _fields(grid))
        self._angles = np.ascontiguousarray(spec.angles, dtype=float)
        self._cos = np.cos(self._angles)
        self._sin = np.sin(self._angles)
        self._frame = grid.frame
        self._no_circles = np.zeros((0, 3))
        self._no_segments = np.zeros((0, 4))
        self._block = block
        n = spec.beams
        self._zeros = np.zeros(n, dtype=np.float32)
        self._ones = np.ones(n, dtype=np.float32)  # uniforms of 1 never trigger a phantom
        self._rng: np.random.Generator | None = None
        self._noisy = spec.range_noise_std > 0.0 or spec.phantom_probability > 0.0
        self._next = block

    @property
    def angles(self) -> np.ndarray:
        """Beam angles relative to the laser axis [rad]."""
        return self._angles

    def seed(self, rng: np.random.Generator) -> None:
        """Use ``rng`` for the noise of the following scans."""
        self._rng = rng
        self._next = self._block

    def noise_rows(self) -> tuple[np.ndarray, np.ndarray]:
        """(normals, uniforms) [beams] of the next scan, float32, drawn as :meth:`scan` draws
        them (for a caller that runs ``scan_kernel`` itself, e.g. the vector env)."""
        return self._noise_rows()

    def _noise_rows(self) -> tuple[np.ndarray, np.ndarray]:
        if not self._noisy:
            return self._zeros, self._ones
        if self._rng is None:
            raise RuntimeError("Laser.scan() with noise before Laser.seed()")
        if self._next >= self._block:
            shape = (self._block, self.spec.beams)
            self._normals = self._rng.standard_normal(shape, dtype=np.float32)
            self._uniforms = self._rng.random(shape, dtype=np.float32)
            self._next = 0
        i = self._next
        self._next += 1
        return self._normals[i], self._uniforms[i]

    def _run(self, pose, circles, segments, noise, out) -> np.ndarray:
        if out is None:
            out = np.empty(self._angles.shape[0])
        spec = self.spec
        normals, uniforms = self._noise_rows() if noise else (self._zeros, self._ones)
        res, mx, my, mc, ms = self._frame
        scan_kernel(
            self._occupied,
            self._safe,
            res,
            mx,
            my,
            mc,
            ms,
            float(pose[0]),
            float(pose[1]),
            float(pose[2]),
            self._angles,
            self._cos,
            self._sin,
            spec.max_range,
            self._no_circles if circles is None else circles,
            self._no_segments if segments is None else segments,
            spec.range_noise_std if noise else 0.0,
            spec.phantom_probability if noise else 0.0,
            normals,
            uniforms,
            out,
        )
        return out

    def true_ranges(self, pose, circles=None, segments=None, out=None) -> np.ndarray:
        """Noise-free ranges [m] from laser pose (x, y, heading) in the world frame.

        ``circles`` [k, 3] (cx, cy, r) and ``segments`` [m, 4] (x1, y1, x2, y2) are the unmapped
        obstacles, in metres.
        """
        return self._run(pose, circles, segments, False, out)

    def scan(self, pose, circles=None, segments=None, out=None) -> np.ndarray:
        """Measured ranges [m]: true ranges with noise and phantom returns (§1.4)."""
        return self._run(pose, circles, segments, True, out)
