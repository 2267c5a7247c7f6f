"""Top-down rendering of a scene to an RGB image (Pillow only, works headless).

Everything handed to this module is in world metres; the conversion to pixels happens here and
nowhere else. The image is drawn north-up in the *world* frame: pixel columns grow along the
world's x axis and its y axis points up the image (image row 0 is at the top). A map whose
origin has a yaw (map_server's third ``origin`` value) is drawn turned by that yaw, inside the
axis-aligned box of its four corners (:func:`world_bounds`); the parts of that box off the map
are drawn as unknown. So the picture of a map with origin yaw π is the world as the chair
drives it, not the grid's rows and columns.

The grid (and the global path with it, while the same path object is drawn) is rasterised once
and cached; each frame copies that background and draws only the overlays on it, which keeps a
900-pixel frame within a few milliseconds, fast enough for video.

Pixel coordinates from :meth:`Renderer.to_pixels` are continuous ``(col, row)`` [px]: pixel
``(c, r)`` of the image covers ``[c, c + 1) × [r, r + 1)``, so the lower left corner of the
map's box (for a map without yaw its origin) is at ``(0, H)``, the bottom-left corner of the
bottom-left pixel.

:class:`HumanWindow` shows frames in a pygame window; pygame is optional
(``pip install "trax-gym[render]"``) and imported only when a window is opened.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cache
from pathlib import Path
from typing import Any

import numpy as np
from gymnasium.error import DependencyNotInstalled
from PIL import Image, ImageDraw, ImageFont

from trax_gym.maps.grid_map import FREE, OCCUPIED, GridMap
from trax_gym.maps.path import GlobalPath

RGB = tuple[int, int, int]

# -- colours (RGB) ------------------------------------------------------------------------------
FREE_RGB: RGB = (248, 248, 246)
OCCUPIED_RGB: RGB = (64, 64, 64)
UNKNOWN_RGB: RGB = (150, 150, 150)
PATH_RGB: RGB = (40, 90, 220)
CHECKPOINT_RGB: RGB = (110, 150, 235)
OBSTACLE_RGB: RGB = (245, 150, 40)
OUTLINE_RGB: RGB = (30, 30, 30)
RAY_RGBA = (255, 40, 40, 56)  # blended, so the map and path show through the rays
HIT_RGB: RGB = (220, 20, 20)
FOOTPRINT_RGB: RGB = (60, 180, 75)
FRONT_RGB: RGB = (10, 70, 20)
COLLISION_RGB: RGB = (230, 0, 0)
STOP_RGB: RGB = (220, 0, 220)
GOAL_RGB: RGB = (0, 160, 60)
TEXT_RGB: RGB = (0, 0, 0)
LABEL_BOX_RGB: RGB = (255, 255, 255)

# -- sizes [px] ---------------------------------------------------------------------------------
_PATH_PX = 2
_SEGMENT_PX = 5
_TRACE_PX = 2
_FRONT_PX = 3
_MARGIN_PX = 6
_MIN_BAR_PX = 30  # a 1 m scale bar unless 1 m is shorter than this or over a third of the width

MARKER_KINDS = ("collision", "stop", "goal")


@cache
def _font() -> ImageFont.ImageFont | ImageFont.FreeTypeFont:
    """Pillow's default font at 13 px (its bitmap font without FreeType), loaded once."""
    return ImageFont.load_default(size=13)


def world_bounds(grid: GridMap) -> tuple[float, float, float, float]:
    """(x min, y min, x max, y max) [m]: the axis-aligned world box around the map's four
    corners (the map itself for an origin yaw of 0; turned for any other yaw)."""
    width, height = grid.size
    corners = grid.to_world(np.array([[0.0, 0.0], [width, 0.0], [width, height], [0.0, height]]))
    # a right-angle yaw gives corners off by rounding (cos π/2 ≈ 6e-17): snap to the cell size
    lo = corners.min(axis=0)
    hi = corners.max(axis=0)
    tidy = 1e-9 * max(1.0, float(np.abs(corners).max()))
    lo, hi = np.round(lo / tidy) * tidy, np.round(hi / tidy) * tidy
    return float(lo[0]), float(lo[1]), float(hi[0]), float(hi[1])


