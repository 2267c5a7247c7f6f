"""Write the ``real`` suite's scenario files: routes through the real maps of ``maps/real/``.

    python maps/real/write_routes.py

Each route is what a person would give the chair on that floor (thesis §5.2): a start pose and
checkpoints with radii, picked by hand on the map. For each, this writes ``envs/real_<name>.yaml``
with its feasibility verdict and difficulty metrics (trax_gym.scenarios.route_check) under
``assessment``. Deterministic: rerunning rewrites the same bytes.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import yaml

from trax_gym.maps import GlobalPath, load_map
from trax_gym.scenarios.route_check import route_assessment
from trax_gym.scenarios.scenario import Scenario
from trax_gym.vehicle import load_profile

ROOT = Path(__file__).resolve().parents[2]
SPEED = 0.15
"""Speed for the time limit: route length / SPEED + 60 s [m/s]."""

# name, map folder, description, start heading [rad], checkpoints (x, y, radius) [m]
ROUTES = [
    (
        "RealApartment",
        "cob_ipa_apartment",
        "Fraunhofer IPA apartment: from the living room up the short passage into the hallway, "
        "down the diagonal corridor and through the vestibule into the far room.",
        0.5 * math.pi,
        [
            (-11.0, -2.0, 0.4),
            (-11.0, 4.5, 0.4),
            (-9.0, 5.2, 0.5),
            (-5.2, 3.3, 0.5),
            (-4.4, 0.0, 0.4),
            (-3.0, -2.6, 0.4),
            (-1.5, -4.2, 0.4),
            (1.5, -3.5, 0.5),
        ],
    ),
    (
        "RealHospital",
        "aws_hospital",
        "AWS hospital: from the lobby round the reception arch, down the west corridor past the "
        "wards and along the south corridor.",
        -0.5 * math.pi,
        [
            (0.0, 14.0, 0.4),
            (-3.0, 11.0, 0.5),
            (-5.0, 5.0, 0.5),
            (-5.0, -10.0, 0.5),
            (-5.0, -23.2, 0.5),
            (-1.0, -24.5, 0.5),
            (4.0, -24.5, 0.5),
        ],
    ),
    (
        "RealWarehouse",
        "nav2_warehouse",
        "Nav2 warehouse: up an aisle between the racks, round the end of the long rack and "
        "along the aisle between the two long racks.",
        0.5 * math.pi,
        [
            (-6.5, -20.0, 0.4),
            (-6.5, 4.0, 0.5),
            (-9.0, 7.5, 0.5),
            (-9.0, 13.5, 0.5),
            (5.0, 13.5, 0.5),
        ],
    ),
    (
        "RealDepot",
        "nav2_depot",
        "Nav2 depot: across the open hall and back, a U-turn short of the pallets.",
        0.0,
        [
            (2.0, 5.4, 0.4),
            (10.0, 5.4, 0.5),
            (12.5, 8.0, 0.5),
            (9.5, 10.3, 0.5),
            (4.0, 10.2, 0.5),
        ],
    ),
    (
        "RealRilo",
        "uos_rilo",
        "Osnabrück University 'rilo' hall (a SLAM scan): diagonally across the cluttered hall "
        "to the corridor at its south-east end.",
        -0.7,
        [
            (-16.0, -1.0, 0.4),
            (-8.0, -8.0, 0.6),
            (3.0, -12.0, 0.6),
            (8.0, -16.0, 0.5),
        ],
    ),
]


def main() -> None:
    profile = load_profile("trax")
    for name, folder, description, heading, cps in ROUTES:
        map_file = ROOT / "maps" / "real" / folder / "map.yaml"
        grid = load_map(map_file)
        path = GlobalPath.from_points([c[:2] for c in cps], np.array([c[2] for c in cps]))
        start = (cps[0][0], cps[0][1], heading)
        time_limit = float(math.ceil(path.length / SPEED + 60.0))
        sc = Scenario(
            name=name, grid=grid, path=path, start=start, profile=profile, time_limit=time_limit
        )
        sc.validate()
        assessment, _ = route_assessment(sc)
        assessment["map_source"] = f"maps/real/{folder}/SOURCE.md"
        data = {
            "name": name,
            "description": description,
            "map": f"../maps/real/{folder}/map.yaml",
            "checkpoints": [list(c) for c in cps],
            "start": [start[0], start[1], round(heading, 4)],
            "profile": "trax",
            "time_limit": time_limit,
        }
        out = ROOT / "envs" / f"real_{folder}.yaml"
        out.write_text(
            f"# trax-gym real suite: a route through {folder} (third-party map, see its "
            "SOURCE.md and LICENSE)\n# written by maps/real/write_routes.py\n"
            + yaml.safe_dump(
                data, sort_keys=False, allow_unicode=True, width=100, default_flow_style=None
            )
            + yaml.safe_dump(
                {"assessment": assessment}, sort_keys=False, allow_unicode=True, width=100
            ),
            encoding="utf-8",
        )
        verdict = "feasible" if assessment["feasible"] else "INFEASIBLE"
        print(f"{out.name}: {verdict} — {assessment['reason']}")


if __name__ == "__main__":
    main()
