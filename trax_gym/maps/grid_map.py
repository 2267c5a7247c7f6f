"""Grid maps: each cell drivable or not (thesis §5.1), in the ROS map_server conventions.

A :class:`GridMap` holds a cell array with row 0 at the map's *bottom* (smallest y), the
resolution [m/cell] and the origin pose (x [m], y [m], yaw [rad]) of the lower-left corner of
cell (0, 0), exactly as map_server's YAML ``origin`` field. Cells are FREE, OCCUPIED or UNKNOWN;
for driving and for the simulated world, UNKNOWN counts as occupied, and the world ends at the
map's edge (points outside the map are occupied).

Queries are vectorised over any number of points ``[..., 2]``. The clearance field is the
Euclidean distance transform of the free space (exact, compiled: :func:`clearance_kernel`).
"""

from __future__ import annotations

import math
from functools import cached_property

import numpy as np
from numba import njit

from trax_gym.config import ConfigError

FREE, OCCUPIED, UNKNOWN = 0, 100, -1

MAX_MAP_CELLS = 4096 * 4096
"""Most cells of a map [-]: 16.8 million (4096²), 6.7 times the largest real building map in
the project's references (2.5 million cells)."""


@njit(cache=True, inline="always")
def grid_coords(resolution, ox, oy, cos_m, sin_m, x, y):
    """World point (x, y) in the grid's frame, in cells: (gx, gy), the column and the row as
    real numbers (cell (r, c) spans [c, c + 1) × [r, r + 1)). The one world-to-cell transform of
    the compiled code (the map's queries, the simulator's clearance, the agents' rollouts)."""
    dx, dy = x - ox, y - oy
    return (cos_m * dx + sin_m * dy) / resolution, (-sin_m * dx + cos_m * dy) / resolution


@njit(cache=True)
def _field_min(field, resolution, ox, oy, cos_yaw, sin_yaw, points, outside):
    """Least value of a cell field [rows, cols] at world points [k, 2] (``outside`` off the map)."""
    rows, cols = field.shape
    best = np.inf
    for k in range(points.shape[0]):
        gx, gy = grid_coords(resolution, ox, oy, cos_yaw, sin_yaw, points[k, 0], points[k, 1])
        col, row = int(np.floor(gx)), int(np.floor(gy))
        value = field[row, col] if 0 <= row < rows and 0 <= col < cols else outside
        best = min(best, value)
    return best


def _valid_cells(cells: np.ndarray) -> bool:
    """Whether every cell is FREE, OCCUPIED or UNKNOWN."""
    return bool(((cells == FREE) | (cells == OCCUPIED) | (cells == UNKNOWN)).all())


@njit(cache=True)
def clearance_kernel(occupied, resolution):
    """The clearance field [rows, cols] [m] of a boolean grid, the map's edge occupied: per free
    cell, (d − 1/2) · resolution with d the distance [cells] from its centre to the nearest
    occupied cell's centre; 0 on occupied cells.

    d² exactly, in integers, by two passes of the lower envelope of parabolas (Felzenszwalb and
    Huttenlocher's exact distance transform, O(cells)): along each column the distance to the
    nearest occupied cell, then along each row the least of (q − v)² + g(v)². The same numbers
    as scipy's ``distance_transform_edt`` (which takes the square root of the same sum of
    squared integers), in a tenth of the time.
    """
    rows, cols = occupied.shape
    g = np.empty((rows, cols), np.int32)  # MAX_MAP_CELLS: at most 4096
    for c in range(cols):  # row by row, in memory order: the edge below row 0 is occupied
        g[0, c] = 0 if occupied[0, c] else 1
    for r in range(1, rows):
        for c in range(cols):
            g[r, c] = 0 if occupied[r, c] else g[r - 1, c] + 1
    for c in range(cols):  # and the edge above the top row
        if not occupied[rows - 1, c]:
            g[rows - 1, c] = 1
    for r in range(rows - 2, -1, -1):
        for c in range(cols):
            if g[r + 1, c] + 1 < g[r, c]:
                g[r, c] = g[r + 1, c] + 1
    out = np.zeros((rows, cols))
    n = cols + 2  # the edge columns -1 and cols, occupied
    f = np.empty(n, np.int64)
    v = np.empty(n, np.int64)
    z = np.empty(n + 1)
    for r in range(rows):
        f[0] = f[n - 1] = 0
        for q in range(cols):
            f[q + 1] = np.int64(g[r, q]) * g[r, q]
        k = 0
        v[0] = 0
        z[0] = -np.inf
        z[1] = np.inf
        for q in range(1, n):
            while True:
                p = v[k]
                s = ((f[q] + q * q) - (f[p] + p * p)) / (2.0 * (q - p))
                if s <= z[k]:
                    k -= 1
                else:
                    break
            k += 1
            v[k] = q
            z[k] = s
            z[k + 1] = np.inf
        k = 0
        for q in range(1, n - 1):
            while z[k + 1] < q:
                k += 1
            if not occupied[r, q - 1]:
                p = v[k]
                out[r, q - 1] = (math.sqrt(float((q - p) * (q - p) + f[p])) - 0.5) * resolution
    return out