@dataclass(frozen=True)
class SceneView:
    """Everything to draw, in world metres.

    ``footprint`` [k, 2] world polygon of the chair now, vertices counter-clockwise from the rear
    right: [rear-right, front-right, front-left, rear-left, ...] (edge 1→2 is the front);
    ``laser_origin`` (x, y) [m] of the scanner; ``laser_points`` [n, 2] world end points of the
    beams; ``laser_hits`` [n] bool, True where the beam returned (< max range), None for all;
    ``obstacles`` world polygons [k, 2] (circles given as polygons), filled; ``outlines`` pairs
    of a world polygon [k, 2] and its outline's RGB colour (e.g. the obstacles drawn at reset,
    one set per episode); ``traces`` pairs of a world trail [t, 2] and its RGB colour;
    ``markers`` (x [m], y [m], kind) with kind in {"collision", "stop", "goal"}; ``title`` text
    at the top left; ``segment`` index of the path segment to highlight.
    """

    grid: GridMap
    path: GlobalPath | None = None
    footprint: np.ndarray | None = None
    laser_origin: tuple[float, float] | None = None
    laser_points: np.ndarray | None = None
    laser_hits: np.ndarray | None = None
    obstacles: tuple[np.ndarray, ...] = ()
    outlines: tuple[tuple[np.ndarray, tuple[int, int, int]], ...] = ()
    traces: tuple[tuple[np.ndarray, tuple[int, int, int]], ...] = ()
    markers: tuple[tuple[float, float, str], ...] = ()
    title: str = ""
    segment: int | None = None


