"""Map-based localisation: the odometry pose corrected by matching the laser against the map.

The thesis's chair knew where it was by odometry alone (§2.1, calibrated in §3: about 0.15 m
end-point error after a 64 m loop, §3.2.5), and the planner followed the global path on that
estimate (§5). :class:`MapLocalizer` keeps a pose in the map's frame from what the chair itself
measures — the odometry pose, the laser's ranges — and the prior (the map, the profile's laser
mount and beam angles). It never reads the simulator's truth, imports nothing of the simulator,
and runs unchanged on the real chair. Each update is one step of a filter:

1. **predict** — the odometry increment since the last update, (Δx, Δy, Δθ) in the previous
   odometry body frame (the composition of (2.8)'s steps), is applied to the last estimate; its
   covariance P grows by the odometry's noise, proportional to the distance and the turn;
2. **correct** — the laser's returns, placed through the mount at the predicted pose, are pulled
   onto the map's walls: a few Gauss–Newton steps on

       E(x) = Σ_i w_i d(p_i(x))² / σ_b² + (x − x̂)ᵀ P⁻¹ (x − x̂)

   with d the map's signed distance to the nearest wall face (bilinear between cell centres,
   :attr:`~trax_gym.maps.GridMap.signed_distance_field`), x̂ the prediction and w_i a robust
   weight: Cauchy, 1 / (1 + (d/c)²), and 0 beyond the outlier distance, so returns of unmapped
   obstacles (a chair, a box, a person), which lie far from any mapped wall, do not pull. Returns
   at the laser's maximum range carry no information (nothing was hit) and are dropped, as are
   lone returns (phantoms, §1.4) and points off the map. With no or few returns left — an open
   hall, a laser blinded by people — the estimate is the odometry's prediction and P grows,
   so the next scan that sees walls corrects it. The laser's information is capped at
   ``effective_beams`` returns: neighbouring beams see the same stretch of wall and the map's
   cells quantise it, so their errors are not independent.

P afterwards is (P⁻¹ + H)⁻¹, H the laser's information at the solution; along a long featureless
corridor H has no component along it and odometry carries that direction alone.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
from numba import njit

from trax_gym.config import check, check_finite
from trax_gym.maps.grid_map import grid_coords

if TYPE_CHECKING:
    from trax_gym.agents.base import Prior


@dataclass(frozen=True)
class LocalizerParams:
    """The scan matcher's settings, with the reason for each."""

    iterations: int = 6
    """Gauss–Newton steps per update at most [-]: from a prediction a few centimetres off, the
    step shrinks below a millimetre within three or four."""
    robust_scale: float = 0.04
    """c of the Cauchy weight 1 / (1 + (d/c)²) [m]: a return 4 cm off a wall counts half. The
    range noise is 0.01 m and a 0.05–0.10 m map cell puts a diagonal wall face a few centimetres
    either way."""
    outlier_distance: float = 0.30
    """Returns farther than this [m] from any mapped wall, at the current estimate, are not the
    map (unmapped obstacles, people) and get weight 0. Larger than any error the filter should
    still correct, smaller than the 0.5–1 m an obstacle in a corridor stands off the walls."""
    beam_sigma: float = 0.03
    """σ_b [m]: the distance of a matched return to its wall that one return's information
    stands for: range noise and the map's cells."""
    effective_beams: float = 40.0
    """The laser's information is scaled down to at most this many independent returns [-]:
    neighbouring beams share a wall and its quantisation."""
    min_returns: int = 8
    """With fewer matched returns than this [-] the scan is not used (the prediction stands)."""
    neighbour_tolerance: float = 0.05
    """A return counts only if a neighbouring beam's range is within this [m] plus
    ``neighbour_fraction`` of its range: a lone return is a reflection (a phantom, §1.4)."""
    neighbour_fraction: float = 0.2
    """The part of the tolerance that grows with the range [-]. A wall seen at grazing incidence
    (the far returns along a corridor, which fix the heading) has neighbours that differ by
    Δα / tan α of the range, 12 % at 8° from the wall with 1° beams; the planner's fixed 5 cm
    drops every return beyond about 3 m in a 1.6 m corridor. A phantom closer than 80 % of the
    surface behind it is still dropped; a nearer one lies by the wall and the robust weight
    takes it."""
    min_range: float = 0.05
    """Returns shorter than this [m] are dropped: dirt on the window or the chair itself."""
    distance_noise: float = 0.02
    """Odometry position noise per metre driven [m/m] (σ, added to P each update): twice the
    calibrated chair's growth (0.15 m over 64 m, §3.2.5), so the laser is trusted over odometry."""
    turn_noise: float = 0.02
    """Odometry heading noise per radian turned [rad/rad] (σ): a wheel-base error of 2 % (3.3)."""
    heading_noise_per_metre: float = 0.005
    """Odometry heading noise per metre driven [rad/m] (σ): unequal wheel radii (3.1)–(3.2)."""
    floor_noise: tuple[float, float] = (0.001, 0.0005)
    """Position [m] and heading [rad] noise added every update even at a standstill (σ), so the
    filter keeps listening to the laser."""
    start_sigma: tuple[float, float] = (0.05, 0.035)
    """σ of the start pose given to :meth:`MapLocalizer.reset`: position [m] and heading [rad]
    (5 cm, 2°: a chair placed at its start mark by hand)."""

    def __post_init__(self) -> None:
        check(
            isinstance(self.iterations, int) and self.iterations >= 1,
            "iterations",
            self.iterations,
            "must be an integer >= 1",
        )
        for name in (
            "robust_scale",
            "outlier_distance",
            "beam_sigma",
            "effective_beams",
            "neighbour_tolerance",
        ):
            check_finite(name, getattr(self, name), positive=True)
        for name in (
            "min_range",
            "neighbour_fraction",
            "distance_noise",
            "turn_noise",
            "heading_noise_per_metre",
        ):
            check_finite(name, getattr(self, name), nonneg=True)
        check(
            isinstance(self.min_returns, int) and self.min_returns >= 3,
            "min_returns",
            self.min_returns,
            "must be an integer >= 3 (three returns fix x, y, θ)",
        )
        for name in ("floor_noise", "start_sigma"):
            value = getattr(self, name)
            check(len(value) == 2, name, value, "must be two numbers [position, heading]")
            for v in value:
                check_finite(name, v, positive=True)


