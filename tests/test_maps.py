import math

import numpy as np
import pytest
import yaml
from PIL import Image

from trax_gym.config import ConfigError
from trax_gym.maps import FREE, OCCUPIED, UNKNOWN, GlobalPath, GridMap, load_map, save_map

ART = """
#####
#..?#
#...#
#####
"""


def test_ascii_art_rows_start_at_the_bottom():
    g = GridMap.from_ascii(ART, 0.5)
    assert g.shape == (4, 5)
    assert g.cells[2, 3] == UNKNOWN  # second line from the top = row 2 from the bottom
    assert g.cells[1, 1] == FREE and g.cells[0, 0] == OCCUPIED
    assert g.is_occupied(np.array([1.75, 1.25]))  # unknown counts as occupied
    assert not g.is_occupied(np.array([0.75, 0.75]))


def test_ascii_bad_character():
    with pytest.raises(ConfigError, match=r"line 2, column 2.*(got .x.)"):
        GridMap.from_ascii("###\n#x#\n###", 0.1)


def test_queries_are_vectorised_and_off_map_is_occupied():
    g = GridMap.from_ascii(ART, 0.5)
    pts = np.array([[[0.75, 0.75], [-1.0, 0.5]], [[1.25, 1.25], [2.4, 1.9]]])
    np.testing.assert_array_equal(g.is_occupied(pts), [[False, True], [False, True]])


def test_origin_with_yaw_is_honoured():
    g = GridMap.from_ascii(ART, 0.5, origin=(10.0, 5.0, math.pi / 2))
    # map x runs along world +y, map y along world −x
    centre_of_cell_1_1 = np.array([10.0 - 0.75, 5.0 + 0.75])
    assert not g.is_occupied(centre_of_cell_1_1)
    assert g.is_occupied(np.array([10.0 - 0.25, 5.0 + 0.25]))
    np.testing.assert_allclose(g.cell_centres()[1, 1], centre_of_cell_1_1)


def test_min_clearance_equals_the_vectorised_query(corridor):
    rng = np.random.default_rng(0)
    pts = rng.uniform([-1.0, -1.0], [21.0, 2.6], (500, 2))
    for chunk in np.split(pts, 50):
        assert corridor.min_clearance(chunk) == corridor.clearance(chunk).min()


def test_clearance_in_a_corridor(corridor):
    # free between y = 0.05 and 1.55; at the centre line the nearest wall edge is 0.75 m away
    c = corridor.clearance(np.array([[10.0, 0.775], [10.0, 0.075], [10.0, 0.0]]))
    assert c[0] == pytest.approx(0.75 - 0.025, abs=1e-9)
    assert c[1] == pytest.approx(0.025, abs=1e-9)
    assert c[2] == 0.0


@pytest.mark.parametrize("fmt", ["pgm", "png"])
def test_map_server_round_trip(tmp_path, fmt):
    g = GridMap.from_ascii(ART, 0.05, origin=(-1.0, 2.0, 0.1))
    save_map(g, tmp_path / "m.yaml", image_format=fmt)
    assert (tmp_path / f"m.{fmt}").is_file()
    assert load_map(tmp_path / "m.yaml") == g


def write_map(tmp_path, pixels, **meta):
    Image.fromarray(np.asarray(pixels, dtype=np.uint8)).save(tmp_path / "img.pgm")
    fields = {
        "image": "img.pgm",
        "resolution": 0.1,
        "origin": [0.0, 0.0, 0.0],
        "negate": 0,
        "occupied_thresh": 0.65,
        "free_thresh": 0.196,
    }
    fields.update(meta)
    (tmp_path / "map.yaml").write_text(yaml.safe_dump(fields))
    return tmp_path / "map.yaml"


