"""Partition pictures drawn as fast as the robots move: a label-to-colour lookup at the
picture's own resolution, overlays with OpenCV, text with Pillow, and the parts that never
change (axes in metres, legend, colour bar) drawn once by matplotlib.

A picture is a *sheet*: one or more map panels, each with a title strip above it, axes in
metres, and one side strip with the legend and the density's colour bar. On a panel:

* every robot's cell in a light colour from a graph colouring of the cell adjacency
  (:class:`CellColouring`): two cells that share an edge never have the same colour, and
  a robot keeps its colour from frame to frame unless a neighbour with a lower index
  already has it;
* a non-uniform density as a heat map under the translucent cells;
* obstacles dark, free cells no robot can reach grey, components dropped before the run
  (``--largest-component``) in their own shade;
* trails dark over light ground and light over dark ground, fading with age;
* starts as hollow squares, goals (centroids) as plus signs, robots as dots, and the
  robots' numbers (their index, the ``robot`` column of ``positions.csv``).

Pixel geometry: a panel shows whole cells of the map; pixel ``(i, j)`` shows the cell under
its centre, so at an integer number ``k`` of pixels per cell every cell is a k x k block.
When the picture is smaller than the map, a pixel shows a free cell of its footprint when
it has one (walls do not eat free space) and obstacles cover it in proportion to the
obstacle cells under it (thin walls stay visible).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .errors import InputError, describe
from .chrome import density_mappable, draw_chrome, legend_handles
from .grid import GridMap
from .marks import Trails, draw_dots, draw_numbers, draw_pluses, draw_squares, draw_trails, fit_text, font, paste_text
from .panels import Panel, free_box, view_box
from .palette import (CELL_PALETTE, DENSITY_CMAP, DROPPED_RGB, FRAME_RGB, OBSTACLE_RGB, TRAIL_DARK, TRAIL_LIGHT,
                      UNREACHABLE_RGB, CellColouring, neighbors_of)

MARKS = ("robot", "goal", "start", "trail")    # what a picture may mark, in the legend's order
NUMBERS_UP_TO = 40                    # robot numbers are drawn by default up to this team size


# -- the renderer -------------------------------------------------------------------------------
class FrameRenderer:
    """Draws partitions of one map, fast and the same way every time.

    Parameters
    ----------
    grid : GridMap
    n_robots : int
    density : (H, W) array, optional
        Drawn as a heat map under translucent cells, with a colour bar, when it is not
        uniform over the free cells (``show_density=None``) or when ``show_density=True``.
    dropped : (H, W) bool array, optional
        Free cells dropped before the run (``--largest-component``), drawn in their own shade.
    numbers : bool, optional
        Robot numbers; by default on up to :data:`NUMBERS_UP_TO` robots.
    panels, columns : int
        Map panels in the sheet, and how many per row.
    long_side_px : int
        Pixels of a panel's long side (a sheet of several panels uses 62 % of it);
        ignored when ``pixels_per_cell`` is given.
    pixels_per_cell : float, optional
        Exact scale; an integer makes every cell a square block.
    dpi : float
        Pixels per inch of the text, markers and chrome (100: the size of an animation frame).
    axes, legend, titles : bool
        Axes in metres around each panel; the side strip; a title strip above each panel.
        All three off give a picture that is exactly the panel.
    view : (xmin, xmax, ymin, ymax), optional
        World window; by default the free cells' bounding box and a margin.
    cell_alpha : float
        Opacity of the cell colours over the density heat map.
    trail_fade_steps : int
        Trails fade from full to 15 % opacity over this many steps (0: no fading).
    density_range : (lo, hi), optional
        The colour bar's range (a moving density keeps one); by default 0 to the peak.
    colouring : CellColouring, optional
        Shared by renderers that draw the same run, so that their colours agree.
    robot_scale : (N,) array, optional
        Each robot's dot size relative to the others' (robots that differ).
    kinds : (N,) sequence of str, optional
        Each robot's kind (a team entry's name): robots of unlike kinds get unlike markers
        (:data:`~gridcov.palette.ROBOT_MARKERS`, in order of first appearance), and the
        legend names each kind.
    marks : sequence of str
        The marks the legend lists, of :data:`MARKS` (a partition alone has no starts or trails).
    """

    def __init__(self, grid: GridMap, n_robots: int, *, density=None, show_density=None, dropped=None,
                 numbers=None, panels: int = 1, columns: int = 4, long_side_px: int = 600,
                 pixels_per_cell: float | None = None, dpi: float = 100, axes: bool = True,
                 legend: bool = True, titles: bool = True, view=None, cell_alpha: float = 0.6,
                 trail_fade_steps: int = 30, density_range=None, colouring: CellColouring | None = None,
                 robot_scale=None, marks=MARKS, kinds=None):
        self.grid = grid
        unknown = set(marks) - set(MARKS)
        if unknown:
            raise InputError(f"marks: expected some of {', '.join(MARKS)}, got {sorted(unknown)}")
        self.marks = tuple(m for m in MARKS if m in marks)
        self.n = int(n_robots)
        self.robot_scale = None if robot_scale is None else np.asarray(robot_scale, np.float64).reshape(-1)
        if self.robot_scale is not None and (len(self.robot_scale) != self.n or
                                             not (np.isfinite(self.robot_scale) & (self.robot_scale > 0)).all()):
            raise InputError(f"robot_scale: expected {self.n} positive numbers, got {describe(robot_scale)}")
        self.kind_names, self.kind_of = robot_kinds(kinds, self.n)
        self.dpi = float(dpi)
        self.numbers = self.n <= NUMBERS_UP_TO if numbers is None else bool(numbers)
        self.cell_alpha = float(cell_alpha)
        self.trail_fade_steps = int(trail_fade_steps)
        self.colouring = CellColouring() if colouring is None else colouring
        self.dropped = None if dropped is None or not np.any(dropped) else np.asarray(dropped, bool)
        box = free_box(grid) if view is None else view_box(grid, view)
        self.box = box
        if density is not None:
            density = np.asarray(density, np.float64)
            if density.shape != grid.shape:
                raise InputError(f"density: expected an array of the map's shape {grid.shape}, "
                                 f"got shape {density.shape}")
        if self.dropped is not None and self.dropped.shape != grid.shape:
            raise InputError(f"dropped: expected a mask of the map's shape {grid.shape}, "
                             f"got shape {self.dropped.shape}")
        if density is not None:
            uniform = bool(np.ptp(density[grid.free]) <= 1e-12 * max(1.0, float(np.abs(density).max()))) \
                if grid.free.any() else True
            if show_density is None:
                show_density = not uniform
        self.show_density = bool(show_density) and density is not None
        if self.show_density:
            values = density[grid.free] if grid.free.any() else density.ravel()
            self.density_range = tuple(density_range) if density_range is not None else \
                (float(min(0.0, values.min())), float(values.max()) if values.max() > 0 else 1.0)
        else:
            self.density_range = None
        pt = self.dpi / 72.0
        self.font_px = {"title": round(9 * pt), "tick": round(7 * pt), "label": round(8 * pt)}
        rows_c, cols_c = box[1] - box[0], box[3] - box[2]
        if pixels_per_cell is None:
            target = long_side_px * (0.62 if panels > 1 else 1.0)
            ppc = target / max(rows_c, cols_c)
        else:
            ppc = float(pixels_per_cell)
        self.pixels_per_cell = ppc
        ph, pw = max(1, round(rows_c * ppc)), max(1, round(cols_c * ppc))
        self._layout(panels, columns, ph, pw, axes, legend, titles)
        self._static(density)
        self._sizes()
        self._chrome = None

    # layout: pixel boxes of panels and side strip
    def _layout(self, panels, columns, ph, pw, axes, legend, titles) -> None:
        d = self.dpi
        self.axes, self.legend, self.titles = axes, legend, titles
        left = round(0.62 * d) if axes else 0
        bottom = round(0.46 * d) if axes else 0
        title = round(0.30 * d) if titles else 0
        right = round(0.16 * d) if (axes or legend) else 0
        cols = min(panels, columns)
        rows = -(-panels // cols)
        cell_w, cell_h = left + pw + right, title + ph + bottom
        side = round(1.65 * d) if legend else 0
        self.side_left = cols * cell_w
        width = cols * cell_w + side
        legend_h = round((0.28 + 0.19 * self.legend_count()) * d) if legend else 0
        bar_h = round(1.1 * d) if (legend and self.show_density) else 0
        height = max(rows * cell_h, title + legend_h + bar_h + bottom)
        res, (ox, oy), h = self.grid.resolution, self.grid.origin, self.grid.shape[0]
        r0, r1, c0, c1 = self.box
        view = (ox + c0 * res, ox + c1 * res, oy + (h - r1) * res, oy + (h - r0) * res)
        self.panels = []
        for k in range(panels):
            r, c = divmod(k, cols)
            self.panels.append(Panel(top=r * cell_h + title, left=c * cell_w + left, height=ph, width=pw,
                                     title_top=r * cell_h, box=self.box, view=view))
        self.size = (height, width)
        self.view = view

    def legend_count(self) -> int:
        kinds = len(self.kind_names) - 1 if self.kind_names and "robot" in self.marks else 0
        return len(self.marks) + kinds + 2 + (self.dropped is not None)

    # static layers: sampling indices, obstacle cover, heat
    def _static(self, density) -> None:
        panel = self.panels[0]
        r0, r1, c0, c1 = self.box
        ph, pw = panel.height, panel.width
        # pixels per cell down and across: the sizes were rounded to whole pixels
        ppr, ppc = ph / (r1 - r0), pw / (c1 - c0)
        rr = np.minimum(r0 + ((np.arange(ph) + 0.5) / ppr).astype(np.intp), r1 - 1)
        cc = np.minimum(c0 + ((np.arange(pw) + 0.5) / ppc).astype(np.intp), c1 - 1)
        self._rr, self._cc = rr, cc
        free = self.grid.free[r0:r1, c0:c1]
        dropped = None if self.dropped is None else self.dropped[r0:r1, c0:c1]
        self._moved = (np.empty(0, np.intp),) * 3       # pixels shown by another cell than the centre's
        if ppr >= 1 and ppc >= 1:
            free_cover = free[np.ix_(rr - r0, cc - c0)].astype(np.float32)
            drop_cover = None if dropped is None else dropped[np.ix_(rr - r0, cc - c0)].astype(np.float32)
        else:
            import cv2

            # a pixel centred on a wall shows the nearest free cell of its footprint, if any
            lr, lc = np.meshgrid(rr - r0, cc - c0, indexing="ij")
            at = np.flatnonzero(~free[lr, lc])
            ar, ac = lr.ravel()[at], lc.ravel()[at]
            pi, pj = at // pw, at % pw
            # the cells a pixel covers: [floor(i / ppc), ceil((i + 1) / ppc)) a side
            row_lo, row_hi = np.floor(pi / ppr + 1e-9), np.ceil((pi + 1) / ppr - 1e-9)
            col_lo, col_hi = np.floor(pj / ppc + 1e-9), np.ceil((pj + 1) / ppc - 1e-9)
            reach = int(math.ceil(1 / min(ppr, ppc)))
            found = np.zeros(len(at), bool)
            nr, nc = ar.copy(), ac.copy()
            offsets = sorted(((dr, dc) for dr in range(-reach, reach + 1) for dc in range(-reach, reach + 1)
                              if (dr, dc) != (0, 0)), key=lambda o: (o[0] ** 2 + o[1] ** 2, o))
            for dr, dc in offsets:
                if found.all():
                    break
                r, c = ar + dr, ac + dc
                inside = (~found & (r >= row_lo) & (r < row_hi) & (c >= col_lo) & (c < col_hi)
                          & (r >= 0) & (r < free.shape[0]) & (c >= 0) & (c < free.shape[1]))
                hit = np.zeros(len(at), bool)
                hit[inside] = free[r[inside], c[inside]]
                nr[hit], nc[hit] = r[hit], c[hit]
                found |= hit
            self._moved = (at[found], (nr[found] + r0).astype(np.intp), (nc[found] + c0).astype(np.intp))
            free_cover = cv2.resize(free.astype(np.float32), (pw, ph), interpolation=cv2.INTER_AREA)
            drop_cover = None if dropped is None else \
                cv2.resize(dropped.astype(np.float32), (pw, ph), interpolation=cv2.INTER_AREA)
        cover = np.clip(1.0 - free_cover, 0.0, 1.0).ravel()       # not free: obstacle or dropped
        flat = np.flatnonzero(cover > 1e-6)
        obstacle = np.asarray(OBSTACLE_RGB, np.float32)
        ground = np.tile(obstacle, (len(flat), 1))
        if drop_cover is not None:
            share = np.clip(drop_cover.ravel()[flat] / cover[flat], 0, 1)[:, None]
            ground += (np.asarray(DROPPED_RGB, np.float32) - obstacle) * share
        full = cover[flat] >= 1 - 1e-6
        # fully covered pixels get a label code past the robots': n + 1 obstacle, n + 2 dropped
        self._wall_code = np.zeros(ph * pw, np.int32)
        is_dropped = np.zeros(len(flat), bool) if drop_cover is None else drop_cover.ravel()[flat] >= 0.5 * cover[flat]
        self._wall_code[flat[full]] = np.where(is_dropped[full], self.n + 2, self.n + 1)
        self._wall_code = self._wall_code.reshape(ph, pw)
        self._edge = (flat[~full], cover[flat[~full]][:, None].astype(np.float32), ground[~full])
        self._heat = None
        if self.show_density:
            self.set_density(density)

    def set_density(self, density) -> None:
        """Show another density (a moving one), on the same colour bar."""
        if not self.show_density:
            raise ValueError("set_density: this renderer was made without a density to show")
        import matplotlib

        lo, hi = self.density_range
        t = np.clip((self.sample(np.asarray(density, np.float64)) - lo) / (hi - lo if hi > lo else 1.0), 0, 1)
        lut = np.round(matplotlib.colormaps[DENSITY_CMAP](np.linspace(0, 1, 256))[:, :3] * 255)
        heat = lut[np.round(t * 255).astype(np.int64)]
        heat[self._wall_code > 0] = 0
        self._heat = np.round(heat * (1 - self.cell_alpha) * 256).astype(np.uint16)

    def _sizes(self) -> None:
        panel = self.panels[0]
        spacing = math.sqrt(panel.width * panel.height / max(self.n, 1))
        k = self.dpi / 100
        self.dot_r = float(np.clip(0.07 * spacing, 2.2 * k, 4.5 * k))
        self.plus_r = self.dot_r * 1.35
        self.line_w = 1 if self.dot_r < 3.5 * k else 2
        self.number_px = int(round(np.clip(0.2 * spacing, 8 * k, 12 * k)))

    # the chrome: drawn once by matplotlib
    def chrome(self) -> np.ndarray:
        """The sheet with no partition on it: white panels, axes, legend, colour bar."""
        if self._chrome is None:
            self._chrome = draw_chrome(self)
        return self._chrome

    def legend_handles(self) -> list:
        """matplotlib artists for the legend, sized like the marks on the panels."""
        return legend_handles(self)

    def density_mappable(self):
        """A matplotlib ScalarMappable of the heat map's colours and range, for a colour bar."""
        return density_mappable(self)

    def sample(self, labels) -> np.ndarray:
        """The labels under every pixel of a panel: (height, width) int32. Cheap; it is what
        to hand to another thread, the partition itself may be large."""
        labels = np.asarray(labels)
        out = labels.take(self._rr, axis=0).take(self._cc, axis=1)
        at, r, c = self._moved
        if len(at):
            out.reshape(-1)[at] = labels[r, c]
        return out

    def blank(self) -> np.ndarray:
        return self.chrome().copy()

    def draw(self, labels=None, **kwargs) -> np.ndarray:
        """A one-panel sheet; see :meth:`paint` for the arguments."""
        sheet = self.blank()
        self.paint(sheet, labels, **kwargs)
        return sheet

    def paint(self, sheet, labels=None, *, sampled=None, positions=None, goals=None, starts=None,
              trails=None, step=None, neighbors=None, colours=None, title: str = "", panel: int = 0) -> None:
        """Draw one partition into panel ``panel`` of ``sheet`` (from :meth:`blank`), in place.

        ``labels`` (H, W), or ``sampled`` from :meth:`sample`; ``positions``, ``goals`` and
        ``starts`` (N, 2) world metres; ``trails`` a :class:`Trails` (faded by age, as of
        ``step``, its last step by default) or a list of (M, 2) polylines; cell colours from
        ``colours`` (N, 3 uint8), else the colouring updated with ``neighbors`` (M, 2),
        else the colouring as it stands (made from the panel's own adjacency the first time).
        """
        p = self.panels[panel]
        idx = self.sample(labels) if sampled is None else np.asarray(sampled)
        if colours is None:
            if neighbors is not None or len(self.colouring.colours) != self.n:
                self.colouring.update(self.n, neighbors_of(idx, self.n) if neighbors is None else neighbors)
            colours = self.colouring.rgb()
        img = self._ground(idx, np.asarray(colours, np.uint8))
        if trails is not None:
            draw_trails(img, p, trails, step, self.line_w, self.trail_fade_steps)
        if starts is not None:
            draw_squares(img, p, starts, self.dot_r * 0.8)
        if goals is not None:
            draw_pluses(img, p, goals, self.plus_r, self.line_w)
        if positions is not None:
            draw_dots(img, p, positions, self.dot_r, self.robot_scale, self.kind_of)
            if self.numbers:
                draw_numbers(img, p, positions, self.dot_r + 1, self.number_px)
        sheet[p.top:p.top + p.height, p.left:p.left + p.width] = img
        if self.axes:
            self._frame(sheet, p)
        if self.titles and title:
            self.title(sheet, title, panel)

    def title(self, sheet, text: str, panel: int = 0) -> None:
        """Write a panel's title into its strip (clearing what was there): centred over the
        panel, or over as much of the sheet's row as it needs (one panel a row)."""
        p = self.panels[panel]
        if p.top <= p.title_top:
            return
        alone = len(self.panels) == 1
        lo, hi = (0, sheet.shape[1]) if alone else (p.left, p.left + p.width)
        sheet[p.title_top:p.top, lo:hi] = self.chrome()[p.title_top:p.top, lo:hi]
        size = self.font_px["title"]
        margin = round(0.08 * self.dpi)
        text = fit_text(text, size, hi - lo - 2 * margin)
        width = font(size).getlength(text)
        centre = min(max(p.left + p.width / 2, lo + margin + width / 2), hi - margin - width / 2)
        strip = sheet[p.title_top:p.top, lo:hi]          # nothing of it lands outside
        paste_text(strip, text, size, centre - lo, (p.top - p.title_top - size * 1.2) / 2 + 1, anchor="mt")

    def _ground(self, idx: np.ndarray, colours: np.ndarray) -> np.ndarray:
        table = np.vstack([np.array([UNREACHABLE_RGB], np.uint8), colours,
                           np.array([OBSTACLE_RGB, DROPPED_RGB], np.uint8)])
        lab = np.maximum(idx + 1, self._wall_code)      # labels run from -1; walls win
        if self._heat is not None:
            lut = np.round(table.astype(np.float64) * self.cell_alpha * 256).astype(np.uint16)
            lut[[0, -2, -1]] = table[[0, -2, -1]].astype(np.uint16) * 256   # not translucent
            img = lut.take(lab, axis=0)
            img += self._heat                 # zero on walls
            img >>= 8
            img = img.astype(np.uint8)
            unreachable = lab == 0
            if unreachable.any():
                img[unreachable] = UNREACHABLE_RGB
        else:
            img = table.take(lab, axis=0)
        at, weight, colour = self._edge
        if len(at):
            flat = img.reshape(-1, 3)
            src = flat[at].astype(np.float32)
            flat[at] = (src + (colour - src) * weight + 0.5).astype(np.uint8)
        return img

    def _frame(self, sheet, p: Panel) -> None:
        t, l, b, r = p.top - 1, p.left - 1, p.top + p.height, p.left + p.width
        h, w = sheet.shape[:2]
        colour = np.array(FRAME_RGB, np.uint8)
        if t >= 0:
            sheet[t, max(l, 0):min(r + 1, w)] = colour
        if b < h:
            sheet[b, max(l, 0):min(r + 1, w)] = colour
        if l >= 0:
            sheet[max(t, 0):min(b + 1, h), l] = colour
        if r < w:
            sheet[max(t, 0):min(b + 1, h), r] = colour

    def key_colors(self) -> np.ndarray:
        """The colours the panels are made of before blending, for a GIF palette."""
        base = [OBSTACLE_RGB, UNREACHABLE_RGB, DROPPED_RGB, TRAIL_DARK, TRAIL_LIGHT, FRAME_RGB,
                (0, 0, 0), (255, 255, 255), (15, 15, 15)]
        cells = self.colouring.palette
        return np.vstack([np.array(base, np.uint8), cells])

    def palette_sample(self) -> np.ndarray:
        """(M, 3) uint8 colours frames will hold that a first frame may not show: every cell
        colour over the heat map's range of colours."""
        if self._heat is None:
            return self.key_colors()
        heat = np.unique(self._heat.reshape(-1, 3), axis=0)
        heat = heat[np.linspace(0, len(heat) - 1, min(len(heat), 24)).astype(np.int64)]
        cells = np.round(self.colouring.palette.astype(np.float64) * self.cell_alpha * 256).astype(np.uint16)
        mixed = ((cells[:, None, :] + heat[None, :, :]) >> 8).reshape(-1, 3).astype(np.uint8)
        return np.vstack([self.key_colors(), mixed])


def robot_kinds(kinds, n: int):
    """(names of the kinds in order of first appearance, (N,) each robot's kind) or
    (None, None) when all robots are of one kind."""
    if kinds is None:
        return None, None
    if isinstance(kinds, (str, bytes)) or len(kinds) != n or not all(isinstance(k, str) for k in kinds):
        raise InputError(f"kinds: expected {n} names (one per robot), got {describe(kinds)}")
    names = list(dict.fromkeys(kinds))
    if len(names) < 2:
        return None, None
    return names, np.array([names.index(k) for k in kinds], np.int64)


__all__ = ["FrameRenderer", "robot_kinds", "MARKS", "NUMBERS_UP_TO"]
