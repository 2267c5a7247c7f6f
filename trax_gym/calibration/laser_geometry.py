"""Laser geometry for calibration: a wall's line from one scan, scan points, scan matching.

- :func:`wall_line`: the wall straight ahead as a line fitted (total least squares, with outliers
  such as phantom returns dropped) to the beams within ±8° of the laser axis: its perpendicular
  distance from the laser [m] and the bearing ψ of its foot [rad] (0 when square to it).
- :func:`scan_points`: a scan's returns as points in the laser frame.
- :func:`match_scans`: the rigid motion between two scans taken at nearly the same pose
  (point-to-point ICP), used to measure how far the chair's true heading differs between the
  start and the end of the circle laps (§3.2.4).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree


@dataclass(frozen=True)
class WallLine:
    """A wall seen by the laser: perpendicular distance [m], bearing of its foot ψ [rad]."""

    distance: float
    angle: float
    points: int


def wall_line(
    ranges: np.ndarray,
    angles: np.ndarray,
    max_range: float,
    *,
    half_width: float = math.radians(8.0),
    min_points: int = 8,
) -> WallLine | None:
    """The line through the returns within ±``half_width`` of the axis, or None if too few."""
    ranges = np.asarray(ranges, float)
    keep = (np.abs(angles) <= half_width) & (ranges < max_range - 1e-3) & np.isfinite(ranges)
    pts = np.column_stack([ranges * np.cos(angles), ranges * np.sin(angles)])[keep]
    if len(pts):  # a phantom return would dominate the first fit: keep the wall's depth band
        pts = pts[np.abs(pts[:, 0] - np.median(pts[:, 0])) < 0.3]
    for _ in range(3):
        if len(pts) < min_points:
            return None
        centre = pts.mean(axis=0)
        _, _, vt = np.linalg.svd(pts - centre, full_matrices=False)
        normal = vt[1]
        res = (pts - centre) @ normal
        scale = max(3.0 * 1.4826 * float(np.median(np.abs(res))), 0.02)
        inliers = np.abs(res) <= scale
        if inliers.all():
            break
        pts = pts[inliers]
    d = float(centre @ normal)
    if d < 0:
        normal, d = -normal, -d
    return WallLine(distance=d, angle=float(math.atan2(normal[1], normal[0])), points=len(pts))


def scan_points(ranges: np.ndarray, angles: np.ndarray, max_range: float) -> np.ndarray:
    """Returns [k, 2] [m] in the laser frame (beams at max range, i.e. no return, dropped)."""
    ranges = np.asarray(ranges, float)
    keep = (ranges < max_range - 1e-3) & np.isfinite(ranges)
    return np.column_stack([ranges * np.cos(angles), ranges * np.sin(angles)])[keep]


def _normals(points: np.ndarray, gap: float = 0.15) -> np.ndarray:
    """Unit normals [k, 2] of a scan's points from their neighbours along the scan (NaN where a
    neighbour is missing or farther than ``gap`` [m])."""
    out = np.full_like(points, np.nan)
    if len(points) < 3:
        return out
    d = points[2:] - points[:-2]
    near = (np.hypot(*(points[2:] - points[1:-1]).T) < gap) & (
        np.hypot(*(points[1:-1] - points[:-2]).T) < gap
    )
    length = np.hypot(d[:, 0], d[:, 1])
    n = np.column_stack([-d[:, 1], d[:, 0]]) / np.where(length > 0, length, np.nan)[:, None]
    out[1:-1][near] = n[near]
    return out


def match_scans(
    reference: np.ndarray, moved: np.ndarray, *, iterations: int = 40, reject: float = 0.2
) -> tuple[float, np.ndarray]:
    """Rotation [rad] and translation [2] [m] taking ``moved`` points onto ``reference``.

    Point-to-line ICP (Gauss-Newton on the distances to the reference scan's local lines, so the
    1° beam spacing of the two scans does not bias it) from the identity; assumes the poses differ
    by a few cm and degrees. Points are in scan order.
    """
    normals = _normals(reference)
    good = np.isfinite(normals[:, 0])
    ref, nrm = reference[good], normals[good]
    tree = cKDTree(ref)
    x = np.zeros(3)  # rotation, tx, ty
    for _ in range(iterations):
        c, s = math.cos(x[0]), math.sin(x[0])
        p = moved @ np.array([[c, s], [-s, c]]) + x[1:]
        dist, idx = tree.query(p)
        ok = dist < reject
        if ok.sum() < 10:
            break
        q, n, m = ref[idx[ok]], nrm[idx[ok]], moved[ok]
        r = np.einsum("ij,ij->i", p[ok] - q, n)
        dp = np.column_stack([-s * m[:, 0] - c * m[:, 1], c * m[:, 0] - s * m[:, 1]])
        jac = np.column_stack([np.einsum("ij,ij->i", dp, n), n])
        step = np.linalg.lstsq(jac, -r, rcond=None)[0]
        x += step
        if np.abs(step).max() < 1e-8:
            break
    return float(x[0]), x[1:].copy()
