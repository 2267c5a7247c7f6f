"""Compiled clearance queries of the chair's footprint, one call per query.

The footprint's outline is given as points in the body frame [k, 2] [m] and the pose
(x, y, θ) of the rear-axle middle; the rotation into the world and the look-up in the map's
clearance field happen in one compiled loop, with no temporary arrays.
"""

from __future__ import annotations

import math

from numba import njit

from trax_gym.maps.grid_map import grid_coords


@njit(cache=True)
def footprint_field_min(field, resolution, ox, oy, cos_yaw, sin_yaw, body, x, y, th, outside):
    """Least value of a cell field [rows, cols] at the body points [k, 2] placed at pose
    (x, y, θ); ``outside`` for points off the map. The map frame is ``GridMap.frame``."""
    rows, cols = field.shape
    c, s = math.cos(th), math.sin(th)
    best = math.inf
    for k in range(body.shape[0]):
        bx, by = body[k, 0], body[k, 1]
        px, py = x + c * bx - s * by, y + s * bx + c * by
        gx, gy = grid_coords(resolution, ox, oy, cos_yaw, sin_yaw, px, py)
        col, row = math.floor(gx), math.floor(gy)
        value = field[row, col] if 0 <= row < rows and 0 <= col < cols else outside
        best = min(best, value)
    return best
