import dataclasses
import importlib.util
import math
import sys

import numpy as np
import pytest
from gymnasium.error import DependencyNotInstalled
from PIL import Image

from trax_gym.maps import GlobalPath, GridMap
from trax_gym.render import (
    FOOTPRINT_RGB,
    FREE_RGB,
    HIT_RGB,
    OBSTACLE_RGB,
    OCCUPIED_RGB,
    UNKNOWN_RGB,
    HumanWindow,
    Renderer,
    SceneView,
)

# 40 x 20 cells at 0.05 m/cell: a 2 m x 1 m room, one-cell walls, an unknown cell inside.
ROOM = "\n".join(
    [
        "#" * 40,
        *["#" + "." * 38 + "#" for _ in range(18)],
        "#" * 40,
    ]
)


@pytest.fixture
def room():
    cells = GridMap.from_ascii(ROOM, 0.05).cells.copy()
    cells[5, 30] = -1  # unknown
    return GridMap(cells, 0.05)


def box(cx, cy, length, width, yaw=0.0):
    """Rectangle [4, 2] [m] counter-clockwise from the rear right (the footprint convention)."""
    half_l, half_w = length / 2, width / 2
    local = np.array([[-half_l, -half_w], [half_l, -half_w], [half_l, half_w], [-half_l, half_w]])
    c, s = math.cos(yaw), math.sin(yaw)
    return local @ np.array([[c, s], [-s, c]]) + [cx, cy]


def pixel(frame, renderer, world_xy):
    """The frame's colour at world point (x, y) [m]."""
    col, row = np.floor(renderer.to_pixels(np.asarray(world_xy, dtype=float))).astype(int)
    return tuple(int(v) for v in frame[row, col])


def brightness(rgb):
    return sum(rgb) / 3


def test_shape_for_known_map_and_scale(room):
    r = Renderer(room, pixels_per_metre=100)
    frame = r.draw(SceneView(room))
    assert frame.shape == (100, 200, 3) == r.shape
    assert frame.dtype == np.uint8


def test_default_scale_fits_max_pixels(room):
    r = Renderer(room, max_pixels=300)
    assert r.pixels_per_metre == pytest.approx(150)
    assert r.draw(SceneView(room)).shape == (150, 300, 3)
    tall = GridMap.from_occupancy(np.zeros((80, 10), bool), 0.1)  # 1 m x 8 m
    assert Renderer(tall, max_pixels=400).shape == (400, 50, 3)


def test_occupied_dark_free_light_unknown_grey(room):
    r = Renderer(room, pixels_per_metre=100)
    frame = r.draw(SceneView(room))
    centres = room.cell_centres()
    wall = pixel(frame, r, centres[0, 20])  # bottom wall
    top_wall = pixel(frame, r, centres[19, 20])
    free = pixel(frame, r, centres[10, 20])
    unknown = pixel(frame, r, centres[5, 30])
    assert wall == top_wall == OCCUPIED_RGB
    assert free == FREE_RGB
    assert unknown == UNKNOWN_RGB
    assert brightness(wall) < 100 < brightness(unknown) < 200 < brightness(free)


def test_to_pixels_origin_and_scale():
    grid = GridMap.from_occupancy(np.zeros((20, 40), bool), 0.05, origin=(3.0, -1.0, 0.0))
    r = Renderer(grid, pixels_per_metre=80)
    h = r.shape[0]
    np.testing.assert_allclose(r.to_pixels(np.array([3.0, -1.0])), [0.0, h])
    # just inside the corner is the bottom-left pixel
    col, row = np.floor(r.to_pixels(np.array([3.001, -0.999]))).astype(int)
    assert (row, col) == (h - 1, 0)
    # 1 m right → +ppm columns, 1 m up → -ppm rows
    np.testing.assert_allclose(r.to_pixels(np.array([4.0, -1.0])), [80.0, h])
    np.testing.assert_allclose(r.to_pixels(np.array([3.0, 0.0])), [0.0, h - 80.0])
    # vectorised over any leading shape
    assert r.to_pixels(np.zeros((3, 5, 2))).shape == (3, 5, 2)


def test_footprint_drawn_at_its_pose(room):
    r = Renderer(room, pixels_per_metre=100)
    empty = r.draw(SceneView(room))
    fp = box(1.2, 0.5, 0.4, 0.3, yaw=0.4)
    frame = r.draw(SceneView(room, footprint=fp))
    assert pixel(empty, r, (1.2, 0.5)) == FREE_RGB
    assert pixel(frame, r, (1.2, 0.5)) == FOOTPRINT_RGB
    assert pixel(frame, r, (0.5, 0.5)) == FREE_RGB  # elsewhere untouched
    # the front is marked: the front edge's midpoint is not the fill colour, the rear one is
    front = (fp[1] + fp[2]) / 2 - 0.01 * np.array([math.cos(0.4), math.sin(0.4)])
    rear = (fp[0] + fp[3]) / 2 + 0.04 * np.array([math.cos(0.4), math.sin(0.4)])
    assert pixel(frame, r, front) != FOOTPRINT_RGB
    assert pixel(frame, r, rear) == FOOTPRINT_RGB


