"""Read and write the ROS map_server format: a YAML file beside a PGM or PNG image.

Every field of the YAML is honoured:

- ``image``: path of the image, relative to the YAML file (or absolute);
- ``resolution`` [m/pixel] > 0;
- ``origin`` [x, y, yaw] of the lower-left pixel, yaw counter-clockwise [rad];
- ``negate``: 0 or 1 — whether white/black free/occupied semantics are reversed;
- ``occupied_thresh``, ``free_thresh``: 0 ≤ free_thresh < occupied_thresh ≤ 1;
- ``mode`` (optional): ``trinary`` (default), ``scale`` or ``raw``.

Per map_server, the occupancy probability of a pixel of value v (mean of the colour channels;
alpha ignored) is ``p = (255 − v)/255``, or ``v/255`` when negated. ``trinary`` and ``scale`` then
mark p > occupied_thresh occupied and p < free_thresh free, the rest unknown; ``raw`` takes v as
the occupancy in percent: v < 100·free_thresh free, 100·occupied_thresh ≤ v ≤ 100 occupied, any
other value (e.g. 255) unknown. Images are read with Pillow (8- and 16-bit PGM P2/P5, PNG of
any mode, 1-bit included: its pixels read as 0 and 255).

Limits, checked before decoding: the image file at most :data:`MAX_IMAGE_BYTES`, its header's
width × height at most :data:`~trax_gym.maps.grid_map.MAX_MAP_CELLS`.
"""

from __future__ import annotations

import math
import re
import warnings
from pathlib import Path

import numpy as np
from PIL import Image

from trax_gym.config import ConfigError, load_yaml, reject_unknown, save_yaml
from trax_gym.maps.grid_map import FREE, MAX_MAP_CELLS, OCCUPIED, UNKNOWN, GridMap

MAX_IMAGE_BYTES = 64 * 1024 * 1024
"""Largest map image file read [bytes] (a 4096² 16-bit PGM is 32 MiB)."""

_FIELDS = ("image", "resolution", "origin", "negate", "occupied_thresh", "free_thresh", "mode")
_REQUIRED = ("image", "resolution", "origin", "occupied_thresh", "free_thresh")


def load_map(path: str | Path) -> GridMap:
    """Load a map_server map from its YAML file; errors name the file, field and value."""
    path = Path(path)
    meta = load_yaml(path)
    src = str(path)
    try:
        reject_unknown(meta.keys(), _FIELDS, "")
        for key in _REQUIRED:
            if key not in meta:
                raise ConfigError("missing required key", field=key)
        resolution = _number(meta, "resolution")
        if resolution <= 0:
            raise ConfigError("must be > 0", field="resolution", value=meta["resolution"])
        origin = meta["origin"]
        if (
            not isinstance(origin, (list, tuple))
            or len(origin) != 3
            or not all(_is_number(v) and math.isfinite(v) for v in origin)
        ):
            raise ConfigError(
                "must be three finite numbers [x, y, yaw]", field="origin", value=origin
            )
        negate = meta.get("negate", 0)
        if negate not in (0, 1, True, False):
            raise ConfigError("must be 0 or 1", field="negate", value=negate)
        occ_t = _number(meta, "occupied_thresh")
        free_t = _number(meta, "free_thresh")
        if not 0.0 <= free_t < occ_t <= 1.0:
            raise ConfigError(
                "thresholds must satisfy 0 <= free_thresh < occupied_thresh <= 1",
                field="free_thresh, occupied_thresh",
                value=[free_t, occ_t],
            )
        mode = meta.get("mode", "trinary")
        if mode not in ("trinary", "scale", "raw"):
            raise ConfigError("must be 'trinary', 'scale' or 'raw'", field="mode", value=mode)
        image_name = meta["image"]
        if not isinstance(image_name, str) or not image_name:
            raise ConfigError("must be a file name", field="image", value=image_name)
        image_path = (
            Path(image_name) if Path(image_name).is_absolute() else path.parent / image_name
        )
        if not image_path.is_file():
            raise ConfigError("image file not found", field="image", value=str(image_path))
        pixels = _read_image(image_path)
    except ConfigError as exc:
        raise exc.located(source=src) from None

    if pixels.dtype == np.uint8:  # each of the 256 values classified once, then looked up
        table = _classify(np.arange(256.0), bool(negate), occ_t, free_t, mode)
        cells = _look_up(table, pixels)
    else:
        cells = _classify(pixels, bool(negate), occ_t, free_t, mode)
    x, y, yaw = (float(v) for v in origin)
    return GridMap(cells[::-1], resolution, (x, y, yaw), name=path.stem)


