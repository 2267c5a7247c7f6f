"""The benchmark's pictures from hand-made records: unmapped obstacles drawn, a legend outside the
map, colours an agent keeps, and ladder.png with its axes and markers."""

import dataclasses
import re
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from trax_gym.benchmark.identity import scenario_id
from trax_gym.benchmark.runner import (
    AGENT_COLOURS,
    AGENT_MARKERS,
    PICTURE_PPM,
    agent_colour,
    draw,
    ladder_figure,
    load_scenarios,
    picture_ppm,
)
from trax_gym.envs import resolve_scenario
from trax_gym.maps import GridMap
from trax_gym.render import OBSTACLE_RGB, Renderer, SceneView, with_legend


def record(scenario, agent, trace, obstacles=(), outcome="stopped"):
    return {
        "scenario": scenario,
        "scenario_id": scenario_id(resolve_scenario(scenario)),
        "agent": agent,
        "index": 0,
        "outcome": outcome,
        "trace": [list(p) for p in trace],
        "obstacles": [dataclasses.asdict(o) for o in obstacles],
    }


def colour_near(image, world_xy, renderer, colour, radius=2):
    """Whether ``colour`` is within ``radius`` px of world point (x, y) in the map part."""
    col, row = np.floor(renderer.to_pixels(np.asarray(world_xy, float))).astype(int)
    patch = image[row - radius : row + radius + 1, col - radius : col + radius + 1]
    return bool((patch.reshape(-1, 3) == colour).all(axis=1).any())


def test_a_fixed_unmapped_obstacle_is_in_the_benchmark_picture(tmp_path):
    sc = resolve_scenario("ObstacleBeforeCheckpoint")
    assert sc.obstacles, "the scenario has its box"
    box = sc.obstacles[0]
    trace = [sc.start[:2], (box.x - 1.0, box.y)]
    (path,) = draw(
        [record(sc.name, "stanley", trace, sc.obstacles)],
        load_scenarios([sc.name]),
        ["stanley"],
        tmp_path,
    )
    image = np.asarray(Image.open(path).convert("RGB"))
    renderer = Renderer(sc.grid, pixels_per_metre=picture_ppm(sc.grid))
    assert colour_near(image, (box.x, box.y), renderer, OBSTACLE_RGB)
    assert image.shape[0] > renderer.height  # the legend is a panel below the map


def test_obstacles_drawn_at_reset_are_outlined_in_the_episode_agents_colour(tmp_path):
    sc = resolve_scenario("ChairsInCorridor")
    agents = ["base-trajectory", "dwa"]
    drawn = {a: sc.draw_obstacles(np.random.default_rng(k)) for k, a in enumerate(agents)}
    records = [record(sc.name, a, [sc.start[:2]] * 2, drawn[a]) for a in agents]
    (path,) = draw(records, load_scenarios([sc.name]), agents, tmp_path)
    image = np.asarray(Image.open(path).convert("RGB"))
    renderer = Renderer(sc.grid, pixels_per_metre=picture_ppm(sc.grid))
    for agent, obstacles in drawn.items():
        colour = agent_colour(agents, agent)
        for ob in obstacles:  # a box's corner lies on its outline
            half = np.array([ob.length, ob.width]) / 2
            c, s = np.cos(ob.yaw), np.sin(ob.yaw)
            corner = (ob.x + c * half[0] - s * half[1], ob.y + s * half[0] + c * half[1])
            assert colour_near(image, corner, renderer, colour, radius=2), (agent, ob)


def test_pictures_keep_twenty_pixels_per_metre_on_a_large_map():
    big = GridMap.from_occupancy(np.zeros((400, 1400), bool), 0.05)  # 70 m x 20 m
    assert picture_ppm(big) == PICTURE_PPM == 20.0
    assert Renderer(big, pixels_per_metre=picture_ppm(big)).width == 1400
    small = GridMap.from_occupancy(np.zeros((40, 300), bool), 0.05)  # 15 m x 2 m
    assert picture_ppm(small) == pytest.approx(60.0)  # the longer side 900 px


def test_the_legend_is_below_the_map_and_names_every_entry():
    frame = np.full((50, 80, 3), 7, np.uint8)
    entries = [("line", c, f"agent {i}") for i, c in enumerate(AGENT_COLOURS[:6])]
    entries += [("collision", (0, 0, 0), "collision"), ("stop", (0, 0, 0), "stopped")]
    image = with_legend(frame, entries, "Title")
    assert image.shape[1] == 420 and image.shape[0] > 50 + 3 * 18
    left = (420 - 80) // 2
    assert (image[:50, left : left + 80] == 7).all()  # the map untouched, nothing drawn over it
    for colour in AGENT_COLOURS[:6]:
        assert (image[50:].reshape(-1, 3) == colour).all(axis=1).any()
    with pytest.raises(ValueError, match="unknown legend kind 'blob'"):
        with_legend(frame, [("blob", (0, 0, 0), "x")])