def test_background_cache_not_polluted(room):
    r = Renderer(room, pixels_per_metre=100)
    first = r.draw(SceneView(room, footprint=box(1.0, 0.5, 0.4, 0.3), title="one"))
    second = r.draw(SceneView(room))
    assert pixel(first, r, (1.0, 0.5)) == FOOTPRINT_RGB
    assert pixel(second, r, (1.0, 0.5)) == FREE_RGB
    second[:] = 0  # the returned frame is the caller's own
    assert pixel(r.draw(SceneView(room)), r, (1.0, 0.5)) == FREE_RGB


def test_rotated_map_draws_walls_where_they_are():
    occ = np.zeros((30, 50), bool)
    occ[:, 0] = occ[:, -1] = occ[0, :] = occ[-1, :] = True
    occ[10:20, 25] = True  # an inner wall
    grid = GridMap.from_occupancy(occ, 0.05, origin=(2.0, 1.0, math.pi / 2))
    r = Renderer(grid, pixels_per_metre=60)
    # north-up world frame: the map's 2.5 m along its x run along the world's y
    assert r.shape == (150, 90, 3)
    frame = r.draw(SceneView(grid))
    res = grid.resolution
    for row, col in [(15, 25), (10, 25), (0, 7), (29, 40), (12, 0)]:
        world = grid.to_world(np.array([(col + 0.5) * res, (row + 0.5) * res]))
        assert grid.is_occupied(world)
        assert pixel(frame, r, world) == OCCUPIED_RGB, (row, col)
    for row, col in [(15, 20), (15, 30), (22, 10)]:
        world = grid.to_world(np.array([(col + 0.5) * res, (row + 0.5) * res]))
        assert not grid.is_occupied(world)
        assert pixel(frame, r, world) == FREE_RGB, (row, col)
    # a footprint placed in world coordinates lands on the same pixels
    centre = grid.to_world(np.array([(15 + 0.5) * res, (20 + 0.5) * res]))
    fp = box(*centre, 0.2, 0.1, yaw=math.pi / 2)
    assert pixel(r.draw(SceneView(grid, footprint=fp)), r, centre) == FOOTPRINT_RGB


def test_full_scene_is_not_blank(room, tmp_path):
    r = Renderer(room, pixels_per_metre=200)
    path = GlobalPath.from_points([[0.3, 0.5], [1.0, 0.6], [1.7, 0.5]], radius=0.1)
    angles = np.linspace(-math.pi / 2, math.pi / 2, 181)
    origin = (0.5, 0.5)
    ends = np.c_[origin[0] + 0.4 * np.cos(angles), origin[1] + 0.4 * np.sin(angles)]
    hits = np.arange(181) % 10 == 0
    obstacle = box(1.4, 0.3, 0.15, 0.15)
    view = SceneView(
        room,
        path=path,
        footprint=box(0.4, 0.5, 0.2, 0.15),
        laser_origin=origin,
        laser_points=ends,
        laser_hits=hits,
        obstacles=(obstacle,),
        traces=((np.array([[0.1, 0.1], [0.5, 0.2], [0.9, 0.1]]), (200, 0, 200)),),
        markers=((1.5, 0.8, "collision"), (1.1, 0.2, "stop"), (1.7, 0.5, "goal")),
        title="episode 3",
        segment=1,
    )
    frame = r.draw(view)
    colours = np.unique(frame.reshape(-1, 3), axis=0)
    assert len(colours) >= 10
    assert pixel(frame, r, (1.4, 0.3)) == OBSTACLE_RGB
    assert pixel(frame, r, ends[0]) == HIT_RGB  # a returned beam ends in a dot
    ray = pixel(frame, r, ends[5])  # a beam at max range: a light red ray, no dot
    assert ray != HIT_RGB and ray[0] > 200 and ray[0] > ray[1] + 40
    # the title is dark text on the top-left corner and nowhere else
    changed = (frame != r.draw(dataclasses.replace(view, title=""))).any(-1)
    rows, cols = np.nonzero(changed)
    assert len(rows) > 20
    assert rows.max() < 30 and cols.max() < 120
    assert (frame[changed].sum(-1) < 150).any()

    out = tmp_path / "scene.png"
    r.save_png(view, out)
    with Image.open(out) as img:
        assert img.format == "PNG"
        assert img.size == (r.shape[1], r.shape[0])
        np.testing.assert_array_equal(np.asarray(img.convert("RGB")), frame)


def longest_black_run(frame):
    """Longest horizontal run [px] of black pixels in the bottom 20 rows (the scale bar)."""
    best = 0
    for row in frame[-20:].sum(-1) == 0:
        edges = np.flatnonzero(np.diff(np.r_[0, row.astype(int), 0]))
        if len(edges):
            best = max(best, int((edges[1::2] - edges[0::2]).max()))
    return best


