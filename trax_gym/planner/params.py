"""Parameters of the base-trajectory planner, with the values tuned here and why."""

from __future__ import annotations

import ast
import inspect
import itertools
import math
import textwrap
from dataclasses import dataclass, field
from pathlib import Path

import yaml

from trax_gym.config import check, check_finite, from_mapping, load_yaml, to_mapping


@dataclass(frozen=True)
class PlannerParams:
    """Everything the thesis leaves to the implementer (§5.3–§5.7), with the reason for each."""

    u1: float = 0.15
    """Speed signal, constant during the drive (§5.1) [-]: V ≈ 0.30 m/s, the thesis's pleasant
    indoor speed at which the steering model was identified (§4.3)."""
    horizon: int = 56
    """Prediction horizon N [prediction steps]: 11.2 s ≈ 3.4 m at 0.30 m/s — two quarter
    circles at the minimum turning radius, so that a chair in the corridor is swerved around
    from far enough away, and a corner is seen whole."""
    hard_horizon: int = 7
    """A collision predicted within this many steps (1.4 s ≈ 0.4 m) rules a candidate out
    (C = −∞, 5.11); one predicted later only ends its rollout and costs ``tail_penalty``: the
    far part of a long horizon warns early without forbidding everything in a cluttered
    corridor. 0 means the whole horizon, as in the thesis. With ``delay_aware`` it is never
    shorter than the replanning interval plus a stop (1.3 s with the trax profile). It was 28
    (5.6 s): at the planner's stops on Ladder30 (seeds 1, 3, 4, 5) 4 374–5 832 of the 6 561
    candidates were clear of collisions within 2 s — it called for help a metre before a box it
    could still pass. Alone (the blind prediction), 10 steps gave 75 successes of 120 against
    63 over 20 paired seeds (ChairsInCorridor, OfficeLoop, Ladder24, 30, 36, 42), but 5
    collisions against 3: shortened together with ``delay_aware`` and ``preferred_margin``."""
    tail_penalty: float = 3.0
    """Cost of a collision after the hard horizon, times the unplayed fraction of the horizon.
    Measured at 6 and 10 (20 paired seeds, the exact outline check, OfficeLoop's route before
    its start moved east): OfficeLoop 15 and 12 of 20 against 14, ChairsInCorridor 17 and 17
    against 18, Ladder30 13 all three, Ladder36 7, 6 against 7."""
    predict_periods: int = 2
    """Control periods per prediction step (0.2 s): the steering cannot follow faster changes
    anyway (delay and slew, §5.3), and a coarser step buys a longer horizon."""
    pieces: int = 4
    """Piecewise-constant u2 pieces per base trajectory (§5.3): 2.8 s each — far longer than the
    steering delay and slew, so that each piece is actually driven."""
    levels: tuple[float, ...] = (-0.55, -0.35, -0.18, -0.07, 0.0, 0.07, 0.18, 0.35, 0.6)
    """Steering angles φ [rad] of the pieces (u2 through the inverse steering model): full
    lock both ways, gentle and moderate turns, and straight; 9⁴ = 6561 base trajectories."""
    replan_steps: int = 4
    """Replan every 4 control periods, 0.4 s (≈ 0.12 m): well inside the horizon (§5.7)."""
    replan_distance: float = 0.0
    """Also replan once the chair has driven this far since the last plan [m]; 0 = by time
    only. (At the constant u1 of the thesis the two are the same up to the speed spread.)"""
    footprint_scale: float = 1.0
    """Scale of the checked footprint points about the footprint's centre (§5.5)."""
    footprint_margin: float = 0.0
    """A margin [m] the plain check keeps between the footprint and the map's walls on every side
    (0: none, the thesis's), not the laser's returns. Odometry drift moves the map against the
    chair (the map is checked in the odometry's frame: 1.7 cm at Ladder54's door after 9 m, at
    the contact of both of its collisions looked at), while an obstacle the laser sees stands
    where the laser sees it, relative to the chair; the prediction itself is right to
    millimetres. The outline grown by it is checked against the map's cells alone, the plain
    outline against the map and the laser layer. Measured at 0.01 m on every obstacle alike
    (20 paired seeds, the exact outline check): Ladder54, whose door is as wide as the chair, 7
    collisions in 20 against 17, but Ladder30 10/20 against 13, Ladder36 4 against 7,
    OfficeLoop 12 against 14 and ChairsInCorridor 17 against 18 (stops in the slalom between
    the unmapped boxes), DoorToCorridor and CorridorToDoor 20/20 both; the real routes (5
    seeds) 23/25 against 22/25, RealApartment's one collision either way. From the map's walls
    only, as now, at 0.01 m: Ladder54 7 collisions, Ladder30 12, Ladder36 4, OfficeLoop 12,
    ChairsInCorridor 18, DoorToCorridor and CorridorToDoor 20; the real routes RealRilo 3/5 and
    RealApartment's collision again. Off: it halves the infeasible level's collisions (1.7 cm of
    drift there is more than 1 cm) and costs OfficeLoop's doors and the narrow levels more than
    the spread of 20 seeds; the remedy for drift is the localised pose (``+loc``)."""
    side_points: int = 8
    """Checked points along each long side between the corners: 1 is the thesis's 7-point check
    (§5.5), which lets a door jamb slip between the corner and the middle of the side while the
    chair turns in the door; with 8 the points are 0.12 m apart, closer than the thinnest wall
    of the maps plus a cell."""
    point_spacing: float = 0.05
    """Check the footprint's whole outline, through points no more than this [m] apart (a map cell),
    instead of ``side_points`` (0: the side-points rule). The edges between the points are checked
    cell by cell (:func:`~trax_gym.planner.rollout.footprint_hits`), so the check is exact on the
    grid whatever the spacing; the points are where J4 reads the clearance. Checked at the points
    alone, a cell's corner poked in between two of them: at the contacts of three of the planner's
    four collisions on RealRilo, looked at, no point was on an occupied cell, and over random poses
    among specks the points missed 30 of 332 contacts (tests/test_planner.py). With the edges (20
    seeds on the thesis suite and ladder levels 0, 6, …, 54, 5 on the real routes, against the
    points on the same episodes): the thesis suite 151/160 both ways, the ladder 118/200 against
    117, the real routes 22/25 with one collision (RealApartment, a front corner, odometry 1 cm off)
    against 21/25 with 4 (RealRilo 3/5 and 2 stops, was 1/5 and 4 collisions). Before the edges, the
    outline's points alone against the side points: the side-points rule leaves 0.33 m between the
    front's three points, where a wall's end or a one-cell speck of a SLAM map slips in: every
    collision of the planner on RealHospital (5 of 5, the front edge 0.26 m off the centre line on a
    mapped speck) and of the shield on the buildings split (48 of 48) was of this kind. With it (and
    ``check_substeps`` 3, ``obstacle_radius`` 0.04; 3 seeds each, against the side points' runs):
    RealHospital 3/3 (was 0/5, 5 collisions), RealDepot 3/3, RealApartment 1/3 (1/5), RealRilo 3
    collisions (5 of 5: a diagonal wall the route runs beside, passed at no margin with 1–2 cm of
    odometry drift); the seven thesis scenarios other than OfficeLoop 3/3 each, OfficeLoop 2/3
    (4/4); Ladder24 3/3, Ladder30 1/3, Ladder36 2/3 (6/7, 3/7, 5/7 over 7 seeds). Where the discs
    covering the footprint are clear, the points are skipped; still, with ``check_substeps`` 3 a
    replanning costs 1.75–2.4 times the side points' (benchmarks/planner_speed.py: the default tree
    16.8 ms against 6.8 ms, with the rollout's shared prefixes)."""
    check_substeps: int = 3
    """Poses per prediction step at which the footprint is checked (1: at the step's end, as
    the thesis): at 0.3 m/s a step of 0.2 s moves a corner 6 cm, and a corner moving
    diagonally can cut a wall's corner between two checked poses (RealRilo: the front corner
    into a diagonal wall with every point checked at the step's end); with 3, 2 cm apart."""
    map_margin: float = 0.0
    """The map's walls are grown by this [m] for the check (the thesis: 0). The grid quantises
    it to whole cells: any margin up to 0.05 m grows the walls by one cell, which made 1.0 m
    doors impossible to enter from a corridor (0 of 8 CorridorToDoor runs, against 20 of 20
    without). The price: in a passage as narrow as the chair (ladder level 54) the planner
    tries, and its prediction, blind to steering delay and odometry error, scrapes a jamb in
    40 % of the runs. Growing the footprint instead (``footprint_scale`` 1.06) makes it stop
    there, and also in front of CorridorToDoor's door — the trade-off the thesis names (§5.5)."""
    obstacle_radius: float = 0.04
    """Laser returns mark the cells within this radius [m] in the local layer: neighbouring
    returns from one obstacle merge into a wall the checked points cannot slip through. Returns
    1° apart are 3.5 cm apart at 2 m, so 0.04 m merges them; 0.08 (the value with the side
    points, whose gaps it had to close) with the outline's points made the ladder's boxes
    impassable: Ladder24 1/3, Ladder30 2/3, Ladder36 0/3, stops (one looked at: 0.9 m before a
    box the 0.04 m layer lets it pass)."""
    scan_memory: int = 8
    """Obstacle returns of this many previous replanning scans stay in the layer (in the
    odometry frame, then dropped): 0 is the thesis's layer from the current scan only; more
    remembers a chair the chair is passing, which the forward-looking laser no longer sees."""
    wall_tolerance: float = 0.15
    """Returns closer than this [m] to a mapped wall are that wall, already in the map, and are
    not added to the layer (odometry drift of a few centimetres included)."""
    neighbour_tolerance: float = 0.15
    """A laser return enters the layer only if a neighbouring beam's range is within this
    [m]: lone returns are reflections (phantom obstacles, §1.4), not chairs."""
    j1: float = 1.0
    """Weight of the heading term f(γ) (5.8)."""
    j2: float = 5.0
    """Weight of the inverse summed distance to the path (5.8)."""
    j3: float = 1.0
    """Weight of the predicted segment switch S (5.8): progress along the path."""
    j4: float = 0.5
    """Weight of the clearance term J4 min(d_min, d_cap) / d_cap, not the thesis's (0 there):
    d_min [m] is the smallest clearance of any checked footprint point over the rollout, to the
    laser layer's obstacles (``j4_walls`` off) or to them and the map. Without it every clear
    candidate is as good as another however close it passes, and the criterion picks the one
    that hugs the line: on ChairsInCorridor the chair passed a chair about 1 cm from the cells
    the laser had seen of it, then saw its far corner late and stopped with nothing clear.
    0.5 without the walls against 0 (20 paired seeds, the trax profile): the thesis suite
    160/160 on odometry and localised, against 156 and 158 (ChairsInCorridor 20 and 20 against
    16 and 19); the ladder's levels 0, 6, …, 54 128/200 against 125 on odometry (a collision
    on the feasible Ladder36, the odometry 9 mm off at a wall, beside Ladder54's 8 as before),
    142 against 135 localised; the real routes (5 seeds) 17 against 16 on odometry, 25/25
    localised either way; the buildings test split (3 seeds) 116 against 114 of 135 feasible
    runs on odometry (3 collisions either way), 130 against 128 localised (none). With the
    walls counted, 0.5: ChairsInCorridor 20 and 20, but
    DoorToCorridor 19 and 17 (the minimum over the rollout scores down every candidate that
    enters a door, against one that turns away: the chair passed the door and stopped in the
    room); before OfficeLoop's start moved it cost OfficeLoop 7/20 against 14, and 1.0 with
    d_cap 0.2 (3–4 seeds) Ladder24 2/3, Ladder36 0/3, OfficeLoop 0/4."""
    j4_walls: bool = False
    """Whether J4's d_min counts the map's walls. Off: only the laser's returns that the map
    does not explain (the obstacles the layer adds, within ``wall_tolerance`` of no wall), so
    that a door, which every route through it must pass within centimetres, costs nothing, and
    a chair beside the path does (the measurements under ``j4``)."""
    clearance_cap: float = 0.2
    """d_cap [m]: clearance beyond this scores no more (a chair 1.0 m wide in a 1.4 m corridor
    has 0.2 m a side when centred)."""
    alpha: float = 0.2
    """|γ| below which f = 1 (5.9) [rad]."""
    beta: float = 0.6
    """|γ| below which f = 0.5 (5.9) [rad]."""
    dl_floor: float = 5.6
    """Guard of J2 / Σ|Δl| against zero [m summed over the horizon]: a mean |Δl| of 0.1 m over
    56 steps. A floor near 0 lets J2 / Σ|Δl| dwarf every other term for candidates on the line,
    so the chair would keep to the line until an obstacle is too close to swerve around."""
    feedback: tuple[float, float, float] = (1.6, 1.5, 0.5)
    """Gains (a [1/m], b [1/m²], c [1/m³]) of the feedback rule (5.2); a, b, c > 0 and
    ab − c = 1.9 > 0, so the rule is uniformly asymptotically stable (Kanayama & Hartman)."""
    feedback_steps: int = 3
    """Controls of the feedback trajectory change every 3 prediction steps (0.6 s, the path
    length s of §5.4)."""
    finish_fraction: float = 0.5
    """The planner stops when its estimate is within this fraction of the goal circle's radius,
    so that a few centimetres of odometry error do not leave it just outside."""
    wait_time: float = 0.0
    """Recovery when no candidate is clear [s]: the chair stops and waits this long, replanning
    every ``replan_steps`` control periods on fresh scans (the remembered returns age out of
    the layer, a moved obstacle is seen gone, the prediction starts from standstill), before it
    calls for help (status STOPPED); 0 is the thesis's stop at once (§5.7). Backing out is not
    part of the recovery: the profiles' speed model is the thesis's forward one (§4.2, u1 ≥ 0)
    and the laser sees only forward, so a reverse manoeuvre would be driven blind on a model
    nobody identified."""
    resume_margin: float = 0.05
    """While waiting (``wait_time``) a candidate counts as clear only with the checked footprint
    grown by this [m] on every side: the chair stopped because everything it could do came too
    close, and a plan that clears only by the prediction's last centimetres from there (the
    wheels now straight, the speed from standstill) is one the odometry error and the steering
    lag turn into a collision. Measured without it (0.0): DoorToCorridor 3 collisions in 3
    seeds with a 5 s wait. With it and a 5 s wait (3 seeds, the outline's check): DoorToCorridor
    and CorridorToDoor 3/3, RealApartment 2/3, Ladder36 1/3, Ladder30 1/3 with a collision after
    a wait — which is why ``wait_time`` stays 0."""
    preferred_margin: float = 0.02
    """A margin [m] on every side of the footprint that the planner keeps where it costs little
    (0: none, the thesis's check alone). Each replanning then checks the tree twice, with the
    footprint as it is and grown by this; the grown check's best is taken where it scores within
    ``margin_tolerance`` of the plain check's best, the plain one's elsewhere (a door as wide as
    the margin allows is still passed on the plain check). 0 turns it off. Over 20 paired seeds
    with ``delay_aware`` and ``hard_horizon`` 7 (issue 17), 0.02 m
    with a tolerance of 0.5: DoorToCorridor 20/20 (11/20 and 9 collisions without it),
    Ladder30 13/20, Ladder36 6/20, ChairsInCorridor 17/20, OfficeLoop 15/20 and no collision
    on any of them, where the shipped parameters finish 8, 4, 17 and 15 with 3 collisions —
    but Ladder54 (a door as wide as the chair, infeasible) 16 collisions in 20 (9 shipped). Taken
    whenever the grown check has any clear candidate (no tolerance): Ladder30 16/20, OfficeLoop
    9/20 (it drove past the door it had to turn into, where only the plain footprint turns); a
    tolerance of 0.2: DoorToCorridor 12 collisions."""
    margin_tolerance: float = 0.5
    """How much less [criterion units] the best candidate with ``preferred_margin`` may score
    than the best without it and still be taken."""
    min_measured_speed: float = 0.05
    """Below this mean measured speed [m/s] the planner predicts with the intended speed."""
    delay_aware: bool = True
    """Predict with the controller's lags from the profile it is given (an identified profile
    improves it): the wheels start from the planner's own model of their angle, follow the
    commands still in the steering delay, then the candidate's, late by each side's delay and at
    each side's slew rate; and the hard horizon is never shorter than the replanning interval
    plus a stop with the slowest braking lag (the time the coast V·τ_b takes at speed V: 1.3 s
    with the trax profile; it was 3 τ_b, 3.1 s).

    On, with ``hard_horizon`` 7 and ``preferred_margin`` 0.02 (issue 17; the three together
    against the parameters before, on the same episodes: the thesis suite 151/160 against
    152 with no collision against 2; ladder levels 0, 6, …, 54 137/200 against 130, Ladder30
    13/20 against 8, Ladder36 6 against 4, collisions only on the infeasible Ladder54, 16
    against 9 (and Ladder30's one gone); the real routes 21/25 against 17, collisions 4 against
    5, all on RealRilo; every 5th building of the test split, 2 seeds, 16/20 against 13, none
    either way). Alone, over 20 paired seeds with ``hard_horizon`` 7 (after the shared-prefix
    rollout made trying it cheap): on ChairsInCorridor, OfficeLoop and Ladder24–42 it finished
    74 of 120 with no collision, where the defaults finish 63 with 3 (OfficeLoop's two: the
    front corner on the door's wall, the wheels turning later than the blind prediction has
    them) — but over the whole thesis suite and ladder it collided on DoorToCorridor 9 times
    in 20 (the chair's side on the inner jamb, turning out of the door: the exact prediction
    passes it at 2–3 cm) and on Ladder54, whose door is as wide as the chair, 16 in 20 (9 with
    the defaults). The footprint grown 3 % (``footprint_scale``) cures DoorToCorridor (20/20)
    and gives back the ladder's and OfficeLoop's gains (Ladder30 8/20, OfficeLoop 13/20); what
    is missing is a margin that the planner keeps at a jamb and spends in a slalom.

    Before (seeds 0–4, hard horizon 28, the 3 τ_b stop; the thesis's rollout had been kept,
    the wheels at the commanded angle at once, §5.3), on it did worse. Measured on the thesis suite
    and ladder levels 24, 30, 36, 42 (base-trajectory, trax profile, seeds 0–4). Off: every
    thesis scenario 5/5 but OfficeLoop 0/5 (stops); Ladder24 5/5, Ladder30 1/5, Ladder36 and 42
    0/5. On, the wheels' angle from the measured curvature (a first version): DoorToCorridor
    1/5, 4 collisions; from the planner's own model of them (as here): 3 collisions in the 3
    seeds run. The exact prediction takes the door's inner jamb at 3 cm, where the blind
    prediction's late turns kept a margin. On with the footprint grown 3 %: DoorToCorridor 4/5
    (a collision), Ladder24 4/5 (a stop), all else equal, times to goal up to 3 % shorter. On,
    grown 5 %: ObstacleBeforeCheckpoint 4/5 and ChairsInCorridor 3/5 (stops). The footprint
    grown 3 % alone: no change on the six thesis scenarios run (29 episodes). The prediction is
    right to millimetres over a replanning interval; what is missing is a clearance term of the
    criterion to use it with. Cost: a replanning of 2,000 × 56 takes 1.10 times the thesis
    rollout's (benchmarks/planner_speed.py, timed in turn on a busy machine)."""
    extra: dict = field(default_factory=dict)
    """Free-form notes kept with the parameters (e.g. where they were tuned)."""

    def __post_init__(self) -> None:
        check_finite("u1", self.u1, positive=True)
        check_finite("preferred_margin", self.preferred_margin, nonneg=True)
        check_finite("footprint_margin", self.footprint_margin, nonneg=True)
        check(
            self.footprint_margin == 0 or self.point_spacing > 0,
            "footprint_margin",
            self.footprint_margin,
            "needs the outline check (point_spacing > 0)",
        )
        check_finite("margin_tolerance", self.margin_tolerance, nonneg=True)
        for name in (
            "horizon",
            "pieces",
            "replan_steps",
            "feedback_steps",
            "side_points",
            "predict_periods",
            "check_substeps",
        ):
            v = getattr(self, name)
            check(isinstance(v, int) and v >= 1, name, v, "must be an integer >= 1")
        check(
            isinstance(self.scan_memory, int) and self.scan_memory >= 0,
            "scan_memory",
            self.scan_memory,
            "must be an integer >= 0",
        )
        check(self.horizon % self.pieces == 0, "pieces", self.pieces, "must divide horizon")
        check(
            self.replan_steps < self.horizon * self.predict_periods,
            "replan_steps",
            self.replan_steps,
            "must be well inside the horizon",
        )
        check(len(self.levels) >= 1, "levels", self.levels, "needs at least one angle")
        for i, phi in enumerate(self.levels):
            check_finite(f"levels[{i}]", phi)
        check_finite("footprint_scale", self.footprint_scale, positive=True)
        check_finite("obstacle_radius", self.obstacle_radius, nonneg=True)
        check_finite("map_margin", self.map_margin, nonneg=True)
        check_finite("replan_distance", self.replan_distance, nonneg=True)
        check_finite("wall_tolerance", self.wall_tolerance, nonneg=True)
        check_finite("neighbour_tolerance", self.neighbour_tolerance, positive=True)
        check(
            isinstance(self.hard_horizon, int) and 0 <= self.hard_horizon <= self.horizon,
            "hard_horizon",
            self.hard_horizon,
            "must be an integer in [0, horizon]",
        )
        check_finite("clearance_cap", self.clearance_cap, positive=True)
        check_finite("wait_time", self.wait_time, nonneg=True)
        check_finite("point_spacing", self.point_spacing, nonneg=True)
        check_finite("resume_margin", self.resume_margin, nonneg=True)
        for name in ("j1", "j2", "j3", "j4", "dl_floor", "min_measured_speed", "tail_penalty"):
            check_finite(name, getattr(self, name), nonneg=True)
        check(
            0 < self.alpha < self.beta <= math.pi,
            "beta",
            self.beta,
            "must satisfy 0 < alpha < beta <= π",
        )
        check(self.dl_floor > 0, "dl_floor", self.dl_floor, "must be > 0")
        check(
            0 < self.finish_fraction <= 1,
            "finish_fraction",
            self.finish_fraction,
            "must be in (0, 1]",
        )
        a, b, c = self.feedback
        check(a > 0 and b > 0 and c > 0, "feedback", list(self.feedback), "gains must be > 0")

    @property
    def n_base_trajectories(self) -> int:
        """Size of the tree: levels ** pieces."""
        return len(self.levels) ** self.pieces

    @classmethod
    def from_yaml(cls, path: str | Path) -> PlannerParams:
        """Load a parameter file (unknown keys rejected)."""
        return from_mapping(cls, load_yaml(path), source=path)

    def to_yaml(self, path: str | Path, *, header: str = "") -> None:
        """Write the parameters with each field's reason (its docstring) as a comment."""
        reasons = field_reasons()
        lines = [f"# {line}" for line in header.splitlines()]
        for key, value in self.to_mapping().items():
            for line in textwrap.wrap(reasons.get(key, ""), 96):
                lines.append(f"# {line}")
            lines.append(
                yaml.safe_dump({key: value}, default_flow_style=True, width=200)
                .strip()
                .removeprefix("{")
                .removesuffix("}")
            )
        Path(path).write_text("\n".join(lines) + "\n", encoding="utf-8")

    def to_mapping(self) -> dict:
        return to_mapping(self)


THESIS_SIZED = PlannerParams(
    scan_memory=0,
    pieces=2,
    levels=(-0.55, -0.25, 0.0, 0.25, 0.6),
    side_points=1,
    map_margin=0.0,
    predict_periods=1,
    replan_steps=5,
    hard_horizon=0,
    delay_aware=False,
    j4=0.0,
    footprint_margin=0.0,
    point_spacing=0.0,
    check_substeps=1,
    obstacle_radius=0.08,
)
"""The thesis as written: a small tree like Fig. 5.2 (5 angles in 2 pieces = 25 base
trajectories) and the 7-point check against the plain map, the wheels predicted at the commanded
angle at once."""


def field_reasons() -> dict[str, str]:
    """Each PlannerParams field's docstring, read from the source: the reason for its value."""
    tree = ast.parse(inspect.getsource(PlannerParams))
    body = tree.body[0].body  # type: ignore[attr-defined]
    out = {}
    for node, nxt in itertools.pairwise(body):
        if (
            isinstance(node, ast.AnnAssign)
            and isinstance(node.target, ast.Name)
            and isinstance(nxt, ast.Expr)
            and isinstance(nxt.value, ast.Constant)
        ):
            out[node.target.id] = " ".join(str(nxt.value.value).split())
    return out