class Renderer:
    """Draws :class:`SceneView` s of one grid map to RGB arrays [H, W, 3] uint8.

    ``pixels_per_metre`` [px/m] sets the scale; if None it is chosen so that the longer side of
    the map's world box (:func:`world_bounds`) is ``max_pixels`` [px]. The image is
    ``round(width·ppm)`` × ``round(height·ppm)`` pixels for a box of width × height [m]
    (for a map without origin yaw, the map's own size).
    """

    def __init__(
        self,
        grid: GridMap,
        *,
        pixels_per_metre: float | None = None,
        max_pixels: int = 900,
    ):
        x0, y0, x1, y1 = world_bounds(grid)
        width_m, height_m = x1 - x0, y1 - y0
        if pixels_per_metre is None:
            if max_pixels < 1:
                raise ValueError(f"max_pixels must be >= 1, got {max_pixels}")
            pixels_per_metre = max_pixels / max(width_m, height_m)
        if not (math.isfinite(pixels_per_metre) and pixels_per_metre > 0):
            raise ValueError(f"pixels_per_metre must be finite and > 0, got {pixels_per_metre}")
        self.grid = grid
        self.corner = (x0, y0)
        """World (x, y) [m] of the image's lower left corner."""
        self.pixels_per_metre = float(pixels_per_metre)
        self.width = max(1, round(width_m * self.pixels_per_metre))
        self.height = max(1, round(height_m * self.pixels_per_metre))
        self._grid_image = self._rasterise_grid()
        self._base_path: GlobalPath | None = None
        self._base = self._compose_base(None)

    # -- coordinates ----------------------------------------------------------------------------

    @property
    def shape(self) -> tuple[int, int, int]:
        """Shape (H, W, 3) of the frames :meth:`draw` returns [px]."""
        return self.height, self.width, 3

    def to_pixels(self, world_xy: np.ndarray) -> np.ndarray:
        """World points [..., 2] [m] → continuous pixel coordinates (col, row) [..., 2] [px].

        Pixel (c, r) covers [c, c+1) × [r, r+1); the lower left corner of the map's world box
        (:attr:`corner`) maps to (0, H), so ``floor`` of the result indexes the image as
        ``frame[row, col]``. North up: +x to the right, +y up, whatever the map's origin yaw.
        """
        p = np.asarray(world_xy, dtype=float)
        ppm = self.pixels_per_metre
        return np.stack(
            ((p[..., 0] - self.corner[0]) * ppm, self.height - (p[..., 1] - self.corner[1]) * ppm),
            -1,
        )

    def _xy(self, world_xy: np.ndarray) -> list[tuple[float, float]]:
        """World points [k, 2] [m] → Pillow vertex list (Pillow puts integers at pixel centres)."""
        p = self.to_pixels(np.asarray(world_xy, dtype=float).reshape(-1, 2)) - 0.5
        return [(float(c), float(r)) for c, r in p]

    # -- cached background ----------------------------------------------------------------------

    def _rasterise_grid(self) -> Image.Image:
        """The grid as an image at the render scale: each pixel the colour of the cell under
        its centre (nearest), found through the map's origin pose; off the map, unknown. For a
        yaw of a multiple of 90° (0 included) the cell image is turned and scaled instead."""
        cells = self.grid.cells
        colours = np.empty((3, 3), dtype=np.uint8)  # by code: FREE, OCCUPIED, anything else
        colours[:] = FREE_RGB, OCCUPIED_RGB, UNKNOWN_RGB
        code = np.full(cells.shape, 2, dtype=np.int8)
        code[cells == FREE] = 0
        code[cells == OCCUPIED] = 1
        quarter = self.grid.origin[2] / (math.pi / 2)
        if abs(quarter - round(quarter)) < 1e-9:  # a right-angle yaw: turn the cells, then scale
            small = np.rot90(colours[code[::-1]], round(quarter) % 4)  # row 0 (bottom) down
            image = Image.fromarray(np.ascontiguousarray(small))
            return image.resize((self.width, self.height), Image.Resampling.NEAREST)
        ppm = self.pixels_per_metre
        xs = self.corner[0] + (np.arange(self.width) + 0.5) / ppm
        ys = self.corner[1] + (self.height - np.arange(self.height) - 0.5) / ppm
        img = np.empty((self.height, self.width, 3), dtype=np.uint8)
        for start in range(0, self.height, 256):  # in bands of rows: bounded memory on big maps
            band = ys[start : start + 256]
            pts = np.stack(np.broadcast_arrays(xs[None, :], band[:, None]), -1)
            row, col, inside = self.grid.cell_index(pts)
            pick = np.full(inside.shape, 2, dtype=np.int8)
            pick[inside] = code[row[inside], col[inside]]
            img[start : start + len(band)] = colours[pick]
        return Image.fromarray(img)

    def _compose_base(self, path: GlobalPath | None) -> Image.Image:
        """Grid + path + scale bar, the part of a frame that does not change within an episode."""
        base = self._grid_image.copy()
        draw = ImageDraw.Draw(base)
        if path is not None:
            self._draw_path(draw, path)
        self._draw_scale_bar(draw)
        self._base_path = path
        return base

    def _background(self, path: GlobalPath | None) -> Image.Image:
        if path is not self._base_path and path != self._base_path:
            self._base = self._compose_base(path)
        return self._base

    def _draw_path(self, draw: ImageDraw.ImageDraw, path: GlobalPath) -> None:
        ppm = self.pixels_per_metre
        centres = self._xy(path.points)
        for (c, r), radius in zip(centres, path.radii):
            rp = float(radius) * ppm
            draw.ellipse((c - rp, r - rp, c + rp, r + rp), outline=CHECKPOINT_RGB, width=1)
        draw.line(centres, fill=PATH_RGB, width=_PATH_PX, joint="curve")
        for c, r in centres:
            draw.ellipse((c - 2, r - 2, c + 2, r + 2), fill=PATH_RGB)

    def _draw_scale_bar(self, draw: ImageDraw.ImageDraw) -> None:
        """A bar of a round length (1 m unless that is too short or too long) at bottom left."""
        ppm = self.pixels_per_metre
        nice = [m * 10.0**e for e in range(-2, 5) for m in (1.0, 2.0, 5.0)]  # [m]
        fits = [n for n in nice if _MIN_BAR_PX <= n * ppm <= max(self.width / 3, _MIN_BAR_PX)]
        # 1 m if it fits, else the fitting length nearest 1 m (1 m anyway if none fits)
        length_m = min(fits, key=lambda n: abs(math.log(n)), default=1.0)
        bar = length_m * ppm
        label = f"{length_m:g} m"
        font = _font()
        tl, tt, tr, tb = draw.textbbox((0, 0), label, font=font)
        x0 = _MARGIN_PX
        y_bar = self.height - _MARGIN_PX - 3
        box = (x0 - 3, y_bar - (tb - tt) - 8, x0 + max(bar, tr - tl) + 3, self.height - 3)
        draw.rectangle(box, fill=LABEL_BOX_RGB, outline=OUTLINE_RGB)
        draw.line([(x0, y_bar), (x0 + bar, y_bar)], fill=TEXT_RGB, width=3)
        for x in (x0, x0 + bar):
            draw.line([(x, y_bar - 4), (x, y_bar + 2)], fill=TEXT_RGB, width=1)
        draw.text((x0 + 2 - tl, y_bar - (tb - tt) - 5 - tt), label, fill=TEXT_RGB, font=font)

    # -- frames ---------------------------------------------------------------------------------

    def draw(self, view: SceneView) -> np.ndarray:
        """The scene as an RGB array [H, W, 3] uint8 (a new, writable array per call)."""
        if view.grid is not self.grid and view.grid != self.grid:
            raise ValueError("view.grid is not the grid this Renderer was made for")
        image = self._background(view.path).copy()
        draw = ImageDraw.Draw(image)

        if view.segment is not None:
            if view.path is None:
                raise ValueError("SceneView.segment is set but SceneView.path is None")
            if not 0 <= view.segment < view.path.n_segments:
                raise ValueError(
                    f"segment {view.segment} out of range for a path of "
                    f"{view.path.n_segments} segments"
                )
            ends = view.path.points[view.segment : view.segment + 2]
            draw.line(self._xy(ends), fill=PATH_RGB, width=_SEGMENT_PX)

        for polygon in view.obstacles:
            draw.polygon(self._xy(polygon), fill=OBSTACLE_RGB, outline=OUTLINE_RGB, width=1)

        for polygon, colour in view.outlines:
            draw.polygon(self._xy(polygon), outline=tuple(colour), width=2)

        self._draw_laser(draw, ImageDraw.Draw(image, "RGBA"), view)

        for trail, colour in view.traces:
            pts = self._xy(trail)
            if len(pts) >= 2:
                draw.line(pts, fill=tuple(colour), width=_TRACE_PX, joint="curve")

        if view.footprint is not None:
            pts = self._xy(view.footprint)
            draw.polygon(pts, fill=FOOTPRINT_RGB, outline=OUTLINE_RGB, width=1)
            if len(pts) >= 3:  # edge front-right → front-left marks the front
                draw.line(pts[1:3], fill=FRONT_RGB, width=_FRONT_PX)

        for x, y, kind in view.markers:
            self._draw_marker(draw, x, y, kind)

        if view.title:
            font = _font()
            x0, y0, x1, y1 = draw.textbbox((_MARGIN_PX, _MARGIN_PX - 2), view.title, font=font)
            draw.rectangle((x0 - 3, y0 - 2, x1 + 3, y1 + 2), fill=LABEL_BOX_RGB)
            draw.text((_MARGIN_PX, _MARGIN_PX - 2), view.title, fill=TEXT_RGB, font=font)

        return np.array(image)

    def _draw_laser(
        self, draw: ImageDraw.ImageDraw, blend: ImageDraw.ImageDraw, view: SceneView
    ) -> None:
        if view.laser_points is None:
            return
        ends = np.asarray(view.laser_points, dtype=float).reshape(-1, 2)
        if not len(ends):
            return
        end_px = self.to_pixels(ends) - 0.5
        if view.laser_origin is not None:
            o = self.to_pixels(np.asarray(view.laser_origin, dtype=float)) - 0.5
            # One polyline origin → end₀ → origin → end₁ → ...: every ray in a single call (each
            # is drawn out and back, so its effective opacity is 1 − (1 − α)², the same for all).
            fan = np.empty((2 * len(end_px) + 1, 2))
            fan[0::2] = o
            fan[1::2] = end_px
            blend.line(fan.ravel().tolist(), fill=RAY_RGBA, width=1)
        hits = end_px if view.laser_hits is None else end_px[np.asarray(view.laser_hits, bool)]
        if len(hits):
            # 3 × 3 px dots, all in one call.
            centre = np.rint(hits)
            offsets = np.array([(dc, dr) for dc in (-1, 0, 1) for dr in (-1, 0, 1)], dtype=float)
            dots = (centre[:, None, :] + offsets[None]).reshape(-1, 2)
            draw.point(dots.ravel().tolist(), fill=HIT_RGB)

    def _draw_marker(self, draw: ImageDraw.ImageDraw, x: float, y: float, kind: str) -> None:
        c, r = self._xy(np.array([x, y]))[0]
        s = float(np.clip(round(0.12 * self.pixels_per_metre), 4, 10))  # half size [px]
        _marker(draw, c, r, s, kind)

    def save_png(self, view: SceneView, path: str | Path) -> None:
        """Draw ``view`` and write it to ``path`` as a PNG file."""
        Image.fromarray(self.draw(view)).save(Path(path), format="PNG")


