"""Build the shipped suite: the maps in maps/ and the scenario files in envs/.

    python maps/build_suite.py

Every map is drawn with rectangles (trax_gym.scenarios.layout.Layout) at 0.05 m per cell, walls at
least 0.1 m thick; the numbers below are the geometry, in metres, map frame origin at the lower
left. Run it again after changing a number; it rewrites the files, each scenario with its
feasibility verdict and difficulty metrics under ``assessment`` (trax_gym.scenarios.route_check).
Dimensions fit the chair (footprint 1.10 m x 0.65 m, minimum turning radius about 1.1 m left and
1.2 m right): doors 0.8–1.0 m, corridors 1.2–2.5 m. Every goal leaves room for the chair's front
(0.85 m ahead of the rear axle) before the wall behind it.
"""

from __future__ import annotations

import math
from pathlib import Path

import yaml

from trax_gym.maps import save_map
from trax_gym.scenarios import load_scenario
from trax_gym.scenarios.layout import Layout
from trax_gym.scenarios.route_check import route_assessment

ROOT = Path(__file__).resolve().parent.parent


def straight_corridor() -> Layout:
    """A 14 m x 1.6 m corridor, closed at both ends."""
    return Layout(14.2, 1.8).carve(0.1, 0.1, 14.1, 1.7)


def l_turn() -> Layout:
    """A 2.0 m corridor 10 m east, then 8 m north."""
    return Layout(10.2, 8.2).carve(0.1, 0.1, 10.1, 2.1).carve(8.1, 0.1, 10.1, 8.1)


def corridor_door() -> Layout:
    """A 1.8 m corridor running east with a 1.0 m door in its north wall into a 5 m x 5 m room
    (§5.9: a tight corridor and a sharp turn through a door)."""
    lay = Layout(14.2, 7.2)
    lay.carve(0.1, 0.1, 14.1, 1.9)  # corridor, y 0.1-1.9
    lay.carve(5.1, 2.0, 11.1, 7.1)  # room, above a 0.1 m wall
    lay.carve(7.5, 1.85, 8.5, 2.05)  # door opening, x 7.5-8.5
    return lay


def double_sharp_right() -> Layout:
    """Fig. 5.5b: a long corridor east, a sharp right into a short corridor south, a second sharp
    right into a large room west of it."""
    lay = Layout(10.2, 9.2)
    lay.carve(0.1, 7.2, 10.1, 9.1)  # long corridor, 1.9 m wide, y 7.2-9.1
    lay.carve(8.2, 4.6, 10.1, 9.1)  # short corridor south, 1.9 m wide, x 8.2-10.1
    lay.carve(0.1, 0.1, 10.1, 4.6)  # large room, 10 m x 4.5 m, west and south of it
    lay.wall(0.1, 4.5, 8.2, 4.6)  # the room's north wall under the long corridor
    lay.wall(0.1, 4.6, 8.2, 7.2)
    return lay


def open_corner() -> Layout:
    """A 2.5 m corridor with a right-angle corner (Fig. 5.1's obstacle before a checkpoint)."""
    return Layout(12.2, 10.2).carve(0.1, 0.1, 12.1, 2.6).carve(9.6, 0.1, 12.1, 10.1)


def wide_corridor() -> Layout:
    """A 16 m x 2.5 m corridor for unmapped chairs."""
    return Layout(16.2, 2.7).carve(0.1, 0.1, 16.1, 2.6)


