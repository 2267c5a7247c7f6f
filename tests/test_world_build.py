"""What a world is built from, once per map: the clearance field, the map's cells, the walls.

The compiled clearance field against scipy's distance transform; the 8-bit map load against the
float classification of every pixel; the walls' cells (occupied, and free pockets no chair fits
in) and their boxes, and contacts with thin walls, specks and a real map's walls.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from conftest import room
from PIL import Image
from scipy import ndimage

from trax_gym.chair import SimChair
from trax_gym.maps import GridMap, load_map
from trax_gym.maps.grid_map import clearance_kernel
from trax_gym.maps.map_server import _classify, _look_up
from trax_gym.resources import data_dir
from trax_gym.sim.world import hold_radius, merge_rectangles, wall_cells, wall_quads


def scipy_clearance(occupied: np.ndarray, resolution: float) -> np.ndarray:
    """The clearance field as GridMap made it before (scipy's EDT, the edge occupied)."""
    padded = np.pad(~occupied, 1, constant_values=False)
    edt = ndimage.distance_transform_edt(padded)[1:-1, 1:-1]
    return np.where(occupied, 0.0, (edt - 0.5) * resolution)


def test_the_compiled_clearance_field_is_scipys_to_the_bit():
    rng = np.random.default_rng(7)
    for _ in range(40):
        shape = tuple(rng.integers(1, 60, size=2))
        occupied = rng.random(shape) < rng.uniform(0.0, 0.6)
        np.testing.assert_array_equal(
            clearance_kernel(occupied, 0.05), scipy_clearance(occupied, 0.05)
        )
    real = load_map(data_dir("maps") / "real" / "nav2_depot" / "map.yaml")
    np.testing.assert_array_equal(real.clearance_field, scipy_clearance(real.occupied, 0.05))
    # Closed form: a free cell k cells from the only wall (the map's edge) is k − 1/2 cells clear.
    free = np.zeros((1, 9), dtype=bool)
    np.testing.assert_array_equal(clearance_kernel(free, 1.0)[0], [0.5] * 9)


@pytest.mark.parametrize(
    "negate, mode, occupied_thresh, free_thresh",
    [(0, "trinary", 0.65, 0.196), (1, "trinary", 0.65, 0.196), (0, "scale", 0.5, 0.1),
     (0, "raw", 0.65, 0.25), (1, "raw", 0.9, 0.05)],
)  # fmt: skip
def test_8_bit_pixels_classify_as_their_float_values(negate, mode, occupied_thresh, free_thresh):
    pixels = np.arange(256, dtype=np.uint8).reshape(16, 16)
    table = _classify(np.arange(256.0), bool(negate), occupied_thresh, free_thresh, mode)
    np.testing.assert_array_equal(
        _look_up(table, pixels),
        _classify(pixels.astype(float), bool(negate), occupied_thresh, free_thresh, mode),
    )


def test_a_grey_map_loads_as_the_float_classification(tmp_path):
    values = np.random.default_rng(3).integers(0, 256, size=(30, 40)).astype(np.uint8)
    Image.fromarray(values).save(tmp_path / "m.pgm")
    (tmp_path / "m.yaml").write_text(
        "image: m.pgm\nresolution: 0.1\norigin: [0, 0, 0]\nnegate: 0\n"
        "occupied_thresh: 0.65\nfree_thresh: 0.196\n"
    )
    cells = load_map(tmp_path / "m.yaml").cells
    np.testing.assert_array_equal(
        cells, _classify(values.astype(float), False, 0.65, 0.196, "trinary")[::-1]
    )


def test_hold_radius_of_the_trax_footprint_is_half_its_width(trax):
    assert hold_radius(trax.geometry.corners) == pytest.approx(trax.geometry.width / 2, abs=1e-12)
    assert hold_radius(trax.geometry.corners[::-1]) == 0.0  # clockwise: nothing assumed


def _pockets() -> GridMap:
    """A room with a sealed-off pocket too small for any chair, one a chair fits in, a speck
    and a one-cell wall."""
    g = room(120, 80, 0.05)
    occ = np.array(g.occupied)
    occ[10:20, 10:20] = True  # a block with a 4 x 4 cell hole
    occ[13:17, 13:17] = False
    occ[30:70, 60] = True  # a wall one cell thick ...
    occ[30, 60:100] = True  # ... and another, sealing off a 0.95 m x 1.95 m room
    occ[69, 60:119] = True
    occ[50, 30] = True  # a speck
    return GridMap.from_occupancy(occ, 0.05)


def test_wall_cells_fill_only_pockets_no_chair_fits_in(trax):
    g = _pockets()
    cells = wall_cells(g, hold_radius(trax.geometry.corners))
    filled = cells & ~g.occupied
    assert filled[13:17, 13:17].all()  # the small hole
    assert filled.sum() == 16
    # The room a chair fits in, the speck and the thin walls stay as they are.
    assert not cells[40:60, 70:110].any() and cells[50, 30] and cells[30:70, 60].all()
    # A chair of no width fits anywhere: nothing is filled.
    assert np.array_equal(wall_cells(g, 0.0), g.occupied)


def test_wall_boxes_cover_exactly_the_wall_cells(trax):
    g = load_map(data_dir("maps") / "real" / "nav2_depot" / "map.yaml")
    radius = hold_radius(trax.geometry.corners)
    cells = wall_cells(g, radius)
    cover = np.zeros(g.shape, dtype=int)
    for r0, r1, c0, c1 in merge_rectangles(cells):
        cover[r0:r1, c0:c1] += 1
    np.testing.assert_array_equal(cover, cells.astype(int))
    quads = wall_quads(g, radius)
    assert quads is wall_quads(g, radius)  # made once per map
    assert len(quads) - 4 == len(merge_rectangles(cells)) < len(merge_rectangles(g.occupied))
    # Free pockets are filled only where no chair fits: each filled region's clearance is low.
    labels, n = ndimage.label(cells & ~g.occupied)
    assert n > 0
    best = ndimage.maximum(g.clearance_field, labels, np.arange(1, n + 1))
    assert np.max(best) < radius - math.sqrt(0.5) * g.resolution
    # ... and all of them: the regions scipy labels (4-connected) with too little clearance.
    labels, n = ndimage.label(~g.occupied)
    best = ndimage.maximum(g.clearance_field, labels, np.arange(1, n + 1))
    low = np.concatenate(([False], np.asarray(best) < radius - math.sqrt(0.5) * g.resolution))
    np.testing.assert_array_equal(cells, g.occupied | low[labels])


def _drive_until_contact(chair: SimChair, u2: float = 0.0, periods: int = 200):
    for _ in range(periods):
        chair.step(0.15, u2)
        if chair.truth().contacts:
            return chair.truth().contacts
    return ()


@pytest.mark.parametrize(
    "pose, where",
    [((1.0, 2.52, 0.0), (3.0, 2.52)), ((4.8, 0.4, math.pi / 2), (4.8, 1.5))],
)  # fmt: skip
def test_the_chair_stops_at_a_speck_and_at_a_one_cell_wall(ideal, pose, where):
    occ = np.array(room(120, 80, 0.05).occupied)
    occ[50, 60] = True  # a speck: the cell (3.00–3.05, 2.50–2.55)
    occ[30, 80:116] = True  # a wall 5 cm thick along y = 1.50–1.55, x = 4.0–5.8
    g = GridMap.from_occupancy(occ, 0.05)
    chair = SimChair(g, ideal, start_pose=pose)
    chair.reset(seed=0)
    contacts = _drive_until_contact(chair)
    assert contacts and {c.other for c in contacts} == {"wall"}
    first = contacts[0]
    assert math.hypot(first.x - where[0], first.y - where[1]) < ideal.geometry.width
    # It never passes through: 2 s more against it, the footprint stays out of the cells.
    for _ in range(20):
        chair.step(0.15, 0.0)
    assert not g.is_occupied(_footprint(chair, ideal)).any()


def _footprint(chair: SimChair, profile) -> np.ndarray:
    x, y, th = chair.truth().pose
    c, s = math.cos(th), math.sin(th)
    body = profile.geometry.corners * 0.98  # just inside the outline
    return np.column_stack(
        (x + c * body[:, 0] - s * body[:, 1], y + s * body[:, 0] + c * body[:, 1])
    )


def test_the_chair_hits_a_real_maps_wall_where_the_map_has_it(trax):
    g = load_map(data_dir("maps") / "real" / "nav2_depot" / "map.yaml")
    chair = SimChair(g, trax, start_pose=(2.0, 5.4, math.pi / 2))  # RealDepot's start, turned
    chair.reset(seed=0)
    contacts = _drive_until_contact(chair, periods=400)
    assert contacts, "drove into the hall's wall"
    # The contact is on an occupied cell's edge: within half a cell of one.
    first = contacts[0]
    ring = [(first.x + dx, first.y + dy) for dx in (-0.03, 0, 0.03) for dy in (-0.03, 0, 0.03)]
    assert g.is_occupied(np.array(ring)).any()
    assert g.clearance(np.array([[first.x, first.y]]))[0] <= g.resolution