def _marker(draw: ImageDraw.ImageDraw, c: float, r: float, s: float, kind: str) -> None:
    """A marker of ``kind`` centred at pixel (c, r), half size ``s`` [px]."""
    if kind == "collision":
        draw.line([(c - s, r - s), (c + s, r + s)], fill=COLLISION_RGB, width=3)
        draw.line([(c - s, r + s), (c + s, r - s)], fill=COLLISION_RGB, width=3)
    elif kind == "stop":
        draw.rectangle((c - s, r - s, c + s, r + s), fill=STOP_RGB, outline=OUTLINE_RGB)
    elif kind == "goal":
        angles = np.pi / 2 + np.arange(10) * np.pi / 5
        radii = np.where(np.arange(10) % 2 == 0, 1.4 * s, 0.6 * s)
        star = [(c + float(k * np.cos(a)), r - float(k * np.sin(a))) for k, a in zip(radii, angles)]
        draw.polygon(star, fill=GOAL_RGB, outline=OUTLINE_RGB, width=1)
    else:
        raise ValueError(f"unknown marker kind {kind!r}; expected one of {MARKER_KINDS}")


def crop(grid: GridMap, centre, size: float) -> GridMap | None:
    """The part of ``grid`` in a square of side ``size`` [m] (in the map's frame) around world
    point ``centre``: its cells with the same resolution and origin yaw, the origin moved to
    the part's corner; None if the square misses the map."""
    q = grid.to_map_frame(np.asarray(centre, dtype=float)) / grid.resolution
    half = 0.5 * size / grid.resolution
    rows, cols = grid.shape
    c0, c1 = max(0, math.floor(q[0] - half)), min(cols, math.ceil(q[0] + half))
    r0, r1 = max(0, math.floor(q[1] - half)), min(rows, math.ceil(q[1] + half))
    if c1 <= c0 or r1 <= r0:
        return None
    x, y = grid.to_world(np.array([c0, r0], dtype=float) * grid.resolution)
    origin = (float(x), float(y), grid.origin[2])
    return GridMap(grid.cells[r0:r1, c0:c1], grid.resolution, origin, name=grid.name)


