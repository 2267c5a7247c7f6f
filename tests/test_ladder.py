"""The narrow-passage ladder: determinism, ordering, validity, and the feasibility verdict checked
against an independent, finer brute-force search and a tricycle-model replay."""

import math

import numpy as np
import pytest

from trax_gym.config import ConfigError
from trax_gym.models.kinematics import tricycle_step, wrap_angle
from trax_gym.scenarios import footprint_points
from trax_gym.scenarios.ladder import (
    PassageSpec,
    build_passage,
    feasibility,
    find_manoeuvre,
    ladder,
    ladder_specs,
    ladder_table,
)
from trax_gym.vehicle import load_profile

N = 60


@pytest.fixture(scope="module")
def profile():
    return load_profile("trax")


@pytest.fixture(scope="module")
def scenarios(profile):
    return ladder(N, seed=0, profile=profile)


# -- the ladder -----------------------------------------------------------------------------------


def test_ladder_has_at_least_50_levels_and_a_row_each(scenarios):
    assert len(scenarios) == N >= 50
    assert len(ladder_specs()) >= 50  # the default ladder
    assert [s.name for s in scenarios[:3]] == ["Ladder00", "Ladder01", "Ladder02"]
    table = ladder_table(scenarios)
    lines = table.splitlines()
    assert lines[0].startswith("| level |") and set(lines[1]) <= set("|-:")
    rows = lines[2:]
    assert len(rows) == N
    for i, (row, sc) in enumerate(zip(rows, scenarios)):
        cells = [c.strip() for c in row.strip("|").split("|")]
        assert cells[0] == str(i) and cells[1] == sc.name
        assert float(cells[2]) == pytest.approx(sc.params["corridor_width"], abs=0.005)
        assert cells[6] == ("yes" if sc.params["feasible"] else "no")
        assert cells[7] == sc.params["reason"]


def test_same_seed_same_ladder_different_seed_different(scenarios, profile):
    assert ladder_specs(N, 0) == ladder_specs(N, 0)
    again = ladder(N, seed=0, profile=profile)
    for a, b in zip(scenarios, again):
        assert a.params == b.params
        assert np.array_equal(a.grid.occupied, b.grid.occupied)
        assert a.start == b.start and a.path == b.path
    other = ladder_specs(N, 1)
    mine = ladder_specs(N, 0)
    assert all(a != b for a, b in zip(mine, other))
    assert len({s.seed for s in mine} | {s.seed for s in other}) == 2 * N
    # the jitter moves walls by whole cells on some levels
    levels = range(5, N, 6)
    changed = [
        not np.array_equal(
            build_passage(other[i], profile).grid.occupied, scenarios[i].grid.occupied
        )
        for i in levels
    ]
    assert any(changed)


def test_difficulty_grows_along_the_ladder(scenarios):
    p = [s.params for s in scenarios]
    difficulty = np.array([q["difficulty"] for q in p])
    assert difficulty[0] == 0.0 and difficulty[-1] == 1.0
    assert np.all(np.diff(difficulty) > 0)
    assert np.all(np.diff([q["corridor_width"] for q in p]) < 0)
    assert np.all(np.diff([q["door_width"] for q in p]) < 0)
    assert np.all(np.diff([q["turn_angle"] for q in p]) >= 0)
    assert np.all(np.diff([q["obstacle_count"] for q in p]) >= 0)
    assert p[0]["turn_angle"] == 0.0 and p[0]["obstacle_count"] == 0
    assert p[-1]["turn_angle"] == pytest.approx(math.pi / 2, abs=0.02)
    assert p[-1]["obstacle_count"] == 3
    assert 2.45 < p[0]["corridor_width"] <= 2.51 and 0.99 <= p[-1]["corridor_width"] < 1.05