def office_loop() -> Layout:
    """A 2.0 m corridor along three 3.6 m x 4.1 m rooms; a loop runs corridor → room A → room B
    → room C → corridor through four 1.0 m doors. Room A's door from the corridor sits in the
    west half of its south wall, so that the turn from it to the door to room B (in the east
    wall) is a right turn of the chair's radius; with both doors at the east side (this map
    before issue 17) the only forward drive was a 270° loop inside the room."""
    lay = Layout(13.2, 6.4)
    lay.carve(0.1, 0.1, 13.1, 2.1)  # corridor, y 0.1-2.1
    for x0 in (1.0, 5.0, 9.0):  # rooms x0..x0+3.6, y 2.2..6.3 (wall 2.1-2.2 below)
        lay.carve(x0, 2.2, x0 + 3.6, 6.3)
    lay.carve(2.2, 2.05, 3.2, 2.25)  # door corridor → A
    lay.carve(4.55, 3.8, 5.05, 4.8)  # door A → B (through the 0.4 m wall)
    lay.carve(8.55, 3.8, 9.05, 4.8)  # door B → C
    lay.carve(11.1, 2.05, 12.1, 2.25)  # door C → corridor
    return lay


def cp(x: float, y: float, r: float) -> list[float]:
    return [x, y, r]


SCENARIOS = {
    "StraightCorridor": dict(
        map="straight_corridor",
        description="A straight 14 m x 1.6 m corridor: the easiest path following.",
        checkpoints=[cp(0.8, 0.9, 0.4), cp(12.8, 0.9, 0.5)],
        start=[0.8, 0.9, 0.0],
        time_limit=90.0,
    ),
    "LTurn": dict(
        map="l_turn",
        description="A 2.0 m corridor with a 90° left corner.",
        checkpoints=[cp(0.8, 1.1, 0.4), cp(9.1, 1.1, 0.7), cp(9.1, 6.8, 0.5)],
        start=[0.8, 1.1, 0.0],
        time_limit=90.0,
    ),
    "CorridorToDoor": dict(
        map="corridor_door",
        description="Thesis §5.9: along a 1.8 m corridor, then a sharp left through a 1.0 m "
        "door into a room.",
        checkpoints=[
            cp(0.8, 1.0, 0.4),
            cp(6.5, 0.6, 0.4),
            cp(8.0, 1.6, 0.3),
            cp(8.0, 1.95, 0.3),
            cp(8.0, 5.0, 0.5),
        ],
        start=[0.8, 1.0, 0.0],
        time_limit=90.0,
    ),
    "DoorToCorridor": dict(
        map="corridor_door",
        description="Thesis §5.9, the easy way: from the room straight through the 1.0 m door, "
        "then east along the corridor.",
        checkpoints=[cp(8.0, 5.5, 0.4), cp(8.0, 1.95, 0.3), cp(9.5, 1.0, 0.5), cp(12.8, 1.0, 0.5)],
        start=[8.0, 5.5, -math.pi / 2],
        time_limit=90.0,
    ),
    "DoubleSharpRight": dict(
        map="double_sharp_right",
        description="Thesis Fig. 5.5b: long corridor → short corridor → large room, two sharp "
        "right turns in quick succession.",
        checkpoints=[
            cp(0.8, 8.15, 0.4),
            cp(9.15, 8.15, 0.6),
            cp(9.15, 5.0, 0.5),
            cp(6.0, 3.0, 0.5),
            cp(2.0, 3.0, 0.5),
        ],
        start=[0.8, 8.15, 0.0],
        time_limit=120.0,
    ),
    "ObstacleBeforeCheckpoint": dict(
        map="open_corner",
        description="Thesis Fig. 5.1: an unmapped box stands on the corner checkpoint; the "
        "chair must switch segments by the distance rule.",
        checkpoints=[cp(0.8, 1.35, 0.4), cp(10.85, 1.35, 0.5), cp(10.85, 8.6, 0.5)],
        start=[0.8, 1.35, 0.0],
        obstacles=[dict(kind="box", x=10.85, y=1.35, yaw=0.0, length=0.8, width=0.8)],
        time_limit=120.0,
    ),
    "ChairsInCorridor": dict(
        map="wide_corridor",
        description="A 2.5 m corridor with 2–4 unmapped chairs at random places beside the path "
        "(at least 2 m apart, so a way through exists), seen only by the laser.",
        checkpoints=[cp(0.8, 1.35, 0.4), cp(14.8, 1.35, 0.5)],
        start=[0.8, 1.35, 0.0],
        random_obstacles=dict(
            count=[2, 4],
            kind="box",
            size=[0.45, 0.6],
            along=[3.0, 13.0],
            lateral=[-0.75, 0.75],
            min_offset=0.35,
            keep_clear=2.0,
            spacing=2.0,
        ),
        time_limit=120.0,
    ),
    "OfficeLoop": dict(
        map="office_loop",
        description="Three rooms and a corridor: west along the corridor, in through a door, "
        "room to room through two doors, out through a fourth, back along the corridor.",
        # The chair starts in the corridor east of room A's door and drives 4 m west before it
        # turns right into it, the approach of the thesis's §5.9 door (CorridorToDoor): keep
        # to the side away from the door, then a checkpoint below it and one in it. Started
        # 0.8 m west of the door (before this), the chair had to begin the right-angle turn
        # into it at full lock 0.8 m from the start; following the first segment's dip to
        # keep right, the planner began it too late in 6 of 20 runs and drove on east below
        # the rooms. Over 20 seeds it arrived 14 times on odometry and 16 localised on that
        # route, 20 and 20 on this one.
        checkpoints=[
            cp(7.0, 1.1, 0.4),
            cp(4.2, 0.6, 0.4),  # keep left (south) before the right turn into the door
            cp(2.7, 1.8, 0.3),  # below the door
            cp(2.7, 2.15, 0.3),  # in the door
            cp(2.7, 3.2, 0.4),
            cp(4.8, 4.3, 0.3),
            cp(7.0, 4.3, 0.5),
            cp(8.8, 4.3, 0.3),
            cp(10.4, 4.3, 0.5),
            cp(11.6, 2.15, 0.3),
            cp(11.0, 1.1, 0.5),
            cp(8.0, 1.1, 0.5),  # the goal, 1 m short of the start: the loop is closed
        ],
        start=[7.0, 1.1, math.pi],
        time_limit=240.0,
    ),
}

