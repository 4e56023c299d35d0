"""What is drawn over the cells: trails, starts, goals, robots and their numbers, with
OpenCV (anti-aliased, at sixteenths of a pixel) and text with Pillow. A panel is anything
with ``to_pixels(xy)`` giving continuous (col, row) coordinates, pixel (i, j) spanning
[j, j + 1) x [i, i + 1)."""

from __future__ import annotations

import functools
import math

import numpy as np

from .palette import ROBOT_MARKERS, TRAIL_DARK, TRAIL_LIGHT


# -- trails -------------------------------------------------------------------------------------
class Trails:
    """Each robot's path so far, in world metres, with the step after which it reached
    every point (0 for the start). Feed it step by step with :meth:`add`."""

    def __init__(self, start):
        start = np.asarray(start, np.float64).reshape(-1, 2)
        self.n = len(start)
        # per robot, a buffer that doubles when full: rows (x, y, step)
        self._buf = [np.empty((16, 3)) for _ in range(self.n)]
        self._len = np.ones(self.n, np.int64)
        for i in range(self.n):
            self._buf[i][0] = (*start[i], 0)
        self.step = 0
        self._all = None

    def add(self, paths=None, *, positions=None) -> None:
        """One more step: ``paths`` (per robot, the polyline travelled from its previous
        position) or, when the paths are not known, the new ``positions`` (N, 2)."""
        self.step += 1
        if paths is None:
            positions = np.asarray(positions, np.float64).reshape(self.n, 2)
            paths = [positions[i:i + 1] for i in range(self.n)]
            skip = 0
        else:
            skip = 1                  # a path starts where the robot stood
        for i, path in enumerate(paths):
            pts = np.asarray(path, np.float64).reshape(-1, 2)[skip:]
            k, m = int(self._len[i]), len(pts)
            if not m:
                continue
            if k + m > len(self._buf[i]):
                grown = np.empty((max(2 * len(self._buf[i]), k + m), 3))
                grown[:k] = self._buf[i][:k]
                self._buf[i] = grown
            self._buf[i][k:k + m, :2] = pts
            self._buf[i][k:k + m, 2] = self.step
            self._len[i] = k + m
        self._all = None

    @classmethod
    def from_steps(cls, start, steps_paths) -> "Trails":
        trails = cls(start)
        for paths in steps_paths:
            trails.add(paths)
        return trails

    def joined(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """All robots' points (M, 2), the step each was reached (M,) and the robot (M,),
        robot by robot."""
        if self._all is None:
            rows = np.concatenate([b[:k] for b, k in zip(self._buf, self._len.tolist())])
            self._all = (rows[:, :2], rows[:, 2].astype(np.int64), np.repeat(np.arange(self.n), self._len))
        return self._all

    def arrays(self) -> list[tuple[np.ndarray, np.ndarray]]:
        """Per robot, (points (M, 2), step reached (M,))."""
        return [(b[:k, :2].copy(), b[:k, 2].astype(np.int64)) for b, k in zip(self._buf, self._len.tolist())]


def trail_alpha(age, fade_steps: int, floor: float = 0.15):
    """Opacity of a trail point reached ``age`` steps ago: 1 for the newest, falling
    linearly to ``floor`` at ``fade_steps`` and staying there."""
    age = np.asarray(age, np.float64)
    if fade_steps <= 0:
        return np.ones_like(age)
    return floor + (1.0 - floor) * np.clip(1.0 - age / fade_steps, 0.0, 1.0)


# -- text ---------------------------------------------------------------------------------------
@functools.lru_cache(maxsize=None)
def _font_path() -> str:
    from matplotlib import font_manager

    return font_manager.findfont(font_manager.FontProperties(family="DejaVu Sans"))


@functools.lru_cache(maxsize=64)
def font(size_px: int):
    from PIL import ImageFont

    return ImageFont.truetype(_font_path(), max(6, int(size_px)))


@functools.lru_cache(maxsize=4096)
def text_sprite(text: str, size_px: int, halo: int = 2) -> tuple[np.ndarray, np.ndarray]:
    """(alpha of the glyphs, alpha of glyphs plus halo), float32 (h, w): dark text
    outlined in white, to lay over any ground."""
    from PIL import Image, ImageDraw

    f = font(size_px)
    x0, y0, x1, y1 = f.getbbox(text, stroke_width=halo)
    w, h = x1 - x0 + 2, y1 - y0 + 2
    glyph = Image.new("L", (w, h), 0)
    outline = Image.new("L", (w, h), 0)
    ImageDraw.Draw(outline).text((1 - x0, 1 - y0), text, font=f, fill=255, stroke_width=halo, stroke_fill=255)
    ImageDraw.Draw(glyph).text((1 - x0, 1 - y0), text, font=f, fill=255)
    return np.asarray(glyph, np.float32) / 255, np.asarray(outline, np.float32) / 255


def paste_text(img: np.ndarray, text: str, size_px: int, x: float, y: float, *, anchor: str = "lt",
               color=(20, 20, 20), halo: int = 0) -> None:
    """Blend ``text`` into ``img`` (H, W, 3 uint8) in place; (x, y) is the anchor point:
    ``anchor`` "lt" (left top), "mt" (middle top) or "lm" (left middle)."""
    glyph, outline = text_sprite(text, int(size_px), halo)
    h, w = glyph.shape
    left = x - (w / 2 if anchor[0] == "m" else 0)
    top = y - (h / 2 if anchor[1] == "m" else 0)
    blend_sprite(img, glyph, outline if halo else None, int(round(left)), int(round(top)), color)


def blend_sprite(img, glyph, outline, left, top, color) -> None:
    h, w = glyph.shape
    r0, c0 = max(0, top), max(0, left)
    r1, c1 = min(img.shape[0], top + h), min(img.shape[1], left + w)
    if r0 >= r1 or c0 >= c1:
        return
    sub = img[r0:r1, c0:c1].astype(np.float32)
    g = glyph[r0 - top:r1 - top, c0 - left:c1 - left, None]
    if outline is not None:
        o = outline[r0 - top:r1 - top, c0 - left:c1 - left, None]
        sub += (255.0 - sub) * o
    sub += (np.asarray(color, np.float32) - sub) * g
    img[r0:r1, c0:c1] = np.clip(sub + 0.5, 0, 255).astype(np.uint8)


def fit_text(text: str, size_px: int, width_px: int) -> str:
    """``text`` cut with an ellipsis to fit ``width_px`` at ``size_px``."""
    f = font(size_px)
    if f.getlength(text) <= width_px or len(text) < 4:
        return text
    while len(text) > 3 and f.getlength(text + "…") > width_px:
        text = text[:-1]
    return text + "…"


def draw_trails(img, p, trails, step, line_w: int, fade_steps: int) -> None:
    """Trails into a panel image: a :class:`Trails` faded by age as of ``step`` (its last
    by default), or a list of (M, 2) polylines; dark over light ground, light over dark."""
    import cv2

    mask = np.zeros(img.shape[:2], np.uint8)
    shift = 4
    scale = 1 << shift
    if isinstance(trails, Trails):
        now = trails.step if step is None else int(step)
        levels = 8
        pts, reached, robot = trails.joined()
        keep = reached <= now
        pts, reached, robot = pts[keep], reached[keep], robot[keep]
        if len(pts) >= 2:
            px = np.round((p.to_pixels(pts) - 0.5) * scale).astype(np.int32)
            # a point in the same pixel as the one before it (same robot) adds nothing
            cell = px >> shift
            keep = np.ones(len(px), bool)
            keep[1:] = (cell[1:] != cell[:-1]).any(axis=1) | (robot[1:] != robot[:-1])
            keep[np.r_[np.flatnonzero(robot[1:] != robot[:-1]), len(px) - 1]] = True   # ends stay
            px, reached, robot = px[keep], reached[keep], robot[keep]
            # a segment ends at point k (k > 0, same robot as k - 1) and has k's level
            level = np.minimum((trail_alpha(now - reached, fade_steps) * levels).astype(np.int64),
                               levels)
            seg = np.flatnonzero(robot[1:] == robot[:-1]) + 1
            # runs of consecutive segments of one robot and one level become one polyline
            brk = np.ones(len(seg), bool)
            brk[1:] = (seg[1:] != seg[:-1] + 1) | (level[seg[1:]] != level[seg[:-1]])
            first = np.flatnonzero(brk)
            last = np.append(first[1:], len(seg)) - 1
            for value in np.unique(level[seg[first]]).tolist():
                runs = np.flatnonzero(level[seg[first]] == value)
                lines = [px[seg[first[k]] - 1:seg[last[k]] + 1] for k in runs.tolist()]
                cv2.polylines(mask, lines, False, int(round(255 * value / levels)), line_w, cv2.LINE_AA, shift)
    else:
        lines = [np.round((p.to_pixels(t) - 0.5) * scale).astype(np.int32) for t in trails if len(t) >= 2]
        if lines:
            cv2.polylines(mask, lines, False, 255, line_w, cv2.LINE_AA, shift)
    on = np.flatnonzero(mask.ravel())
    if not len(on):
        return
    flat = img.reshape(-1, 3)
    ground = flat[on].astype(np.float32)
    luma = ground @ np.array([0.299, 0.587, 0.114], np.float32)
    ink = np.where((luma > 110)[:, None], np.float32(TRAIL_DARK), np.float32(TRAIL_LIGHT))
    a = (mask.ravel()[on].astype(np.float32) / 255)[:, None]
    flat[on] = np.clip(ground + (ink - ground) * a + 0.5, 0, 255).astype(np.uint8)


def pixel_points(p, xy) -> np.ndarray:
    """OpenCV coordinates (16ths of a pixel, pixel centres at whole values) of the finite points."""
    xy = np.asarray(xy, np.float64).reshape(-1, 2)
    ok = np.isfinite(xy).all(axis=1)
    return np.round((p.to_pixels(xy[ok]) - 0.5) * 16).astype(np.int64)


def draw_dots(img, p, positions, radius: float, scale=None, shapes=None) -> None:
    """Robots as black marks ringed in white, each ``scale`` times ``radius`` pixels:
    dots, or per robot the marker of :data:`~gridcov.palette.ROBOT_MARKERS` that ``shapes``
    names (its kind)."""
    import cv2

    xy = np.asarray(positions, np.float64).reshape(-1, 2)
    ok = np.isfinite(xy).all(axis=1)
    scale = (np.ones(len(xy)) if scale is None else np.asarray(scale, np.float64)[:len(xy)])[ok]
    shapes = (np.zeros(len(xy), np.int64) if shapes is None else np.asarray(shapes)[:len(xy)])[ok]
    for c, k, shape in zip(pixel_points(p, xy).tolist(), scale.tolist(), shapes.tolist()):
        r = radius * k * 16
        ring = max(16.0, r * 0.28)
        marker = ROBOT_MARKERS[shape % len(ROBOT_MARKERS)]
        for size, colour in ((r + ring, (255, 255, 255)), (r, (0, 0, 0))):
            if marker == "o":
                cv2.circle(img, tuple(c), int(round(size)), colour, -1, cv2.LINE_AA, 4)
            else:
                cv2.fillPoly(img, [_marker_outline(marker, c, size)], colour, cv2.LINE_AA, 4)


# corners of a marker of unit size (image coordinates, y down) with about a dot's area
_OUTLINES = {"s": [(-0.9, -0.9), (0.9, -0.9), (0.9, 0.9), (-0.9, 0.9)],
             "D": [(0.0, -1.25), (1.25, 0.0), (0.0, 1.25), (-1.25, 0.0)],
             "^": [(0.0, -1.45), (1.26, 0.73), (-1.26, 0.73)],
             "v": [(0.0, 1.45), (1.26, -0.73), (-1.26, -0.73)],
             "p": [(1.1 * math.sin(2 * math.pi * k / 5), -1.1 * math.cos(2 * math.pi * k / 5)) for k in range(5)]}


def _marker_outline(marker: str, centre, size: float) -> np.ndarray:
    corners = np.asarray(_OUTLINES[marker]) * size + np.asarray(centre, np.float64)
    return np.round(corners).astype(np.int32).reshape(-1, 1, 2)


def draw_pluses(img, p, goals, radius: float, line_w: int) -> None:
    """Goals as black plus signs outlined in white."""
    import cv2

    a = int(round(radius * 16))
    for x, y in pixel_points(p, goals).tolist():
        for width, colour in ((line_w + 2, (255, 255, 255)), (line_w, (0, 0, 0))):
            cv2.line(img, (x - a, y), (x + a, y), colour, width, cv2.LINE_AA, 4)
            cv2.line(img, (x, y - a), (x, y + a), colour, width, cv2.LINE_AA, 4)


def draw_squares(img, p, starts, half: float) -> None:
    """Starts as hollow squares, ``half`` pixels from centre to side."""
    import cv2

    a = int(round(half * 16))
    for x, y in pixel_points(p, starts).tolist():
        cv2.rectangle(img, (x - a, y - a), (x + a, y + a), (0, 0, 0), 1, cv2.LINE_AA, 4)


def draw_numbers(img, p, positions, gap: float, size_px: int) -> None:
    """Each robot's number (its index) up and to the right of its dot, outlined in white."""
    xy = np.asarray(positions, np.float64).reshape(-1, 2)
    px = p.to_pixels(xy)
    for i, (x, y) in enumerate(px.tolist()):
        if not (math.isfinite(x) and math.isfinite(y)):
            continue
        glyph, outline = text_sprite(str(i), size_px, 2)
        blend_sprite(img, glyph, outline, int(round(x + gap * 0.6)), int(round(y - gap * 0.6 - glyph.shape[0])),
                     (15, 15, 15))


__all__ = ["Trails", "trail_alpha", "font", "text_sprite", "paste_text", "blend_sprite", "fit_text", "draw_trails",
           "draw_dots", "draw_pluses", "draw_squares", "draw_numbers", "pixel_points"]