# -- the compiled kernel ---------------------------------------------------------------------------


@njit(cache=True)
def _field_at(field, resolution, ox, oy, cos_m, sin_m, x, y, out):
    """Bilinear value of a cell-centred field at world (x, y) and its world gradient: out =
    (value, ∂/∂x, ∂/∂y). False (out untouched) outside the map's cell centres."""
    rows, cols = field.shape
    gx, gy = grid_coords(resolution, ox, oy, cos_m, sin_m, x, y)
    u, v = gx - 0.5, gy - 0.5  # from the cell centres
    i, j = math.floor(u), math.floor(v)
    if i < 0 or j < 0 or i + 1 >= cols or j + 1 >= rows:
        return False
    fu, fv = u - i, v - j
    f00, f01 = field[j, i], field[j, i + 1]
    f10, f11 = field[j + 1, i], field[j + 1, i + 1]
    out[0] = (1.0 - fv) * ((1.0 - fu) * f00 + fu * f01) + fv * ((1.0 - fu) * f10 + fu * f11)
    du = ((1.0 - fv) * (f01 - f00) + fv * (f11 - f10)) / resolution
    dv = ((1.0 - fu) * (f10 - f00) + fu * (f11 - f01)) / resolution
    out[1] = du * cos_m - dv * sin_m
    out[2] = du * sin_m + dv * cos_m
    return True