BUILDERS = {
    "straight_corridor": straight_corridor,
    "l_turn": l_turn,
    "corridor_door": corridor_door,
    "double_sharp_right": double_sharp_right,
    "open_corner": open_corner,
    "wide_corridor": wide_corridor,
    "office_loop": office_loop,
}


def main() -> None:
    for name, build in BUILDERS.items():
        save_map(build().grid(name), ROOT / "maps" / f"{name}.yaml")
    for name, spec in SCENARIOS.items():
        data = {
            "name": name,
            "description": spec["description"],
            "map": f"../maps/{spec['map']}.yaml",
            "checkpoints": spec["checkpoints"],
            "start": spec["start"],
        }
        for key in ("obstacles", "random_obstacles"):
            if key in spec:
                data[key] = spec[key]
        data["profile"] = "trax"
        data["time_limit"] = spec["time_limit"]
        text = yaml.safe_dump(
            data, sort_keys=False, default_flow_style=None, width=100, allow_unicode=True
        )
        # The verdict and metrics of the route as written (read back through the loader, so
        # the fixed obstacles count as the env places them).
        out = ROOT / "envs" / f"{_snake(name)}.yaml"
        out.write_text(text, encoding="utf-8")
        assessment, _ = route_assessment(load_scenario(out))
        text += yaml.safe_dump(
            {"assessment": assessment}, sort_keys=False, allow_unicode=True, width=100
        )
        verdict = "feasible" if assessment["feasible"] else "INFEASIBLE"
        print(f"{out.name}: {verdict} — {assessment['reason']}")
        header = f"# Scenario {name}; generated by maps/build_suite.py (edit there).\n"
        out.write_text(header + text, encoding="utf-8")


def _snake(name: str) -> str:
    return "".join(f"_{c.lower()}" if c.isupper() else c for c in name).lstrip("_")


if __name__ == "__main__":
    main()
