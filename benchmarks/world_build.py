"""World build and per-episode set-up on a real building map, as a benchmark worker sees it.

    python benchmarks/world_build.py [--map /work/shared/maps/utexas_gdc_floor2] [--repeats 5]

The map folder (a map_server YAML and its image) is copied into a temporary directory with a
scenario file written for it: start and goal on the two free cells of greatest clearance at
least 5 m apart (shipping real maps is not this script's business). Measures, in one process:

- first build: the benchmark episode loop's env of the scenario file
  (``trax_gym.envs.make_scenario``) and its first reset, in a process that has not seen the
  file (map load, clearance field, walls, laser fields, the first drive's draw): the first in
  the process (which also loads the compiled kernels) and the median of ``--repeats`` − 1 more,
  each of a new copy of the file;
- later episode set-up: what the episode loop (``trax_gym.benchmark.episodes.run_episode``)
  does per episode: the env of the same file, its reset, and ``close``;
- the parts of a build, each now and as it was before issue 14 (plain), interleaved in the same
  run: map load (float classification of every pixel and ``np.isin``, against range tests on
  the 8-bit pixels), clearance field (scipy's EDT against the compiled one), walls (merged
  rectangles of the occupied cells against wall_quads, whose free pockets no chair fits in are
  filled; both built into pymunk), and the episode set-up with a new world every episode (the
  plain way) against the world of the episode before, reset;
- the number of wall shapes, plain and now.

Medians over ``--repeats``; the last line is one JSON object. The first build and the set-up
are given in wall-clock time and in this process's CPU time (``time.process_time``), which a
machine shared with other work inflates far less.
"""

from __future__ import annotations

import argparse
import json
import shutil
import statistics
import tempfile
import time
from pathlib import Path

import numpy as np

DEFAULT_MAP = "/work/shared/maps/utexas_gdc_floor2"
"""The largest map in the project (1,800 × 1,400 cells)."""


def write_scenario(folder: Path, map_yaml: Path) -> Path:
    """A scenario file on the map: start and goal at well-cleared cells ≥ 5 m apart."""
    from trax_gym.maps import load_map

    grid = load_map(map_yaml)
    field = grid.clearance_field
    order = np.argsort(field, axis=None)[::-1][:20000]
    rows, cols = np.unravel_index(order, field.shape)
    centres = grid.to_world(np.column_stack(((cols + 0.5), (rows + 0.5))) * grid.resolution)
    start = centres[0]
    far = np.flatnonzero(np.hypot(*(centres - start).T) >= 5.0)
    goal = centres[far[0]] if far.size else centres[-1]
    heading = float(np.arctan2(goal[1] - start[1], goal[0] - start[0]))
    path = folder / "RealMap.yaml"
    path.write_text(
        "name: RealMap\n"
        f"map: {map_yaml.name}\n"
        f"checkpoints: [[{start[0]:.3f}, {start[1]:.3f}, 0.4], "
        f"[{goal[0]:.3f}, {goal[1]:.3f}, 0.4]]\n"
        f"start: [{start[0]:.3f}, {start[1]:.3f}, {heading:.4f}]\n"
        "profile: trax\n"
        "time_limit: 120.0\n"
    )
    return path


def _timed(fn) -> tuple[float, object]:
    start = time.perf_counter()
    out = fn()
    return time.perf_counter() - start, out


def plain_load(map_yaml: Path):
    """The map load before issue 14: every pixel classified as a float, cells checked by isin."""
    from trax_gym.config import load_yaml
    from trax_gym.maps import FREE, OCCUPIED, UNKNOWN, GridMap
    from trax_gym.maps.map_server import _classify, _read_image

    meta = load_yaml(map_yaml)
    pixels = _read_image(map_yaml.parent / meta["image"]).astype(float)
    cells = _classify(
        pixels,
        bool(meta.get("negate", 0)),
        meta["occupied_thresh"],
        meta["free_thresh"],
        meta.get("mode", "trinary"),
    )
    assert np.isin(cells, (FREE, OCCUPIED, UNKNOWN)).all()
    return GridMap(cells[::-1], meta["resolution"], tuple(meta["origin"]))