@njit(cache=True)
def match_scan(
    field, resolution, ox, oy, cos_m, sin_m, body, prior_pose, prior_info, settings, pose, info
):
    """Gauss–Newton on the robust scan-to-map cost with the prior term (the module's E(x)).

    ``field`` the signed distance field [rows, cols] [m] in the map frame (resolution, origin,
    yaw as cos/sin); ``body`` [M, 2] the returns in the chassis frame [m]; ``prior_pose`` [3]
    the prediction x̂ and ``prior_info`` [3, 3] P⁻¹; ``settings`` = (iterations, robust scale,
    outlier distance, σ_b, effective beams, min returns). ``pose`` [3] is the start and receives
    the solution, ``info`` [3, 3] receives H, the laser's information there (0 when the scan
    was not used). Returns the number of matched returns (weight > 0) at the solution.
    """
    iterations = int(settings[0])
    c, r_out, sigma, n_eff, n_min = settings[1], settings[2], settings[3], settings[4], settings[5]
    sample = np.empty(3)
    h = np.zeros((3, 3))
    g = np.zeros(3)
    matched = 0
    for it in range(iterations + 1):
        x, y, th = pose[0], pose[1], pose[2]
        ct, st = math.cos(th), math.sin(th)
        h[:] = 0.0
        g[:] = 0.0
        wsum = 0.0
        matched = 0
        for k in range(body.shape[0]):
            rx = ct * body[k, 0] - st * body[k, 1]
            ry = st * body[k, 0] + ct * body[k, 1]
            if not _field_at(field, resolution, ox, oy, cos_m, sin_m, x + rx, y + ry, sample):
                continue
            d = sample[0]
            if abs(d) > r_out:
                continue
            w = 1.0 / (1.0 + (d / c) ** 2)
            j0, j1 = sample[1], sample[2]
            j2 = -j0 * ry + j1 * rx  # ∂d/∂θ
            jac = (j0, j1, j2)
            for a in range(3):
                g[a] += w * jac[a] * d
                for b in range(3):
                    h[a, b] += w * jac[a] * jac[b]
            wsum += w
            matched += 1
        if matched < n_min:
            h[:] = 0.0
            g[:] = 0.0
            matched = 0
        else:
            scale = min(1.0, n_eff / wsum) / (sigma * sigma)
            h *= scale
            g *= scale
        if it == iterations:
            break  # the information at the solution
        e = pose - prior_pose
        e[2] = (e[2] + math.pi) % (2.0 * math.pi) - math.pi
        step = -np.linalg.solve(h + prior_info, g + prior_info @ e)
        pose += step
        if abs(step[0]) + abs(step[1]) < 1e-5 and abs(step[2]) < 1e-5:
            iterations = it + 1  # one more pass for the information at the solution
    info[:] = h
    return matched


# -- the filter ------------------------------------------------------------------------------------