def test_easy_end_feasible_hard_end_infeasible(scenarios):
    feasible = [s.params["feasible"] for s in scenarios]
    assert feasible[0] and not feasible[-1]
    assert all(feasible[: N // 2]), "the first half of the ladder should be feasible"
    assert not any(feasible[-3:])
    assert "door 0.60 m narrower than footprint 0.65 m" in scenarios[-1].params["reason"]
    # once infeasible, harder levels stay infeasible (widths shrink, turns grow)
    first_no = feasible.index(False)
    assert not any(feasible[first_no:])
    for s in scenarios:
        assert s.params["reason"].startswith("ok") == s.params["feasible"]


def test_every_scenario_validates_and_carries_its_spec(scenarios):
    keys = {
        "corridor_width",
        "door_width",
        "turn_angle",
        "obstacle_count",
        "seed",
        "difficulty",
        "feasible",
        "reason",
    }
    for s in scenarios:
        s.validate()
        assert keys <= s.params.keys()
        cps = s.path.checkpoints
        assert len(cps) == 5
        assert (cps[0].x, cps[0].y) == s.start[:2] and s.start[2] == 0.0
        assert [c.radius for c in cps] == [0.4, 0.3, 0.3, 0.4, 0.4]
        assert s.time_limit >= s.path.length / 0.15
        n = s.params["obstacle_count"]
        if n == 0:
            assert s.random_obstacles is None
        else:
            assert s.random_obstacles is not None and s.random_obstacles.count == (n, n)


def test_obstacles_stay_out_of_the_door_and_the_corner(scenarios):
    rng = np.random.default_rng(3)
    placed = 0
    for s in scenarios[::4]:
        cps = s.path.checkpoints
        door_x = 0.5 * (cps[1].x + cps[2].x)
        turn = np.array([cps[3].x, cps[3].y])
        for ob in s.draw_obstacles(rng):
            placed += 1
            assert abs(ob.x - door_x) > 0.6 or abs(ob.y - cps[1].y) > 0.5 * s.params["door_width"]
            assert math.hypot(ob.x - turn[0], ob.y - turn[1]) > 0.5 * s.params["corridor_width"]
    assert placed > 5


# -- specs and the verdict ----------------------------------------------------------------------


@pytest.mark.parametrize(
    "kwargs",
    [
        {"corridor_width": -1.0},
        {"door_width": 0.0},
        {"door_width": 1.6},  # wider than the corridor
        {"turn_angle": 2.0},
        {"obstacle_count": -1},
        {"obstacle_count": 1.5},
        {"seed": -3},
        {"difficulty": 1.5},
    ],
)
def test_spec_rejects_bad_values(kwargs):
    base = {
        "corridor_width": 1.5,
        "door_width": 0.9,
        "turn_angle": 0.5,
        "obstacle_count": 1,
        "seed": 0,
    }
    with pytest.raises(ConfigError):
        PassageSpec(**{**base, **kwargs})


def test_door_narrower_than_the_footprint_is_infeasible(profile):
    ok, reason = feasibility(PassageSpec(2.0, 0.62, 0.0, 0, 0), profile)
    assert not ok
    assert "door 0.62 m" in reason and "narrower" in reason
    ok, reason = feasibility(PassageSpec(2.0, 0.68, 0.0, 0, 0), profile)
    assert not ok and reason.startswith("door")  # within one cell of the 0.65 m footprint
    sc = build_passage(PassageSpec(2.0, 0.62, 0.0, 0, 0), profile)  # still a valid scenario
    assert sc.params["feasible"] is False and "door" in sc.params["reason"]


def test_wide_straight_passage_is_feasible(profile):
    ok, reason = feasibility(PassageSpec(2.5, 1.2, 0.0, 0, 0), profile)
    assert ok and reason.startswith("ok: straight")
    m = find_manoeuvre(PassageSpec(2.5, 1.2, 0.0, 0, 0), profile)
    assert m is not None and m.clearance > 0.2  # (1.2 − 0.65) / 2 less the cell quantisation


@pytest.mark.parametrize("turn", [math.pi / 2, -math.pi / 2])
def test_feasibility_is_monotone_in_corridor_width(profile, turn):
    widths = [1.0, 1.05, 1.1, 1.15, 1.2, 1.3, 1.5]
    verdicts = [feasibility(PassageSpec(w, 0.8, turn, 0, 0), profile)[0] for w in widths]
    assert not verdicts[0] and verdicts[-1]
    first = verdicts.index(True)
    assert all(verdicts[first:]), list(zip(widths, verdicts))


# -- an independent check -----------------------------------------------------------------------


def _blocked(grid, poses, body):
    """Whether each pose [..., 3] puts any body point [k, 2] (body frame) on an occupied cell."""
    c, s = np.cos(poses[..., 2])[..., None], np.sin(poses[..., 2])[..., None]
    x = poses[..., 0, None] + c * body[:, 0] - s * body[:, 1]
    y = poses[..., 1, None] + s * body[:, 0] + c * body[:, 1]
    return grid.is_occupied(np.stack((x, y), -1)).any(axis=-1)


def brute_force(spec, profile):
    """Whether any straight–arc–straight drive from the start's line to the goal clears the map.

    Finer than the module's search and parametrised differently: entry offset every 1 cm, radius
    every 2.5 % of R_min up to 3 R_min, arc start every 1 cm; the final check samples 1 cm of travel
    with outline points every 2 cm (GridMap.is_occupied), and drives on straight to the goal.
    """
    sc = build_passage(spec, profile)
    grid, cps = sc.grid, sc.path.checkpoints
    x0, yc = sc.start[0], sc.start[1]
    xt, goal = cps[3].x, cps[4]
    th = spec.turn_angle
    sig, ath = math.copysign(1.0, th), abs(th)
    u, n = np.array([math.cos(th), math.sin(th)]), np.array([-math.sin(th), math.cos(th)])
    a_goal = (goal.x - xt) * u[0] + (goal.y - yc) * u[1]
    g = profile.geometry
    fine = footprint_points(profile, (0.0, 0.0, 0.0), spacing=0.02)
    key = np.vstack((g.corners, [[0.0, -g.width / 2], [0.0, g.width / 2]]))
    slack = 0.5 * (spec.corridor_width - g.width)
    es = np.arange(-slack, slack + 1e-9, 0.01)
    phi = profile.steering.phi_left_max if th > 0 else -profile.steering.phi_right_max
    r_min = g.wheelbase / math.tan(phi)
    rs = r_min * np.arange(1.0, 3.0 + 1e-9, 0.025)
    # entry lines: the first x at which driving straight at offset e hits a wall (driving
    # straight on, the footprint sweeps what its start pose covers and its front edge sweeps)
    xs = np.arange(x0, xt + spec.corridor_width, 0.01)
    lines = np.stack(np.broadcast_arrays(xs, yc + es[:, None], 0.0), -1)
    front = fine[np.isclose(fine[:, 0], g.front)]
    hit = _blocked(grid, lines, front) | _blocked(grid, lines[:, :1], fine)
    x_hit = np.where(hit.any(1), xs[np.argmax(hit, 1)], np.inf)
    cand = []
    for e, xh in zip(es, x_hit):
        for r in rs:
            lift = e + sig * r * (1 - math.cos(ath))
            # arc starts whose exit line lies within the exit corridor's slack
            mid = xt - r * math.sin(ath) + math.cos(th) * lift / math.sin(th)
            half = slack / abs(math.sin(th))
            xa = np.arange(mid - half, mid + half + 1e-9, 0.01)
            xa = xa[(xa >= x0) & (xa < xh - 0.01)]
            cand.append(np.column_stack((xa, np.full_like(xa, e), np.full_like(xa, r))))
    cand = np.concatenate(cand)

    def arcs(c, k):
        psi = np.linspace(0.0, ath, k)[None, :]
        x = c[:, 0, None] + c[:, 2, None] * np.sin(psi)
        y = yc + c[:, 1, None] + sig * c[:, 2, None] * (1 - np.cos(psi))
        return np.stack(np.broadcast_arrays(x, y, sig * psi), -1)

    def exits(c, k):
        end = arcs(c, 2)[:, -1]
        a_end = (end[:, 0] - xt) * u[0] + (end[:, 1] - yc) * u[1]
        t = np.linspace(0.0, 1.0, k)[None, :]
        a = a_end[:, None] + t * np.maximum(a_goal - a_end, 0.0)[:, None]
        f = (end[:, 0] - xt) * n[0] + (end[:, 1] - yc) * n[1]
        p = np.array([xt, yc]) + a[..., None] * u + f[:, None, None] * n
        return np.concatenate((p, np.full((*a.shape, 1), th)), -1)

    def clear(c, k, body, out=True):
        hit = _blocked(grid, arcs(c, k), body).any(1)
        return ~(hit | _blocked(grid, exits(c, k), body).any(1)) if out else ~hit

    # prune with coarse samples (a hit is a hit), then check the survivors finely, a few at a time
    for k, out in ((5, False), (17, True)):
        step = max(16, 2_000_000 // (k * len(key)))
        keep = [clear(cand[lo : lo + step], k, key, out) for lo in range(0, len(cand), step)]
        cand = cand[np.concatenate(keep)]
        if len(cand) == 0:
            return False
    rng = np.random.default_rng(0)
    cand = cand[rng.permutation(len(cand))]
    for lo in range(0, len(cand), 64):
        c = cand[lo : lo + 64]
        for row in c[clear(c, 91, fine)]:
            k = math.ceil(row[2] * ath / 0.01) + 1
            poses = np.concatenate((arcs(row[None], k)[0], exits(row[None], 400)[0]))
            if not _blocked(grid, poses, fine).any():
                return True
    return False


def replay(m, spec, profile):
    """Drive the manoeuvre with the tricycle model in 1 cm steps, then straight on to the goal;
    return the poses [k, 3]."""
    sc = build_passage(spec, profile)
    goal = sc.path.checkpoints[-1]
    L = profile.geometry.wheelbase
    pose = np.array(m.start, dtype=float)
    poses = [pose]
    legs = [
        (m.straight_in, 0.0),
        (m.radius * abs(m.turn_angle), m.steering_angle),
        (m.straight_out, 0.0),
    ]
    for length, phi in legs:
        steps = math.ceil(length / 0.01)
        for _ in range(steps):
            pose = tricycle_step(pose, length / steps, phi, L, 1.0)
            poses.append(pose)
    while math.hypot(pose[0] - goal.x, pose[1] - goal.y) > goal.radius and len(poses) < 5000:
        pose = tricycle_step(pose, 0.01, 0.0, L, 1.0)
        poses.append(pose)
    return np.array(poses), sc


@pytest.mark.parametrize(
    ("width", "turn"),
    [
        (1.2, math.pi / 2),  # the brief's case: a 90° left turn in a 1.2 m corridor
        (1.1, math.pi / 2),  # borderline: fits with millimetres to spare (R_min 1.10 m)
        (1.1, -math.pi / 2),  # borderline: does not fit turning right (R_min 1.23 m)
        (1.0, math.pi / 2),
        (1.0, -math.pi / 2),
        (1.0, math.pi / 3),
    ],
)
def test_verdict_agrees_with_brute_force_and_the_tricycle_model(profile, width, turn):
    spec = PassageSpec(width, 0.8, turn, 0, 0)
    ok, reason = feasibility(spec, profile)
    assert ok == brute_force(spec, profile), reason
    m = find_manoeuvre(spec, profile)
    assert (m is not None) == ok
    if m is None:
        assert "no single-arc" in reason and f"{width:.2f} m corridor" in reason
        return
    assert reason == f"ok: arc R={m.radius:.2f} m clears by {m.clearance:.2f} m"
    phi_max = profile.steering.phi_left_max if turn > 0 else -profile.steering.phi_right_max
    assert m.radius >= profile.geometry.wheelbase / math.tan(phi_max) - 1e-9
    assert abs(m.steering_angle) <= phi_max + 1e-9
    poses, sc = replay(m, spec, profile)
    assert abs(wrap_angle(poses[-1, 2] - spec.turn_angle)) < 1e-9
    assert sc.path.reached_goal(poses[-1, :2], sc.path.n_segments - 1)
    fine = footprint_points(profile, (0.0, 0.0, 0.0), spacing=0.02)
    assert not _blocked(sc.grid, poses, fine).any()
    # the module's own sampling of the manoeuvre matches the tricycle model's
    mine = m.poses(0.01)
    assert np.allclose(
        mine[-1], poses[np.argmin(np.hypot(*(poses[:, :2] - mine[-1, :2]).T))], atol=0.006
    )