def with_insets(frame: np.ndarray, insets: list[tuple[np.ndarray, str]]) -> np.ndarray:
    """``frame`` [H, W, 3] at the top left with ``insets`` (image, caption) in rows below it,
    each framed and captioned above, wrapping at the wider of the frame and one inset."""
    if not insets:
        return frame
    font = _font()
    line_h, gap = 18, 10
    width = max(frame.shape[1], max(im.shape[1] for im, _ in insets) + 2 * _MARGIN_PX)
    places: list[tuple[int, int]] = []
    x, y, row_h = _MARGIN_PX, frame.shape[0] + gap, 0
    for im, _ in insets:
        h, w = im.shape[0] + line_h + 2, im.shape[1] + 2
        if x + w > width - _MARGIN_PX + 1 and x > _MARGIN_PX:
            x, y, row_h = _MARGIN_PX, y + row_h + gap, 0
        places.append((x, y))
        x, row_h = x + w + gap, max(row_h, h)
    image = Image.new("RGB", (width, y + row_h + gap), LABEL_BOX_RGB)
    image.paste(Image.fromarray(frame), (0, 0))
    draw = ImageDraw.Draw(image)
    for (im, caption), (x0, y0) in zip(insets, places):
        text = caption
        while text and draw.textlength(text, font=font) > im.shape[1]:
            text = text[:-2] + "…" if len(text) > 2 else ""
        draw.text((x0, y0 + 2), text, fill=TEXT_RGB, font=font)
        top = y0 + line_h
        draw.rectangle((x0, top, x0 + im.shape[1] + 1, top + im.shape[0] + 1), outline=OUTLINE_RGB)
        image.paste(Image.fromarray(im), (x0 + 1, top + 1))
    return np.array(image)


LEGEND_KINDS = ("line", "path", "checkpoint", "obstacle", "outline", *MARKER_KINDS)