class GridMap:
    """An occupancy grid; read-only after construction.

    Arguments: ``cells`` int8 array [rows, cols] of FREE/OCCUPIED/UNKNOWN (row 0 at the bottom);
    ``resolution`` [m/cell]; ``origin`` (x, y, yaw) of the lower-left corner of cell (0, 0).
    """

    def __init__(
        self,
        cells: np.ndarray,
        resolution: float,
        origin: tuple[float, float, float] = (0.0, 0.0, 0.0),
        *,
        name: str = "",
    ):
        cells = np.asarray(cells)
        if cells.ndim != 2 or min(cells.shape) < 1:
            raise ConfigError("must be a non-empty 2-D array", field="cells", value=cells.shape)
        if cells.size > MAX_MAP_CELLS:
            raise ConfigError(
                f"{cells.size} cells, over the limit of {MAX_MAP_CELLS}",
                field="cells",
                value=cells.shape,
            )
        if not _valid_cells(cells):
            raise ConfigError(
                "values must be FREE (0), OCCUPIED (100) or UNKNOWN (-1)", field="cells"
            )
        if not (math.isfinite(resolution) and resolution > 0):
            raise ConfigError("must be a finite number > 0", field="resolution", value=resolution)
        if len(origin) != 3 or not all(math.isfinite(float(v)) for v in origin):
            raise ConfigError(
                "must be three finite numbers [x, y, yaw]", field="origin", value=origin
            )
        self.cells = cells.astype(np.int8, copy=True)
        self.cells.setflags(write=False)
        self.resolution = float(resolution)
        self.origin = tuple(float(v) for v in origin)
        self.name = name
        self._cos = math.cos(self.origin[2])
        self._sin = math.sin(self.origin[2])

    # -- construction helpers -------------------------------------------------------------------

    @classmethod
    def from_occupancy(
        cls,
        occupied: np.ndarray,
        resolution: float,
        origin: tuple[float, float, float] = (0.0, 0.0, 0.0),
        *,
        name: str = "",
    ) -> GridMap:
        """From a boolean array [rows, cols] (True = occupied), row 0 at the bottom."""
        occ = np.asarray(occupied, dtype=bool)
        return cls(np.where(occ, OCCUPIED, FREE), resolution, origin, name=name)

    @classmethod
    def from_ascii(
        cls,
        art: str,
        resolution: float,
        origin: tuple[float, float, float] = (0.0, 0.0, 0.0),
        *,
        name: str = "",
    ) -> GridMap:
        """From ASCII art, first line at the top.

        ``#`` occupied, ``.`` or space free, ``?`` unknown.

        Lines are padded with free cells to the longest one.
        """
        lines = [line for line in art.strip("\n").splitlines()]
        if not lines:
            raise ConfigError("ASCII map is empty", field="art")
        width = max(len(line) for line in lines)
        table = {"#": OCCUPIED, ".": FREE, " ": FREE, "?": UNKNOWN}
        cells = np.full((len(lines), width), FREE, dtype=np.int8)
        for r, line in enumerate(lines):
            for c, ch in enumerate(line):
                if ch not in table:
                    raise ConfigError(
                        "unknown character in ASCII map (use '#', '.', ' ' or '?')",
                        field=f"art[line {r + 1}, column {c + 1}]",
                        value=ch,
                    )
                cells[r, c] = table[ch]
        return cls(cells[::-1], resolution, origin, name=name)

    # -- geometry -------------------------------------------------------------------------------

    @property
    def shape(self) -> tuple[int, int]:
        """(rows, cols)."""
        return self.cells.shape  # type: ignore[return-value]

    @property
    def size(self) -> tuple[float, float]:
        """Extent (width along the map's x, height along its y) [m]."""
        return self.shape[1] * self.resolution, self.shape[0] * self.resolution

    @cached_property
    def occupied(self) -> np.ndarray:
        """Boolean [rows, cols]: not drivable (OCCUPIED or UNKNOWN)."""
        occ = self.cells != FREE
        occ.setflags(write=False)
        return occ

    @property
    def frame(self) -> tuple[float, float, float, float, float]:
        """(resolution, origin x, origin y, cos yaw, sin yaw): the map frame as the compiled
        kernels (laser, planner, trackers) take it."""
        return self.resolution, self.origin[0], self.origin[1], self._cos, self._sin

    def to_map_frame(self, points: np.ndarray) -> np.ndarray:
        """World points [..., 2] → map-frame metric coordinates [..., 2] (origin at cell (0,0))."""
        p = np.asarray(points, dtype=float)
        dx, dy = p[..., 0] - self.origin[0], p[..., 1] - self.origin[1]
        return np.stack((self._cos * dx + self._sin * dy, -self._sin * dx + self._cos * dy), -1)

    def to_world(self, map_points: np.ndarray) -> np.ndarray:
        """Map-frame metric coordinates [..., 2] → world points [..., 2]."""
        q = np.asarray(map_points, dtype=float)
        x = self.origin[0] + self._cos * q[..., 0] - self._sin * q[..., 1]
        y = self.origin[1] + self._sin * q[..., 0] + self._cos * q[..., 1]
        return np.stack((x, y), -1)

    def cell_index(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(row, col, inside) of the cells holding world points [..., 2]; a non-finite or far-off
        point is outside (row, col clipped to one cell beyond the map)."""
        with np.errstate(over="ignore", invalid="ignore"):
            q = self.to_map_frame(points) / self.resolution
        rows, cols = self.shape
        q = np.nan_to_num(q, nan=-1.0, posinf=float(max(rows, cols)), neginf=-1.0)
        col = np.floor(np.clip(q[..., 0], -1.0, cols)).astype(np.int64)
        row = np.floor(np.clip(q[..., 1], -1.0, rows)).astype(np.int64)
        inside = (row >= 0) & (row < self.shape[0]) & (col >= 0) & (col < self.shape[1])
        return row, col, inside

    def cell_centres(self) -> np.ndarray:
        """World coordinates of every cell centre [rows, cols, 2]."""
        r, c = np.mgrid[0 : self.shape[0], 0 : self.shape[1]]
        q = np.stack(((c + 0.5) * self.resolution, (r + 0.5) * self.resolution), -1)
        return self.to_world(q)

    # -- queries --------------------------------------------------------------------------------

    def is_occupied(self, points: np.ndarray) -> np.ndarray:
        """Boolean [...]: world points [..., 2] on an occupied or unknown cell, or off the map."""
        row, col, inside = self.cell_index(points)
        out = np.ones(inside.shape, dtype=bool)
        out[inside] = self.occupied[row[inside], col[inside]]
        return out

    @cached_property
    def clearance_field(self) -> np.ndarray:
        """Distance [m] from each cell centre to the nearest occupied cell's edge [rows, cols].

        Euclidean distance transform between cell centres minus half a cell (exact for walls
        along the grid axes); 0 on occupied cells. The map's edge counts as occupied.
        """
        field = clearance_kernel(self.occupied, self.resolution)
        field.setflags(write=False)
        return field

    @cached_property
    def signed_distance_field(self) -> np.ndarray:
        """Signed distance [m] from each cell centre to the boundary between free and occupied
        cells [rows, cols], float32: > 0 in free space, < 0 inside walls (UNKNOWN and the map's
        edge count as walls), ±half a cell on the cells either side of a wall face, so its
        bilinear interpolation between cell centres crosses zero on the face itself — where the
        laser's returns lie. The field that scan matching descends (:mod:`trax_gym.localization`).
        """
        from scipy import ndimage

        free = np.pad(~self.occupied, 1, constant_values=False)
        outside = ndimage.distance_transform_edt(free)[1:-1, 1:-1]
        inside = ndimage.distance_transform_edt(~free)[1:-1, 1:-1]
        field = np.where(self.occupied, 0.5 - inside, outside - 0.5) * self.resolution
        field = field.astype(np.float32)
        field.setflags(write=False)
        return field

    def clearance(self, points: np.ndarray) -> np.ndarray:
        """Clearance [m] at world points [..., 2] (the field of their cells; 0 off the map)."""
        row, col, inside = self.cell_index(points)
        out = np.zeros(inside.shape)
        out[inside] = self.clearance_field[row[inside], col[inside]]
        return out

    def min_clearance(self, points: np.ndarray) -> float:
        """Least clearance [m] over world points [k, 2]: :meth:`clearance` then ``min``, compiled
        for the per-step footprint query."""
        pts = np.ascontiguousarray(points, dtype=float).reshape(-1, 2)
        return float(_field_min(self.clearance_field, *self.frame, pts, 0.0))

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, GridMap):
            return NotImplemented
        return (
            self.resolution == other.resolution
            and self.origin == other.origin
            and np.array_equal(self.cells, other.cells)
        )

    __hash__ = None  # type: ignore[assignment]

    def __getstate__(self) -> dict:
        # What trax_gym.sim.cache keeps on the grid (pymunk worlds among it) stays behind.
        return {k: v for k, v in self.__dict__.items() if k != "_per_grid_values"}

    def __repr__(self) -> str:
        w, h = self.size
        return (
            f"GridMap({self.name or 'unnamed'}: {self.shape[1]}x{self.shape[0]} cells, "
            f"{self.resolution} m/cell, {w:.2f} m x {h:.2f} m, origin {self.origin})"
        )