def test_scale_bar_is_one_metre():
    grid = GridMap.from_occupancy(np.ones((20, 80), bool), 0.05)  # 4 m x 1 m, all wall
    r = Renderer(grid, pixels_per_metre=100)
    assert 99 <= longest_black_run(r.draw(SceneView(grid))) <= 102
    r = Renderer(grid, pixels_per_metre=50)
    assert 49 <= longest_black_run(r.draw(SceneView(grid))) <= 52


def test_scale_bar_shrinks_on_a_small_image(room):
    # 1 m would be half of this 200-px image, so the bar is 0.5 m
    r = Renderer(room, pixels_per_metre=100)
    assert 49 <= longest_black_run(r.draw(SceneView(room))) <= 52


def test_bad_input_raises(room):
    r = Renderer(room, pixels_per_metre=100)
    path = GlobalPath.from_points([[0.3, 0.5], [1.0, 0.6]])
    with pytest.raises(ValueError, match="segment"):
        r.draw(SceneView(room, path=path, segment=1))
    with pytest.raises(ValueError, match="marker"):
        r.draw(SceneView(room, markers=((1.0, 0.5, "explosion"),)))
    other = GridMap.from_occupancy(np.zeros((5, 5), bool), 0.1)
    with pytest.raises(ValueError, match="grid"):
        r.draw(SceneView(other))
    with pytest.raises(ValueError, match="pixels_per_metre"):
        Renderer(room, pixels_per_metre=0)


def test_human_window_needs_pygame():
    if importlib.util.find_spec("pygame") is not None:
        pytest.skip("pygame is installed")
    with pytest.raises(DependencyNotInstalled, match=r"trax-gym\[render\]"):
        HumanWindow()


def test_human_window_needs_pygame_even_when_installed(monkeypatch):
    monkeypatch.setitem(sys.modules, "pygame", None)  # makes `import pygame` fail
    with pytest.raises(DependencyNotInstalled, match="pygame is not installed"):
        HumanWindow()


def test_a_map_with_origin_yaw_pi_is_drawn_north_up_in_the_world_frame():
    """map_server origin yaw π: the map's +x runs to the world's −x. The picture is the world
    (north up), so the wall at the map's far column end is on the image's *left*, and the
    whole image is the unturned map's image turned half a turn."""
    occ = np.zeros((40, 60), bool)  # 3 m along the map's x, 2 m along its y
    occ[:, 55:] = True  # a wall at the map's far x end
    occ[30:, :10] = True  # a block at the map's near x end, top rows
    plain = GridMap.from_occupancy(occ, 0.05)
    turned = GridMap.from_occupancy(occ, 0.05, origin=(3.0, 2.0, math.pi))
    a = Renderer(plain, pixels_per_metre=40).draw(SceneView(plain))
    r = Renderer(turned, pixels_per_metre=40)
    b = r.draw(SceneView(turned))
    assert b.shape == a.shape == (80, 120, 3)
    assert r.corner == pytest.approx((0.0, 0.0))  # the box the turned map covers in the world
    # the wall (map x ≥ 2.75 m) is at world x ≤ 0.25 m: the left of the picture
    assert pixel(b, r, (0.1, 1.5)) == OCCUPIED_RGB
    assert pixel(b, r, (2.9, 1.5)) == FREE_RGB
    assert (b[5:40, :8] == OCCUPIED_RGB).all() and (b[5:40, -8:] == FREE_RGB).all()
    # the block (map x < 0.5 m, map y ≥ 1.5 m) is at world x > 2.5 m, y < 0.5 m: bottom right
    assert pixel(b, r, (2.8, 0.2)) == OCCUPIED_RGB
    assert pixel(b, r, (2.8, 1.8)) == FREE_RGB
    # away from the scale bars (bottom left in both), the plain picture turned half a turn
    half = np.rot90(a, 2)
    np.testing.assert_array_equal(b[:40, :60], half[:40, :60])
    np.testing.assert_array_equal(b[40:, 60:], half[40:, 60:])
    # every world point lands on the colour of the cell the map says is there
    for world in [(1.0, 1.2), (1.5, 1.0), (2.6, 1.95), (0.05, 1.9), (2.7, 0.3)]:
        want = OCCUPIED_RGB if turned.is_occupied(np.array(world)) else FREE_RGB
        assert pixel(b, r, world) == want, world


@pytest.mark.parametrize("quarter", [0, 1, 2, 3])
def test_right_angle_yaws_draw_as_the_general_rotation_does(quarter):
    """The turned-and-scaled cell image (yaw k·90°) equals looking each pixel up through the
    origin pose (what any other yaw does), pixel for pixel."""
    occ = np.random.default_rng(quarter).random((37, 53)) < 0.3
    yaw = quarter * math.pi / 2
    exact = GridMap.from_occupancy(occ, 0.05, origin=(1.0, 2.0, yaw))
    nudged = GridMap.from_occupancy(occ, 0.05, origin=(1.0, 2.0, yaw + 2e-9))  # general path
    a = Renderer(exact, pixels_per_metre=40).draw(SceneView(exact))
    b = Renderer(nudged, pixels_per_metre=40).draw(SceneView(nudged))
    assert a.shape == b.shape == ((106, 74, 3) if quarter % 2 else (74, 106, 3))
    np.testing.assert_array_equal(a, b)