def with_legend(
    frame: np.ndarray, entries: list[tuple[str, RGB, str]], title: str = ""
) -> np.ndarray:
    """``frame`` [H, W, 3] with a title and a legend in a panel below it, outside the map.

    Each entry is (kind, colour, label) with kind one of :data:`LEGEND_KINDS`: "line" a trace,
    "path" the global path, "checkpoint" a checkpoint circle, "obstacle" a filled unmapped
    obstacle, "outline" an obstacle outline, or a marker kind. Entries flow left to right and
    wrap; the panel is at least 420 px wide (the map is centred above a wider panel).
    """
    font = _font()
    probe = ImageDraw.Draw(Image.new("RGB", (1, 1)))
    height, width = frame.shape[:2]
    panel_w = max(width, 420)
    line_h, swatch, gap = 18, 22, 14
    rows: list[list[tuple[str, RGB, str, float]]] = [[]]
    x = float(_MARGIN_PX)
    for kind, colour, label in entries:
        if kind not in LEGEND_KINDS:
            raise ValueError(f"unknown legend kind {kind!r}; expected one of {LEGEND_KINDS}")
        w = swatch + 4 + probe.textlength(label, font=font) + gap
        if x + w > panel_w - _MARGIN_PX and rows[-1]:
            rows.append([])
            x = float(_MARGIN_PX)
        rows[-1].append((kind, colour, label, x))
        x += w
    title_lines = [t for t in title.splitlines() if t] if title else []
    panel_h = _MARGIN_PX * 2 + line_h * (len(title_lines) + len([r for r in rows if r]))
    image = Image.new("RGB", (panel_w, height + panel_h), LABEL_BOX_RGB)
    image.paste(Image.fromarray(frame), ((panel_w - width) // 2, 0))
    draw = ImageDraw.Draw(image)
    y = height + _MARGIN_PX
    for text in title_lines:
        draw.text((_MARGIN_PX, y), text, fill=TEXT_RGB, font=font)
        y += line_h
    for row in rows:
        for kind, colour, label, x0 in row:
            cy = y + line_h / 2 - 1
            if kind == "line":
                draw.line([(x0, cy), (x0 + swatch, cy)], fill=tuple(colour), width=3)
            elif kind == "path":
                draw.line([(x0, cy), (x0 + swatch, cy)], fill=tuple(colour), width=_PATH_PX)
                draw.ellipse(
                    (x0 + swatch / 2 - 2, cy - 2, x0 + swatch / 2 + 2, cy + 2), fill=colour
                )
            elif kind == "checkpoint":
                m = x0 + swatch / 2
                draw.ellipse((m - 7, cy - 7, m + 7, cy + 7), outline=tuple(colour), width=1)
            elif kind == "obstacle":
                draw.rectangle(
                    (x0 + 4, cy - 6, x0 + swatch - 4, cy + 6), fill=colour, outline=OUTLINE_RGB
                )
            elif kind == "outline":
                draw.rectangle(
                    (x0 + 4, cy - 6, x0 + swatch - 4, cy + 6), outline=tuple(colour), width=2
                )
            else:
                _marker(draw, x0 + swatch / 2, cy, 5.0, kind)
            draw.text((x0 + swatch + 4, y + 2), label, fill=TEXT_RGB, font=font)
        if row:
            y += line_h
    return np.array(image)


class HumanWindow:
    """A pygame window showing frames [H, W, 3] uint8; needs the optional ``render`` extra.

    Raises :class:`gymnasium.error.DependencyNotInstalled` on construction if pygame is missing.
    The window opens on the first :meth:`show` (and resizes to the frame).
    """

    def __init__(self, caption: str = "trax-gym"):
        try:
            import pygame
        except ImportError as exc:
            raise DependencyNotInstalled(
                'pygame is not installed, run `pip install "trax-gym[render]"`'
            ) from exc
        self._pygame: Any = pygame
        self._caption = caption
        self._screen: Any = None
        self._clock: Any = None

    def show(self, frame: np.ndarray, fps: float) -> None:
        """Display ``frame`` and wait so that successive calls run at ``fps`` [frames/s]
        (no waiting if ``fps`` <= 0)."""
        pg = self._pygame
        frame = np.asarray(frame, dtype=np.uint8)
        size = (frame.shape[1], frame.shape[0])
        if self._screen is None:
            pg.init()
            pg.display.init()
            pg.display.set_caption(self._caption)
            self._screen = pg.display.set_mode(size)
            self._clock = pg.time.Clock()
        elif self._screen.get_size() != size:
            self._screen = pg.display.set_mode(size)
        surface = pg.surfarray.make_surface(np.ascontiguousarray(frame.transpose(1, 0, 2)))
        self._screen.blit(surface, (0, 0))
        pg.event.pump()
        pg.display.flip()
        if fps > 0:
            self._clock.tick(fps)

    def close(self) -> None:
        """Close the window (safe to call more than once)."""
        if self._screen is not None:
            self._pygame.display.quit()
            self._pygame.quit()
            self._screen = None
            self._clock = None
