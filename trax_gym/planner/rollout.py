"""Compiled parts of the base-trajectory planner: rollout, footprint collision check, criterion.

All candidates of a replanning cycle go through one call of :func:`evaluate_candidates`: each is
run through the tricycle model (2.15)–(2.16) — the same compiled arc core the simulator and the
odometry use — with the steering angles the steering model (4.6) gives for its u2 sequence, its
footprint is checked against the occupancy grid (map plus laser layer) along every step (the
thesis's 7 points, §5.5, or the whole outline cell by cell: :func:`footprint_hits`),
its segment is tracked with the switching rules of §5.2, and it is scored by the criterion
(5.7)–(5.11):

    J = J1 f(γ) + J2 / Σ|Δl_i| + J3 S + C  [+ J4 min(d_min, d_cap) / d_cap]
    γ = θ_N − θ_ref wrapped to [−π, π];  f = 1 if |γ| < α, 0.5 if |γ| < β, else 0
    S = 1 if a segment switch is predicted;  C = −∞ if a collision is predicted

The bracketed clearance term is not the thesis's (J4 = 0 there): d_min is the smallest clearance
[m] of any checked footprint point over the played rollout, read from a clearance field of the
map and the laser layer (:func:`brush_clearance`), saturated at d_cap.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from trax_gym.maps.grid_map import grid_coords
from trax_gym.maps.path import segment_frame_core, switch_segment_core
from trax_gym.models.controller import wheel_step
from trax_gym.models.kinematics import arc_core, wrap_core


@njit(cache=True, inline="always")
def grid_cell(rows, cols, resolution, ox, oy, cos_m, sin_m, x, y):
    """(row, col, inside): the cell of a [rows, cols] grid that holds world point (x, y), and
    whether it lies on the grid. For reading several fields of one shape at one point (MPPI's
    clearance and laser layer) with one transform."""
    gx, gy = grid_coords(resolution, ox, oy, cos_m, sin_m, x, y)
    col, row = math.floor(gx), math.floor(gy)
    return row, col, not (row < 0 or row >= rows or col < 0 or col >= cols)


@njit(cache=True)
def cell_value(field, resolution, ox, oy, cos_m, sin_m, x, y, outside):
    """The value of the grid ``field`` at world point (x, y), or ``outside`` off the grid: the one
    cell lookup of the compiled agents (the planner's, the shield's and MPPI's rollouts)."""
    row, col, inside = grid_cell(
        field.shape[0], field.shape[1], resolution, ox, oy, cos_m, sin_m, x, y
    )
    if not inside:
        return outside
    return field[row, col]


@njit(cache=True, inline="always")
def segment_on_cells(occ, gx0, gy0, gx1, gy1):
    """Whether the straight segment from (gx0, gy0) to (gx1, gy1), in grid coordinates
    (:func:`~trax_gym.maps.grid_map.grid_coords`), crosses an occupied cell of ``occ`` or leaves
    the grid: every cell it passes through is visited, in order (Amanatides & Woo's traversal),
    so nothing of a cell's area slips between its ends. A segment through a cell's corner
    exactly visits one of the two cells beside it."""
    rows, cols = occ.shape
    col, row = math.floor(gx0), math.floor(gy0)
    steps = abs(math.floor(gx1) - col) + abs(math.floor(gy1) - row)
    dx, dy = gx1 - gx0, gy1 - gy0
    step_c = 1 if dx > 0.0 else -1
    step_r = 1 if dy > 0.0 else -1
    # the segment's parameter in [0, 1] at the next column and row boundary, and per cell
    t_col = ((col + (1 if dx > 0.0 else 0)) - gx0) / dx if dx != 0.0 else math.inf
    t_row = ((row + (1 if dy > 0.0 else 0)) - gy0) / dy if dy != 0.0 else math.inf
    dt_col = abs(1.0 / dx) if dx != 0.0 else math.inf
    dt_row = abs(1.0 / dy) if dy != 0.0 else math.inf
    for _ in range(steps + 1):
        if row < 0 or row >= rows or col < 0 or col >= cols or occ[row, col]:
            return True
        if t_col < t_row:
            col += step_c
            t_col += dt_col
        else:
            row += step_r
            t_row += dt_row
    return False


@njit(cache=True)
def footprint_hits(occ, resolution, ox, oy, cos_m, sin_m, body, outline, x, y, th):
    """Whether the footprint at pose (x, y, θ) touches an occupied cell of ``occ`` (or leaves the
    grid). With ``outline`` [V, 2] (body frame; :func:`~trax_gym.planner.planner.
    footprint_corners`) the closed polygon through its vertices is checked exactly, edge by
    edge and cell by cell (:func:`segment_on_cells`): the simulator's walls are those cells, so
    a cell's corner that pokes into an edge is a hit, as it is a contact there. With V = 0 the
    points ``body`` [P, 2] (body frame) are checked instead (the thesis's 7 points, §5.5)."""
    ct, st = math.cos(th), math.sin(th)
    n = outline.shape[0]
    if n > 0:
        bx, by = outline[n - 1, 0], outline[n - 1, 1]
        gx0, gy0 = grid_coords(
            resolution, ox, oy, cos_m, sin_m, x + ct * bx - st * by, y + st * bx + ct * by
        )
        for p in range(n):
            bx, by = outline[p, 0], outline[p, 1]
            gx, gy = grid_coords(
                resolution, ox, oy, cos_m, sin_m, x + ct * bx - st * by, y + st * bx + ct * by
            )
            if segment_on_cells(occ, gx0, gy0, gx, gy):
                return True
            gx0, gy0 = gx, gy
        return False
    for p in range(body.shape[0]):
        bx, by = body[p, 0], body[p, 1]
        px, py = x + ct * bx - st * by, y + st * bx + ct * by
        if cell_value(occ, resolution, ox, oy, cos_m, sin_m, px, py, True):
            return True
    return False


@njit(cache=True, inline="always")
def _footprint_check(
    occ,
    clear,
    j4_field,
    resolution,
    ox,
    oy,
    cos_m,
    sin_m,
    body,
    outline,
    map_outline,
    map_occ,
    discs,
    disc_clear,
    j4_disc_clear,
    with_j4,
    x,
    y,
    th,
    d_min,
):
    """(hit, d_min): whether the footprint at pose (x, y, θ) touches an occupied cell (or leaves
    the grid; :func:`footprint_hits`) or ``map_outline`` touches one of ``map_occ``, and
    ``d_min`` lowered to the points' least clearance in ``j4_field`` when ``with_j4``. The
    collision check is skipped where every covering disc reads at least ``disc_clear`` in
    ``clear``, and the points' J4 where every disc reads at least ``j4_disc_clear`` in
    ``j4_field`` (see :func:`evaluate_candidates`)."""
    ct, st = math.cos(th), math.sin(th)
    n = discs.shape[0]
    free = n > 0  # no collision possible
    j4_free = n > 0 or not with_j4  # every point at least clear_cap from what J4 counts
    for q in range(n):
        if not free and (not with_j4 or not j4_free):
            break
        qx, qy = discs[q, 0], discs[q, 1]
        qx, qy = x + ct * qx - st * qy, y + st * qx + ct * qy
        if free and cell_value(clear, resolution, ox, oy, cos_m, sin_m, qx, qy, 0.0) < disc_clear:
            free = False
        if (
            with_j4
            and j4_free
            and cell_value(j4_field, resolution, ox, oy, cos_m, sin_m, qx, qy, 0.0) < j4_disc_clear
        ):
            j4_free = False
    if not free:
        if footprint_hits(occ, resolution, ox, oy, cos_m, sin_m, body, outline, x, y, th):
            return True, d_min
        if map_outline.shape[0] > 0 and footprint_hits(
            map_occ, resolution, ox, oy, cos_m, sin_m, body, map_outline, x, y, th
        ):
            return True, d_min
    if not j4_free:
        for p in range(body.shape[0]):
            bx, by = body[p, 0], body[p, 1]
            px, py = x + ct * bx - st * by, y + st * bx + ct * by
            d_min = min(d_min, cell_value(j4_field, resolution, ox, oy, cos_m, sin_m, px, py, 0.0))
    return False, d_min


@njit(cache=True)
def evaluate_candidates(
    start,
    speed,
    dt,
    wheelbase,
    tan_phi,
    body_points,
    outline,
    map_outline,
    map_occ,
    occ,
    resolution,
    ox,
    oy,
    cos_m,
    sin_m,
    frames,
    circles,
    theta_ref,
    segment,
    j1,
    j2,
    j3,
    alpha,
    beta,
    dl_floor,
    hard_steps,
    tail_penalty,
    clear,
    j4_field,
    j4,
    clear_cap,
    discs,
    disc_clear,
    substeps,
    score,
    collided,
    end_pose,
    switched,
    poses,
):
    """Roll out every candidate and score it.

    start (x, y, θ); speed V [m/s] held over the horizon; dt [s] per step; tan_phi [C, N] the
    tangent of each candidate's steering angle per step; body_points [P, 2] the footprint points
    in the body frame, ``outline`` [V, 2] the footprint's polygon, whose edges are checked cell
    by cell (V = 0: the points instead; :func:`footprint_hits`); ``map_outline`` [W, 2] a larger
    polygon checked against the map's own occupancy ``map_occ`` alone (a margin from the walls,
    not the laser's returns; W = 0: none); occ [rows, cols] the occupancy grid with its
    resolution and origin (ox, oy, yaw as cos/sin); the path as frames/circles/theta_ref and the
    current segment; criterion weights. A predicted collision within the first ``hard_steps``
    steps is fatal (C = −∞); a later one ends the rollout there at a cost of ``tail_penalty``
    times the unplayed fraction of the horizon (the thesis's C = −∞ everywhere is hard_steps =
    N). Σ|Δl| of a shortened rollout is scaled to N steps. ``clear`` [rows, cols] (the grid's
    shape, clearance [m] per cell to the map and the laser's returns, 0 off the grid) and, with
    j4 > 0, ``j4_field`` (the same shape: the clearance J4 counts, ``clear`` itself or one that
    reads no nearer than it anywhere) give each candidate the clearance term j4 · min(d_min,
    clear_cap) / clear_cap, d_min the least ``j4_field`` under its footprint's points. ``discs``
    [D, 2] (body frame) are the centres of discs that cover the footprint points: at a pose
    where ``clear`` reads at least ``disc_clear`` at every disc centre (the discs' radius plus
    the field's error) the footprint is not checked for a collision — nothing is near it — and
    where ``j4_field`` reads at least ``disc_clear`` + clear_cap at each, its points' J4 is not
    read either, which gives the same verdicts, and the same J4, as checking it. Pass D = 0 to
    check at every pose, and with j4 = 0 too, ``clear`` and ``j4_field`` are not read (pass any
    2-D arrays). The footprint is checked at ``substeps`` poses along each step (its end and,
    for more than 1, evenly before it): a corner that moves several centimetres a step can cut a
    wall's corner between two poses. A rollout that enters the goal circle ends there (S = 1).
    Writes score [C] (−inf on a predicted collision), collided [C], end_pose [C, 3], switched
    [C]; poses [C, N, 3] receives the predicted poses when it has C rows (pass an empty array to
    skip).

    Candidates whose tan φ begin like the candidate's before them (the tree, in its
    lexicographic order) share those steps: the rollout resumes from the state the one before
    had there (pose, segment, Σ|Δl|, switch, d_min), and a candidate whose shared steps already
    ended the one before (a collision, the goal) takes its results. The arithmetic of every step
    is the same, so the results are those of rolling out each candidate from the start.
    """
    n_cand, horizon = tan_phi.shape
    keep = poses.shape[0] == n_cand
    s = speed * dt
    last = frames.shape[0] - 1
    gx, gy, gr = circles[last + 1, 0], circles[last + 1, 1], circles[last + 1, 2]
    # The state before each step of the candidate before: where the next one resumes.
    at_x, at_y, at_th = np.empty(horizon + 1), np.empty(horizon + 1), np.empty(horizon + 1)
    at_seg = np.empty(horizon + 1, dtype=np.int64)
    at_dl, at_dmin = np.empty(horizon + 1), np.empty(horizon + 1)
    at_moved = np.empty(horizon + 1, dtype=np.bool_)
    at_x[0], at_y[0], at_th[0] = start[0], start[1], start[2]
    at_seg[0], at_dl[0], at_dmin[0], at_moved[0] = segment, 0.0, clear_cap, False
    stop = horizon  # the step at which the candidate before ended its rollout (N: none)
    for c in range(n_cand):
        q = 0
        if c > 0:
            while q < horizon and tan_phi[c, q] == tan_phi[c - 1, q]:
                q += 1
            if stop < q or q == horizon:  # it ends as the one before did
                score[c], collided[c], switched[c] = score[c - 1], collided[c - 1], switched[c - 1]
                end_pose[c, 0], end_pose[c, 1] = end_pose[c - 1, 0], end_pose[c - 1, 1]
                end_pose[c, 2] = end_pose[c - 1, 2]
                if keep:
                    poses[c] = poses[c - 1]
                continue
            if keep:
                poses[c, :q] = poses[c - 1, :q]
        x, y, th = at_x[q], at_y[q], at_th[q]
        seg = at_seg[q]
        sum_dl = at_dl[q]
        hit = False
        moved_on = at_moved[q]
        played = horizon
        d_min = at_dmin[q]
        stop = horizon
        for k in range(q, horizon):
            at_x[k], at_y[k], at_th[k] = x, y, th
            at_seg[k], at_dl[k], at_dmin[k], at_moved[k] = seg, sum_dl, d_min, moved_on
            x0, y0, th0 = x, y, th
            x, y, th = arc_core(x, y, th, s, s * tan_phi[c, k] / wheelbase)  # (2.15)–(2.16)
            if keep:
                poses[c, k, 0], poses[c, k, 1], poses[c, k, 2] = x, y, th
            for sub in range(1, substeps + 1):  # the footprint at points along the step
                xs, ys, ths = x, y, th
                if sub < substeps:
                    part = s * sub / substeps
                    xs, ys, ths = arc_core(x0, y0, th0, part, part * tan_phi[c, k] / wheelbase)
                hit, d_min = _footprint_check(
                    occ,
                    clear,
                    j4_field,
                    resolution,
                    ox,
                    oy,
                    cos_m,
                    sin_m,
                    body_points,
                    outline,
                    map_outline,
                    map_occ,
                    discs,
                    disc_clear,
                    disc_clear + clear_cap,
                    j4 > 0.0,
                    xs,
                    ys,
                    ths,
                    d_min,
                )
                if hit:
                    break
            if hit:
                played = k
                stop = k
                break
            new_seg = switch_segment_core(frames, circles, seg, x, y)  # §5.2
            if new_seg != seg:
                moved_on = True
                seg = new_seg
            _, dl = segment_frame_core(frames, seg, x, y)
            sum_dl += abs(dl)
            if seg == last and math.hypot(x - gx, y - gy) <= gr:
                moved_on = True  # reaches the goal: what lies beyond it does not matter
                stop = k
                if keep:
                    for j in range(k + 1, horizon):
                        poses[c, j, 0], poses[c, j, 1], poses[c, j, 2] = x, y, th
                break
        fatal = hit and played < hard_steps
        collided[c] = fatal
        switched[c] = moved_on
        end_pose[c, 0], end_pose[c, 1], end_pose[c, 2] = x, y, th
        if fatal:
            score[c] = -np.inf  # (5.11)
            continue
        if hit:  # beyond the hard horizon: the rollout ends at the collision
            sum_dl *= horizon / max(played, 1)
        gamma = wrap_core(th - theta_ref[seg])  # (5.7)
        f = 1.0 if abs(gamma) < alpha else (0.5 if abs(gamma) < beta else 0.0)  # (5.9)
        score[c] = j1 * f + j2 / max(sum_dl, dl_floor) + j3 * (1.0 if moved_on else 0.0)  # (5.8)
        if j4 > 0.0:
            score[c] += j4 * max(d_min, 0.0) / clear_cap
        if hit:
            score[c] -= tail_penalty * (1.0 - played / horizon)


@njit(cache=True)
def mark_obstacles(occ, resolution, ox, oy, cos_m, sin_m, xs, ys, radius):
    """Mark every cell within ``radius`` [m] of each world point (xs[i], ys[i]) occupied."""
    rows, cols = occ.shape
    reach = math.ceil(radius / resolution)
    r2 = (radius / resolution + 0.5) ** 2
    for i in range(xs.shape[0]):
        gx, gy = grid_coords(resolution, ox, oy, cos_m, sin_m, xs[i], ys[i])
        col0, row0 = math.floor(gx), math.floor(gy)
        for dr in range(-reach, reach + 1):
            row = row0 + dr
            if row < 0 or row >= rows:
                continue
            for dc in range(-reach, reach + 1):
                col = col0 + dc
                if 0 <= col < cols and dr * dr + dc * dc <= r2:
                    occ[row, col] = True


@njit(cache=True)
def brush_clearance(clear, base, resolution, ox, oy, cos_m, sin_m, xs, ys, radius, cap, restore):
    """Lower the clearance field ``clear`` [m] near each world point (xs[i], ys[i]): a cell at
    distance r from a point gets min(clear, max(r − radius, 0)), for r < radius + cap — the
    point as a disc of ``radius`` (the obstacle layer's, :func:`mark_obstacles`). With
    ``restore`` the same windows are copied back from ``base`` instead (undoing a brush with the
    same points); cells farther than ``cap`` beyond a disc keep their value either way.

    r is measured between the cell's centre and the point; a cell the disc touches reads 0."""
    rows, cols = clear.shape
    reach = math.ceil((radius + cap) / resolution)
    for i in range(xs.shape[0]):
        gx, gy = grid_coords(resolution, ox, oy, cos_m, sin_m, xs[i], ys[i])
        col0, row0 = math.floor(gx), math.floor(gy)
        for dr in range(-reach, reach + 1):
            row = row0 + dr
            if row < 0 or row >= rows:
                continue
            cy = (row + 0.5 - gy) * resolution
            for dc in range(-reach, reach + 1):
                col = col0 + dc
                if col < 0 or col >= cols:
                    continue
                if restore:
                    clear[row, col] = base[row, col]
                    continue
                cx = (col + 0.5 - gx) * resolution
                d = max(math.sqrt(cx * cx + cy * cy) - radius, 0.0)
                if d < clear[row, col]:
                    clear[row, col] = d


@njit(cache=True)
def feedback_sequence(
    start,
    curvature,
    speed,
    dt,
    wheelbase,
    frames,
    theta_ref,
    segment,
    circles,
    a,
    b,
    c,
    interval_steps,
    phi_min,
    phi_max,
    horizon,
    phi_out,
):
    """The feedback rule's trajectory (5.2)–(5.6) from ``start`` over ``horizon`` steps.

    Every ``interval_steps`` steps the curvature is updated by
    Δκ = Δs (−a κ − b (θ − θ_ref) − c Δl) (5.3)–(5.4), with Δs the path driven since the last
    update, and held (controls constant while driving s, §5.4); the steering angle
    φ = arctan(L κ) (5.6), saturated at full lock, goes to ``phi_out`` [horizon].
    """
    x, y, th = start[0], start[1], start[2]
    kappa = curvature
    seg = segment
    s = speed * dt
    phi = math.atan(wheelbase * kappa)
    for k in range(horizon):
        if k % interval_steps == 0:
            seg = switch_segment_core(frames, circles, seg, x, y)
            _, dl = segment_frame_core(frames, seg, x, y)
            err = wrap_core(th - theta_ref[seg])
            ds = s * interval_steps
            kappa = kappa + ds * (-a * kappa - b * err - c * dl)  # (5.3)–(5.4)
            phi = min(max(math.atan(wheelbase * kappa), phi_min), phi_max)  # (5.6)
            kappa = math.tan(phi) / wheelbase  # what the saturated wheels give
        phi_out[k] = phi
        x, y, th = arc_core(x, y, th, s, s * math.tan(phi) / wheelbase)


@njit(cache=True)
def lagged_tangents(phi_cmd, sent, phi0, substeps, delay_l, delay_r, step_l, step_r, tan_out):
    """tan φ per prediction step of every candidate, the wheels following the commands late and
    at a limited rate, as the controller model moves them (trax_gym.models.controller).

    phi_cmd [C, N] the commanded angle of each prediction step [rad], held over its
    ``substeps`` control periods; ``sent`` [M] the angles commanded over the last M control
    periods, oldest first (M ≥ both delays); φ0 the wheels' angle now [rad]; ``delay_l``,
    ``delay_r`` the steering delay of each side [control periods]; ``step_l``, ``step_r`` the
    largest change of φ in one control period per side [rad]. The command of period j acts in
    period j + delay; a movement on the left (the larger of |φ|, |target| on the left) takes the
    left delay and slew, one on the right the right ones; where neither moves them, the wheels
    hold (:func:`~trax_gym.models.controller.wheel_step`). tan_out [C, N] receives the mean
    over each step of the mean of tan φ at the start and end of each control period (the
    heading change of the step's arc).

    Candidates that begin with the same commands as the one before them (the tree, in its
    lexicographic order) share those steps: they are copied, and only the rest is computed.
    """
    n_cand, horizon = phi_cmd.shape
    m = sent.shape[0]
    phi_at = np.empty(horizon + 1)  # φ at the start of each step, for the candidate before
    for c in range(n_cand):
        q = 0
        if c > 0:
            # the steps before the first that differs see the same active commands
            while q < horizon and phi_cmd[c, q] == phi_cmd[c - 1, q]:
                q += 1
            for j in range(q):
                tan_out[c, j] = tan_out[c - 1, j]
        if q == 0:
            phi_at[0] = phi0
        if q == horizon:
            continue
        ph = phi_at[q]
        t_now = math.tan(ph)
        for k in range(q, horizon):
            phi_at[k] = ph
            acc = 0.0
            for s in range(substeps):
                j = k * substeps + s
                i_l, i_r = j - delay_l, j - delay_r
                target_l = sent[m + i_l] if i_l < 0 else phi_cmd[c, i_l // substeps]
                target_r = sent[m + i_r] if i_r < 0 else phi_cmd[c, i_r // substeps]
                ph = wheel_step(ph, target_l, target_r, step_l, step_r)
                t_next = math.tan(ph)
                acc += 0.5 * (t_now + t_next)
                t_now = t_next
            tan_out[c, k] = acc / substeps
        phi_at[horizon] = ph
