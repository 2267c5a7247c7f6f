"""Build grid maps of buildings from rectangles: carve rooms, corridors and doors out of walls.

    layout = Layout(width=10.0, height=8.0)          # all wall to begin with [m]
    layout.carve(0.1, 0.1, 9.1, 1.9)                  # a corridor (x0, y0, x1, y1) [m]
    layout.carve(7.3, 0.1, 9.1, 7.9)                  # and the corridor it turns into
    grid = layout.grid("l_turn")

Coordinates are metres in the map frame with the origin at the lower-left corner; rectangles are
snapped to whole cells (a cell is free when its centre lies inside a carved rectangle).
"""

from __future__ import annotations

import math

import numpy as np

from trax_gym.config import ConfigError
from trax_gym.maps.grid_map import GridMap


class Layout:
    """A building drawn with rectangles on a grid of ``resolution`` [m/cell]."""

    def __init__(self, width: float, height: float, resolution: float = 0.05):
        if not (width > 0 and height > 0 and resolution > 0):
            raise ConfigError(
                "width, height and resolution must be > 0", value=[width, height, resolution]
            )
        self.resolution = resolution
        cols, rows = math.ceil(width / resolution - 1e-9), math.ceil(height / resolution - 1e-9)
        self.occupied = np.ones((rows, cols), dtype=bool)
        centres = (np.arange(max(rows, cols)) + 0.5) * resolution
        self._xc, self._yc = centres[:cols], centres[:rows]

    def _mask(self, x0: float, y0: float, x1: float, y1: float) -> tuple[slice, slice]:
        cols = np.flatnonzero((self._xc > min(x0, x1)) & (self._xc < max(x0, x1)))
        rows = np.flatnonzero((self._yc > min(y0, y1)) & (self._yc < max(y0, y1)))
        if cols.size == 0 or rows.size == 0:
            return slice(0, 0), slice(0, 0)
        return slice(rows[0], rows[-1] + 1), slice(cols[0], cols[-1] + 1)

    def carve(self, x0: float, y0: float, x1: float, y1: float) -> Layout:
        """Make the rectangle free space (a room, a corridor, a door opening)."""
        self.occupied[self._mask(x0, y0, x1, y1)] = False
        return self

    def wall(self, x0: float, y0: float, x1: float, y1: float) -> Layout:
        """Make the rectangle occupied (a wall, a pillar, a piece of fixed furniture)."""
        self.occupied[self._mask(x0, y0, x1, y1)] = True
        return self

    def grid(self, name: str = "") -> GridMap:
        """The map built so far."""
        return GridMap.from_occupancy(self.occupied, self.resolution, name=name)