def _compose(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Pose ``a`` ⊕ relative motion ``b`` (given in a's body frame)."""
    c, s = math.cos(a[2]), math.sin(a[2])
    th = (a[2] + b[2] + math.pi) % (2.0 * math.pi) - math.pi
    return np.array([a[0] + c * b[0] - s * b[1], a[1] + s * b[0] + c * b[1], th])


def _relative(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """The motion from pose ``a`` to pose ``b`` in a's body frame (a ⊕ result = b)."""
    c, s = math.cos(a[2]), math.sin(a[2])
    dx, dy = b[0] - a[0], b[1] - a[1]
    dth = (b[2] - a[2] + math.pi) % (2.0 * math.pi) - math.pi
    return np.array([c * dx + s * dy, -s * dx + c * dy, dth])


class MapLocalizer:
    """The pose in the map from odometry and laser (the module's filter); one drive at a time.

    ``reset(prior, start_pose)`` before a drive with the prior (map, profile) and the believed
    start pose in the map's frame; then ``update(observation)`` each control period with the
    observation's ``pose`` (odometry x, y, θ) and ``laser`` (ranges, right to left) gives the
    corrected pose (x [m], y [m], θ [rad]). The first update after a reset takes its odometry
    pose as the start pose's: a start pose that differs from the odometry's (the chair placed
    by hand, odometry zeroed) is carried through as a fixed offset until the laser corrects it.
    """

    def __init__(self, params: LocalizerParams | None = None):
        self.params = params or LocalizerParams()
        p = self.params
        self._settings = np.array(
            [
                p.iterations,
                p.robust_scale,
                p.outlier_distance,
                p.beam_sigma,
                p.effective_beams,
                p.min_returns,
            ],
            dtype=float,
        )
        self._grid: Any = None

    def parameters(self) -> dict[str, Any]:
        return asdict(self.params)

    def reset(self, prior: Prior, start_pose) -> None:
        """Start a drive on ``prior``'s map at ``start_pose`` (x, y, θ) [m, m, rad]."""
        start = np.asarray(start_pose, dtype=float).reshape(-1)
        if start.shape != (3,) or not np.isfinite(start).all():
            raise ValueError(
                f"start_pose: must be three finite numbers (x, y, θ), got {start_pose}"
            )
        grid, profile = prior.grid, prior.profile
        if grid is not self._grid:
            self._grid = grid
            self._field = grid.signed_distance_field
            self._frame = grid.frame
        g, laser = profile.geometry, profile.laser
        self._mount = np.array([g.laser_x, g.laser_y, g.laser_yaw])
        angles = g.laser_yaw + laser.angles
        self._cos, self._sin = np.cos(angles), np.sin(angles)
        self._max_range = laser.max_range
        sxy, sth = self.params.start_sigma
        self.pose = start.copy()
        self.pose[2] = (start[2] + math.pi) % (2.0 * math.pi) - math.pi
        self.covariance = np.diag([sxy**2, sxy**2, sth**2])
        """P, the estimate's covariance [m², m², rad²]."""
        self.matched = 0
        """Returns matched to the map by the last update [-]."""
        self._odometry: np.ndarray | None = None
        self._info = np.zeros((3, 3))

    def returns(self, ranges) -> np.ndarray:
        """The laser's usable returns [M, 2] in the chassis frame [m]: not at the maximum range,
        not shorter than ``min_range``, with a neighbouring beam alike (no phantoms)."""
        p = self.params
        r = np.asarray(ranges, dtype=float)
        if r.shape != self._cos.shape:
            raise ValueError(
                f"observation['laser']: {r.size} ranges, the profile has {self._cos.size} beams"
            )
        hit = (r < self._max_range - 1e-6) & (r >= p.min_range)
        tolerance = p.neighbour_tolerance + p.neighbour_fraction * np.minimum(r[1:], r[:-1])
        near = np.abs(np.diff(r)) < tolerance
        neighbour = np.zeros_like(hit)
        neighbour[1:] |= near
        neighbour[:-1] |= near
        hit &= neighbour
        rr = r[hit]
        return np.column_stack(
            (self._mount[0] + rr * self._cos[hit], self._mount[1] + rr * self._sin[hit])
        )

    def predict(self, odometry: np.ndarray) -> None:
        """Move the estimate by the odometry increment since the last update; grow P."""
        p = self.params
        if self._odometry is None:
            self._odometry = odometry
            return
        step = _relative(self._odometry, odometry)
        self._odometry = odometry
        self.pose = _compose(self.pose, step)
        dist, turn = math.hypot(step[0], step[1]), abs(step[2])
        s_xy = p.distance_noise * dist + p.floor_noise[0]
        s_th = p.turn_noise * turn + p.heading_noise_per_metre * dist + p.floor_noise[1]
        self.covariance = self.covariance + np.diag([s_xy**2, s_xy**2, s_th**2])

    def correct(self, body: np.ndarray) -> None:
        """Pull the returns [M, 2] (chassis frame) onto the map's walls from the prediction."""
        prior_pose = self.pose.copy()
        prior_info = np.linalg.inv(self.covariance)
        pose = prior_pose.copy()
        self.matched = int(
            match_scan(
                self._field,
                *self._frame,
                np.ascontiguousarray(body),
                prior_pose,
                prior_info,
                self._settings,
                pose,
                self._info,
            )
        )
        pose[2] = (pose[2] + math.pi) % (2.0 * math.pi) - math.pi
        self.pose = pose
        if self.matched:
            cov = np.linalg.inv(prior_info + self._info)
            self.covariance = 0.5 * (cov + cov.T)

    def update(self, observation: dict[str, np.ndarray]) -> np.ndarray:
        """The corrected pose (x [m], y [m], θ [rad]) [3] from one observation's odometry
        ``pose`` and ``laser`` ranges."""
        odometry = np.asarray(observation["pose"], dtype=float).reshape(-1)
        if odometry.shape != (3,) or not np.isfinite(odometry).all():
            raise ValueError(f"observation['pose']: must be three finite numbers, got {odometry}")
        if self._grid is None:
            raise RuntimeError("MapLocalizer.update before reset(prior, start_pose)")
        self.predict(odometry)
        self.correct(self.returns(observation["laser"]))
        return self.pose.copy()