def test_agent_colours_are_distinct_and_stable_per_agent():
    assert len(set(AGENT_COLOURS)) == len(AGENT_COLOURS) >= 6
    agents = ["base-trajectory", "dwa", "ppo", "pure-pursuit", "sac", "stanley"]
    assert len({agent_colour(agents, a) for a in agents}) == 6
    assert agent_colour(agents, "sac") == AGENT_COLOURS[4]  # by its place in the run's list


def test_outlines_are_drawn_in_their_colour():
    room = GridMap.from_occupancy(np.zeros((20, 40), bool), 0.05)
    square = np.array([[0.5, 0.3], [0.9, 0.3], [0.9, 0.7], [0.5, 0.7]])
    r = Renderer(room, pixels_per_metre=100)
    frame = r.draw(SceneView(room, outlines=((square, (0, 158, 115)),)))
    assert colour_near(frame, (0.5, 0.5), r, (0, 158, 115), radius=1)
    assert not colour_near(frame, (0.7, 0.5), r, (0, 158, 115), radius=3)  # hollow


def test_ladder_axes_run_narrower_to_the_right_for_any_number_of_agents():
    pytest.importorskip("matplotlib")
    import matplotlib.pyplot as plt

    agents = ["a", "b", "c", "d", "e", "f"]  # equal rates everywhere
    points = {a: [(1.2, 2.5, 1.0), (1.0, 2.0, 1.0), (0.8, 1.5, 0.0)] for a in agents}
    fig = ladder_figure(points, agents)
    try:
        for ax in fig.axes[:2]:
            assert ax.xaxis_inverted()
            lines = ax.get_lines()
            assert [ln.get_marker() for ln in lines] == AGENT_MARKERS[:6]
            firsts = [ln.get_xdata()[0] for ln in lines]
            assert len(set(np.round(firsts, 6))) == 6  # offset apart, none hidden
    finally:
        plt.close(fig)


@pytest.mark.parametrize("name", ["ObstacleBeforeCheckpoint", "ChairsInCorridor"])
def test_show_draws_the_fixed_and_the_drawn_at_reset_obstacles(tmp_path, capsys, name):
    from trax_gym.cli import main

    out = tmp_path / "x.png"
    assert main(["show", name, "--out", str(out), "--seed", "3"]) == 0
    said = capsys.readouterr().out
    count = int(re.search(r"(\d+) obstacles\)", said).group(1))
    assert count >= 1
    image = np.asarray(Image.open(out).convert("RGB"))
    pixels = (image.reshape(-1, 3) == OBSTACLE_RGB).all(axis=1).sum()
    assert pixels > 50 * count, "every obstacle filled in the picture"


def test_a_map_with_origin_yaw_pi_is_pictured_as_the_world_is(tmp_path):
    """LTurn's map with map_server origin [10.2, 8.2, π]: the world is the L turned half a
    turn, and so is the picture (north up); a collision lands where the record says."""
    import math
    import shutil

    from trax_gym.render import COLLISION_RGB, FREE_RGB, OCCUPIED_RGB

    maps = Path(__file__).parent.parent / "maps"
    shutil.copy(maps / "l_turn.pgm", tmp_path / "l_turn.pgm")
    (tmp_path / "turned.yaml").write_text(
        (maps / "l_turn.yaml").read_text().replace("[0.0, 0.0, 0.0]", f"[10.2, 8.2, {math.pi}]")
    )
    (tmp_path / "turned_l.yaml").write_text(
        "name: TurnedL\nmap: turned.yaml\n"
        "checkpoints:\n- [9.4, 7.1, 0.4]\n- [1.1, 7.1, 0.7]\n- [1.1, 1.4, 0.5]\n"
        f"start: [9.4, 7.1, {math.pi}]\nprofile: trax\ntime_limit: 90.0\n"
    )
    spec = str(tmp_path / "turned_l.yaml")
    sc = resolve_scenario(spec)
    assert sc.grid.origin[2] == pytest.approx(math.pi)
    crash = (5.0, 7.1)  # on the first leg, now running west
    rec = record(spec, "stanley", [sc.start[:2], crash], outcome="collision")
    (path,) = draw([rec], load_scenarios([spec]), ["stanley"], tmp_path)
    image = np.asarray(Image.open(path).convert("RGB"))
    ppm = picture_ppm(sc.grid)
    assert ppm == pytest.approx(900 / 10.2)  # the world box is 10.2 m x 8.2 m, as LTurn's
    height = round(8.2 * ppm)

    class NorthUp:  # where a world point must be: +x to the right, +y up, the box at (0, 0)
        @staticmethod
        def to_pixels(p):
            p = np.asarray(p, float)
            return np.stack((p[..., 0] * ppm, height - p[..., 1] * ppm), -1)

    renderer = NorthUp()
    # LTurn's dark block (map x < 8, y > 2) is now at the bottom right of the world
    assert sc.grid.is_occupied(np.array([8.2, 2.2])) and not sc.grid.is_occupied(np.array([2, 6]))
    assert colour_near(image, (8.2, 2.2), renderer, OCCUPIED_RGB, radius=0)
    assert colour_near(image, (2.0, 6.0), renderer, FREE_RGB, radius=0)
    assert colour_near(image, crash, renderer, COLLISION_RGB, radius=3)
    # every lattice point drawn as map is drawn as the map says the world is there
    xs, ys = np.meshgrid(np.arange(0.125, 10.2, 0.2), np.arange(0.125, 8.2, 0.2))  # cell centres
    points = np.column_stack((xs.ravel(), ys.ravel()))
    col, row = np.floor(renderer.to_pixels(points)).astype(int).T
    drawn = image[row, col]
    is_free = (drawn == FREE_RGB).all(axis=1)
    is_wall = (drawn == OCCUPIED_RGB).all(axis=1)
    assert (is_free | is_wall).mean() > 0.9
    occupied = sc.grid.is_occupied(points)
    assert not (is_free & occupied).any() and not (is_wall & ~occupied).any()