def plain_clearance(grid) -> np.ndarray:
    """The clearance field before issue 14: scipy's Euclidean distance transform."""
    from scipy import ndimage

    padded = np.pad(~grid.occupied, 1, constant_values=False)
    edt = ndimage.distance_transform_edt(padded)[1:-1, 1:-1]
    return np.where(grid.occupied, 0.0, (edt - 0.5) * grid.resolution)


def build_walls(grid, cells: np.ndarray) -> int:
    """Merged rectangles of ``cells`` and the map's edge built into a pymunk space, as World
    did before issue 14 (the cycle collector running); returns the number of shapes."""
    import pymunk

    from trax_gym.sim.world import World, merge_rectangles

    res = grid.resolution
    w, h = grid.size
    t = max(res, 0.05)
    boxes = [(r0 * res, r1 * res, c0 * res, c1 * res) for r0, r1, c0, c1 in merge_rectangles(cells)]
    boxes += [(-t, 0, -t, w + t), (h, h + t, -t, w + t), (0, h, -t, 0), (0, h, w, w + t)]
    y0, y1, x0, x1 = np.array(boxes, dtype=float).T
    quads = grid.to_world(
        np.stack((np.column_stack((x0, x1, x1, x0)), np.column_stack((y0, y0, y1, y1))), -1)
    )
    space = pymunk.Space()
    shapes = []
    for quad in quads.tolist():
        shape = pymunk.Poly(space.static_body, [tuple(p) for p in quad])
        shape.friction = 0.5
        shape.collision_type = World.WALL
        shapes.append(shape)
    space.add(*shapes)
    return len(shapes)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--map", default=DEFAULT_MAP, help="a folder with one map YAML")
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args()
    tmp = Path(tempfile.mkdtemp(prefix="world_build_"))
    try:
        src = Path(args.map)
        for f in src.iterdir():
            if f.is_file():
                shutil.copy(f, tmp / f.name)
        map_yaml = next(p for p in sorted(tmp.glob("*.yaml")))
        scenario_file = write_scenario(tmp, map_yaml)

        import pymunk

        import trax_gym.envs.trax_env  # noqa: F401 - imports are not the build (import_speed.py)
        from trax_gym.envs import make_scenario
        from trax_gym.maps import GridMap, load_map
        from trax_gym.maps.grid_map import clearance_kernel
        from trax_gym.sim.laser import Laser
        from trax_gym.sim.world import _add_walls, _idle_worlds, hold_radius, wall_quads
        from trax_gym.vehicle import load_profile

        profile = load_profile("trax")
        corners = profile.geometry.corners
        radius = hold_radius(corners)

        # First build: copies of the scenario file this process has not loaded; the first of
        # them also loads the compiled kernels (numba's cache) into the process.
        firsts: list[tuple[float, float]] = []
        for k in range(args.repeats):
            first_file = scenario_file.with_name(f"RealMapFirst{k}.yaml")
            first_file.write_text(
                scenario_file.read_text().replace("RealMap", f"RealMapFirst{k}", 1)
            )
            start, cpu = time.perf_counter(), time.process_time()
            env = make_scenario(first_file)
            env.reset(seed=0)
            firsts.append((time.perf_counter() - start, time.process_time() - cpu))
            env.close()
            del env
        first, first_cpu = firsts[0]
        later_first = statistics.median(t for t, _ in firsts[1:]) if len(firsts) > 1 else first
        later_first_cpu = (
            statistics.median(c for _, c in firsts[1:]) if len(firsts) > 1 else first_cpu
        )

        # Parts, interleaved: plain, now; each on a grid object of its own (nothing cached).
        parts: dict[str, list[float]] = {}

        def note(name: str, seconds: float) -> None:
            parts.setdefault(name, []).append(seconds)

        env = make_scenario(scenario_file)
        env.reset(seed=0)
        env.close()
        scenario_grid = env.unwrapped.scenario.grid  # type: ignore[attr-defined]
        counts = {}
        for k in range(args.repeats):
            s, grid = _timed(lambda: plain_load(map_yaml))
            note("map_load_plain_s", s)
            s, grid = _timed(lambda: load_map(map_yaml))
            note("map_load_s", s)
            s, field = _timed(lambda g=grid: plain_clearance(g))
            note("clearance_field_plain_s", s)
            s, _ = _timed(lambda g=grid: g.clearance_field)
            note("clearance_field_s", s)
            assert np.array_equal(field, clearance_kernel(grid.occupied, grid.resolution))
            s, counts["wall_shapes_plain"] = _timed(lambda g=grid: build_walls(g, g.occupied))
            note("walls_plain_s", s)

            def walls_now(g=grid) -> int:
                return len(_add_walls(pymunk.Space(), wall_quads(g, radius)))

            s, counts["wall_shapes"] = _timed(walls_now)
            note("walls_s", s)
            s, _ = _timed(lambda g=grid: Laser(g, profile.laser))
            note("laser_fields_s", s)

            def episode_setup(seed: int, name: str) -> None:
                start, cpu = time.perf_counter(), time.process_time()
                env = make_scenario(scenario_file)
                env.reset(seed=seed)
                env.close()
                note(name, time.perf_counter() - start)
                note(name.removesuffix("_s") + "_cpu_s", time.process_time() - cpu)

            _idle_worlds(scenario_grid, corners).clear()  # a new world, the plain way
            episode_setup(2 * k + 1, "episode_setup_plain_s")
            episode_setup(2 * k + 2, "episode_setup_s")  # the world given back before
            del grid
        assert isinstance(scenario_grid, GridMap)

        med = {name: statistics.median(v) for name, v in parts.items()}
        rows, cols = scenario_grid.shape
        print(
            f"map {src.name}: {cols} x {rows} cells; wall shapes {counts['wall_shapes_plain']} "
            f"plain, {counts['wall_shapes']} now"
        )
        print(
            f"first build (env of a new scenario file + reset): {first:.3f} s "
            f"({first_cpu:.3f} s CPU) the first in the process, {later_first:.3f} s "
            f"({later_first_cpu:.3f} s CPU) median of the {args.repeats - 1} after it"
        )
        print(f"parts, median of {args.repeats}, plain -> now:")
        for name in ("map_load", "clearance_field", "walls"):
            print(f"  {name:16s} {med[name + '_plain_s']:.3f} s -> {med[name + '_s']:.3f} s")
        print(f"  {'laser_fields':16s} {med['laser_fields_s']:.3f} s")
        plain_ms, now_ms = med["episode_setup_plain_s"] * 1e3, med["episode_setup_s"] * 1e3
        print(
            f"later episode set-up (env + reset + close, scenario cached): "
            f"{plain_ms:.1f} ms with a new world -> {now_ms:.1f} ms reusing the world "
            f"({med['episode_setup_plain_cpu_s'] * 1e3:.1f} -> "
            f"{med['episode_setup_cpu_s'] * 1e3:.1f} ms CPU; runs "
            f"{', '.join(f'{t * 1e3:.1f}' for t in parts['episode_setup_s'])} ms)"
        )
        print(
            json.dumps(
                {
                    "map": src.name,
                    "cells": rows * cols,
                    **counts,
                    "first_build_s": round(first, 3),
                    "first_build_cpu_s": round(first_cpu, 3),
                    "first_build_later_s": round(later_first, 3),
                    "first_build_later_cpu_s": round(later_first_cpu, 3),
                    "episode_setup_ms": round(now_ms, 1),
                    "episode_setup_plain_ms": round(plain_ms, 1),
                    "episode_setup_cpu_ms": round(med["episode_setup_cpu_s"] * 1e3, 1),
                    "episode_setup_plain_cpu_ms": round(med["episode_setup_plain_cpu_s"] * 1e3, 1),
                    **{k: round(v, 3) for k, v in med.items() if not k.startswith("episode")},
                }
            )
        )
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


if __name__ == "__main__":
    main()