def save_map(grid: GridMap, path: str | Path, *, image_format: str = "pgm") -> Path:
    """Write ``grid`` as map_server YAML plus a trinary image (free 254, occupied 0, unknown 205).

    Returns the image path. ``load_map`` reads the result back equal to ``grid``.
    """
    path = Path(path)
    if image_format not in ("pgm", "png"):
        raise ConfigError("must be 'pgm' or 'png'", field="image_format", value=image_format)
    image_path = path.with_suffix(f".{image_format}")
    values = np.full(grid.shape, 205, dtype=np.uint8)
    values[grid.cells == FREE] = 254
    values[grid.cells == OCCUPIED] = 0
    Image.fromarray(values[::-1]).save(image_path)
    meta = {
        "image": image_path.name,
        "resolution": grid.resolution,
        "origin": list(grid.origin),
        "negate": 0,
        "occupied_thresh": 0.65,
        "free_thresh": 0.196,
        "mode": "trinary",
    }
    save_yaml(meta, path)
    return image_path


def _is_number(v: object) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool)


def _number(meta: dict, key: str) -> float:
    value = meta[key]
    if not _is_number(value) or not math.isfinite(value):
        raise ConfigError("must be a finite number", field=key, value=value)
    return float(value)


def _read_image(image_path: Path) -> np.ndarray:
    """Pixel values [rows, cols] as float in 0..255 (mean of colour channels), top row first;
    a grey 8-bit image's as they are (uint8), which classify as the same floats would.

    The file size and the header's pixel count are checked against the limits before decoding.
    """
    size = image_path.stat().st_size
    if size > MAX_IMAGE_BYTES:
        raise ConfigError(
            f"image file is {size} bytes, over the limit of {MAX_IMAGE_BYTES} bytes",
            field="image",
            value=str(image_path),
        )
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", Image.DecompressionBombWarning)
            img = Image.open(image_path)
        with img:
            width, height = img.size
            if width * height > MAX_MAP_CELLS:
                raise _too_many_pixels(image_path, width * height, f"{width}x{height} = ")
            img.load()
            if img.mode in ("I;16", "I;16B", "I;16L", "I"):
                arr = np.asarray(img, dtype=float)
                peak = 65535.0 if arr.max(initial=0) > 255 else 255.0
                return arr * (255.0 / peak)
            if img.mode in ("RGBA", "LA", "PA", "P"):  # a palette may carry transparency
                with_alpha = img.convert("RGBA" if img.mode != "LA" else "LA")
                arr = np.asarray(with_alpha, dtype=float)[..., :-1]
            elif img.mode == "L":
                arr = np.asarray(img, dtype=np.uint8)
            elif img.mode in ("1", "F", "CMYK", "YCbCr", "LAB", "HSV", "RGBX"):
                # 1-bit (bools, else 0/1) to grey 0..255; the rest to RGB
                arr = np.asarray(img.convert("L" if img.mode == "1" else "RGB"), dtype=float)
            else:
                arr = np.asarray(img, dtype=float)
    except Image.DecompressionBombError as exc:  # over Pillow's own limit, seen in Image.open
        count = re.search(r"\((\d+) pixels\)", str(exc))
        raise _too_many_pixels(image_path, int(count[1]) if count else None) from None
    except (OSError, ValueError, SyntaxError, EOFError) as exc:
        if isinstance(exc, ConfigError):
            raise
        raise ConfigError(
            f"cannot read image: {exc}", field="image", value=str(image_path)
        ) from None
    if arr.ndim == 3:
        arr = arr.mean(axis=-1)
    if arr.ndim != 2 or arr.size == 0:
        raise ConfigError(
            "image must be a non-empty 2-D picture", field="image", value=str(image_path)
        )
    return arr


def _too_many_pixels(image_path: Path, pixels: int | None, size: str = "") -> ConfigError:
    got = f"{size}{pixels} pixels" if pixels else "more pixels than Pillow opens"
    return ConfigError(
        f"image has {got}, over the limit of {MAX_MAP_CELLS} map cells",
        field="image",
        value=str(image_path),
    )


def _look_up(table: np.ndarray, pixels: np.ndarray) -> np.ndarray:
    """``table[pixels]`` for uint8 pixels; by two range tests where the free and the occupied
    values each form one range (any monotone classification), several times faster."""
    cells = np.full(pixels.shape, UNKNOWN, dtype=np.int8)
    for value in (FREE, OCCUPIED):
        hits = np.flatnonzero(table == value)
        if hits.size == 0:
            continue
        lo, hi = int(hits[0]), int(hits[-1])
        if hi - lo + 1 != hits.size:
            return table[pixels]
        if lo == 0:
            cells[pixels <= hi] = value
        elif hi == 255:
            cells[pixels >= lo] = value
        else:
            cells[(pixels >= lo) & (pixels <= hi)] = value
    return cells


def _classify(
    pixels: np.ndarray, negate: bool, occ_t: float, free_t: float, mode: str
) -> np.ndarray:
    cells = np.full(pixels.shape, UNKNOWN, dtype=np.int8)
    if mode == "raw":
        value = np.rint(pixels)
        cells[value < 100 * free_t] = FREE
        cells[(value >= 100 * occ_t) & (value <= 100)] = OCCUPIED
        return cells
    p = pixels / 255.0 if negate else (255.0 - pixels) / 255.0
    cells[p > occ_t] = OCCUPIED
    cells[p < free_t] = FREE
    return cells