def test_collisions_and_stops_get_zoomed_insets_with_the_chair_where_it_ended(tmp_path):
    import math

    from trax_gym.benchmark.runner import INSET_PPM, INSET_SIZE, INSETS, _failures, failure_insets
    from trax_gym.render import crop

    sc = resolve_scenario("RealDepot")  # 30 m x 15 m: the whole map at 30 px/m
    agents = ["dwa", "stanley"]  # stanley bluish green
    a, b = (np.asarray(p, float) for p in sc.path.points[:2])
    ahead = (b - a) / np.linalg.norm(b - a)
    theta = math.atan2(ahead[1], ahead[0])
    end = a + 3.0 * ahead
    crash = record(sc.name, "stanley", [a, end], outcome="collision")
    crash["headings"] = [theta, theta]
    near = record(sc.name, "dwa", [a, end + 0.3 * ahead], outcome="stopped")  # the same place
    far = record(sc.name, "dwa", [a, a + 0.5 * ahead], outcome="stopped")
    fine = record(sc.name, "stanley", [a, b], outcome="success")
    groups = _failures([crash, fine, near, far])
    assert [len(g["ends"]) for g in groups] == [2, 1]  # within a quarter inset: one inset
    view = SceneView(grid=sc.grid, path=sc.path, traces=((np.array([a, end]), (0, 0, 0)),))
    insets = failure_insets(sc, groups, agents, view)
    assert [caption for _, caption, _ in insets] == [
        "collision stanley #0, stop dwa #0",
        "stop dwa #0",
    ]
    image, _, centre = insets[0]
    part = crop(sc.grid, centre, INSET_SIZE)
    r = Renderer(part, pixels_per_metre=INSET_PPM)
    assert image.shape == r.shape and abs(image.shape[1] - INSET_SIZE * INSET_PPM) <= 2
    # the chair's rectangle outlined in stanley's colour at the crash pose: front edge and sides
    geo = sc.profile.geometry
    side = np.array([-ahead[1], ahead[0]])
    colour = agent_colour(agents, "stanley")
    assert colour_near(image, end + geo.front * ahead, r, colour)
    assert colour_near(image, end - geo.rear_overhang * ahead, r, colour)
    # (dwa's chair, 0.3 m further, covers stanley's sides ahead of the rear axle)
    assert colour_near(image, end - 0.15 * ahead + geo.width / 2 * side, r, colour)
    assert colour_near(image, end - 0.15 * ahead - geo.width / 2 * side, r, colour)
    assert not colour_near(image, end - 0.15 * ahead + geo.width * side, r, colour)
    assert not colour_near(image, end + 1.5 * geo.front * ahead, r, colour)
    # the map under it is the map: the crop keeps cells where they are in the world
    cells = part.cell_centres().reshape(-1, 2)
    np.testing.assert_array_equal(part.is_occupied(cells), sc.grid.is_occupied(cells))
    # in the picture: the map on top, the insets below it, then the legend
    (path,) = draw([crash, fine, near, far], load_scenarios([sc.name]), agents, tmp_path)
    picture = np.asarray(Image.open(path).convert("RGB"))
    main = Renderer(sc.grid, pixels_per_metre=picture_ppm(sc.grid))
    assert picture.shape[0] > main.height + INSET_SIZE * INSET_PPM + 50
    assert (picture[: main.height, : main.width] == main.draw(view)).mean() > 0.9
    many = [  # one stop every 2 m along the route
        record(sc.name, "dwa", [a, a + 2.0 * k * ahead], outcome="stopped")
        for k in range(INSETS + 3)
    ]
    assert len(failure_insets(sc, _failures(many), agents, view)) == INSETS