def test_thresholds_and_negate_are_honoured(tmp_path):
    # p = (255 - v)/255: v=0 → 1 (occupied), 128 → 0.498 (unknown), 254 → 0.004 (free)
    pixels = [[0, 128, 254]]
    g = load_map(write_map(tmp_path, pixels))
    np.testing.assert_array_equal(g.cells[0], [OCCUPIED, UNKNOWN, FREE])
    g = load_map(write_map(tmp_path, pixels, negate=1))
    np.testing.assert_array_equal(g.cells[0], [FREE, UNKNOWN, OCCUPIED])
    g = load_map(write_map(tmp_path, pixels, occupied_thresh=0.4))
    np.testing.assert_array_equal(g.cells[0], [OCCUPIED, OCCUPIED, FREE])


def test_image_rows_are_flipped(tmp_path):
    g = load_map(write_map(tmp_path, [[0, 0], [254, 254]]))  # top row occupied
    np.testing.assert_array_equal(g.cells[1], [OCCUPIED, OCCUPIED])
    np.testing.assert_array_equal(g.cells[0], [FREE, FREE])


def test_raw_mode(tmp_path):
    g = load_map(write_map(tmp_path, [[0, 100, 255, 50]], mode="raw"))
    np.testing.assert_array_equal(g.cells[0], [FREE, OCCUPIED, UNKNOWN, UNKNOWN])


@pytest.mark.parametrize(
    ("meta", "field", "value"),
    [
        ({"image": "missing.pgm"}, "image", "missing.pgm"),
        ({"resolution": -0.05}, "resolution", "-0.05"),
        ({"occupied_thresh": 0.1, "free_thresh": 0.5}, "free_thresh, occupied_thresh", "0.5, 0.1"),
        ({"origin": [0, 0]}, "origin", "[0, 0]"),
        ({"negate": 2}, "negate", "2"),
        ({"colour": "red"}, "colour", ""),
    ],
)
def test_bad_map_yaml_names_file_field_and_value(tmp_path, meta, field, value):
    path = write_map(tmp_path, [[0, 254]], **meta)
    with pytest.raises(ConfigError) as err:
        load_map(path)
    msg = str(err.value)
    assert str(path) in msg and f"field '{field}'" in msg and value in msg


def test_missing_map_file(tmp_path):
    with pytest.raises(ConfigError, match=r"nowhere.yaml: file not found"):
        load_map(tmp_path / "nowhere.yaml")


def test_path_theta_ref_and_lengths():
    path = GlobalPath.from_points([[0, 0], [3, 0], [3, 4]], radius=0.3)
    np.testing.assert_allclose(path.theta_ref, [0.0, math.pi / 2])
    np.testing.assert_allclose(path.segment_lengths, [3.0, 4.0])
    along, dl = path.segment_coordinates(np.array([[1.0, 0.5], [1.0, -0.2]]), 0)
    np.testing.assert_allclose(along, [1.0, 1.0])
    np.testing.assert_allclose(dl, [0.5, -0.2])  # Δl > 0 left of the segment


def test_path_yaml_round_trip_and_errors(tmp_path):
    path = GlobalPath.from_points([[0, 0], [3, 0], [3, 4]], radius=[0.3, 0.4, 0.5])
    path.to_yaml(tmp_path / "p.yaml")
    assert GlobalPath.from_yaml(tmp_path / "p.yaml") == path
    (tmp_path / "one.yaml").write_text("checkpoints:\n  - [0, 0, 0.3]\n")
    with pytest.raises(
        ConfigError, match=r"one.yaml: field 'checkpoints': a path needs at least two"
    ):
        GlobalPath.from_yaml(tmp_path / "one.yaml")
    (tmp_path / "neg.yaml").write_text(
        "checkpoints:\n  - [0, 0, 0.3]\n  - {x: 1, y: 0, radius: -1}\n"
    )
    with pytest.raises(ConfigError, match=r"checkpoints\[1\].radius': must be > 0 \(got -1.0\)"):
        GlobalPath.from_yaml(tmp_path / "neg.yaml")
    (tmp_path / "key.yaml").write_text("checkpoints:\n  - [0, 0, 0.3]\n  - {x: 1, y: 0, r: 1}\n")
    with pytest.raises(
        ConfigError, match=r"checkpoints\[1\].r': unknown key; known keys: \['radius'"
    ):
        GlobalPath.from_yaml(tmp_path / "key.yaml")
