"""Pictures of partitions and runs.

Partition pictures come from :class:`gridcov.frames.FrameRenderer` (a label-to-colour
lookup plus overlays, the axes, legend and colour bar drawn once by matplotlib), and
animations are streamed to their files frame by frame (:mod:`gridcov.encode`). Plots of
a run's cost are matplotlib figures (Agg).

A partition is drawn as in the paper's figures, with a legend: every robot's cell in its
own colour, obstacles dark, free cells no robot can reach grey, robots as dots with their
numbers, goals (centroids) as plus signs, starts as squares, trails as lines. The map is
shown cell for cell (nearest-neighbour, no smoothing), so at one pixel per cell a
frameless picture is exactly :func:`label_image` of its cell colours (tests hold it to that).

Every file is written to a temporary name and renamed into place.
"""

from __future__ import annotations

import io
from pathlib import Path

import numpy as np

from ._atomic import atomic_path
from .encode import AnimationWriter, FramePipe, GifStream
from .frames import FrameRenderer
from .marks import Trails
from .palette import (CELL_PALETTE, DROPPED_RGB, OBSTACLE_RGB, UNREACHABLE_RGB, CellColouring, cell_colors,
                      neighbors_of)
from .panels import free_box
from .grid import GridMap
from .choices import stop_words



def label_image(free: np.ndarray, labels: np.ndarray, colors: np.ndarray | None = None) -> np.ndarray:
    """(H, W, 3) uint8 picture of a partition, one pixel per cell: cell i in ``colors[i]``,
    obstacles dark, free cells with no label grey."""
    labels = np.asarray(labels)
    n = int(labels.max(initial=-1)) + 1
    colors = cell_colors(n) if colors is None else np.asarray(colors, dtype=np.uint8)
    table = np.vstack([np.array([UNREACHABLE_RGB], np.uint8), colors])
    img = table[labels + 1]
    img[~np.asarray(free, bool)] = OBSTACLE_RGB
    return img


def free_view(grid: GridMap, margin_cells: int = 4) -> tuple[float, float, float, float]:
    """World (xmin, xmax, ymin, ymax) of the free cells' bounding box plus a margin: real
    maps carry wide borders of unknown space that would shrink the picture."""
    if not grid.free.any():
        return grid.extent
    r0, r1, c0, c1 = free_box(grid, margin_cells)
    h, res = grid.shape[0], grid.resolution
    ox, oy = grid.origin
    return (ox + c0 * res, ox + c1 * res, oy + (h - r1) * res, oy + (h - r0) * res)


def figure(width_in: float, height_in: float, dpi: int):
    """A matplotlib figure on the Agg canvas, for plots drawn off screen (the sweep's, the cost plot)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(width_in, height_in), dpi=dpi)
    FigureCanvasAgg(fig)
    return fig


def save_figure(fig, path, *, overwrite: bool = True) -> Path:
    """Write a matplotlib figure as PNG, atomically."""
    path = Path(path)
    buf = io.BytesIO()
    fig.savefig(buf, format="png")
    with atomic_path(path, overwrite=overwrite) as tmp:
        tmp.write_bytes(buf.getvalue())
    return path


def save_png(pixels: np.ndarray, path, *, overwrite: bool = True) -> Path:
    """Write an (H, W, 3) uint8 array as PNG, atomically, pixel for pixel."""
    import cv2

    path = Path(path)
    ok, data = cv2.imencode(".png", np.ascontiguousarray(pixels[:, :, ::-1]), [cv2.IMWRITE_PNG_COMPRESSION, 6])
    if not ok:
        raise OSError(f"{path}: OpenCV could not encode the picture as PNG")
    with atomic_path(path, overwrite=overwrite) as tmp:
        tmp.write_bytes(data.tobytes())
    return path


def _uniform_or(density, grid):
    """The density to draw: None when it is uniform over the free cells."""
    if density is None:
        return None
    density = np.asarray(density)
    free = density[grid.free] if grid.free.any() else density.ravel()
    return None if np.ptp(free) <= 1e-12 * max(1.0, float(np.abs(free).max())) else density


def partition_figure(partition, *, positions=None, goals=None, starts=None, trails=None, title: str | None = None,
                     density=None, dropped=None, numbers=None, long_side_in: float = 6.0, dpi: int = 100,
                     colours=None):
    """A matplotlib figure of a partition: its cells, the robots (the sites unless
    ``positions`` are given), their goals (the centroids unless ``goals``), ``starts`` and
    ``trails`` when given, a legend, and the density's colour bar when it is not uniform
    (the partition's own density unless ``density`` is given). The axes are in metres, so
    more can be drawn on them; the cells are one raster image from
    :class:`gridcov.frames.FrameRenderer`."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    grid = partition.grid
    n = partition.n_sites
    shown = _uniform_or(partition.density if density is None else density, grid)
    marks = ("robot", "goal") + (("start",) if starts is not None else ()) + (("trail",) if trails is not None else ())
    renderer = FrameRenderer(grid, n, density=shown, dropped=dropped, numbers=numbers, axes=False, legend=False,
                             titles=False, long_side_px=round(long_side_in * dpi), dpi=dpi, marks=marks)
    picture = renderer.draw(partition.labels, neighbors=partition.neighbors if colours is None else None,
                            colours=colours, positions=partition.sites if positions is None else positions,
                            goals=partition.centroids if goals is None else goals, starts=starts, trails=trails)
    p = renderer.panels[0]
    side = 1.9
    fig = Figure(figsize=(p.width / dpi + 0.8 + side, p.height / dpi + 0.9), dpi=dpi)
    FigureCanvasAgg(fig)
    width, height = fig.get_size_inches()
    ax = fig.add_axes((0.62 / width, 0.48 / height, p.width / dpi / width, p.height / dpi / height))
    ax.imshow(picture, extent=p.view, interpolation="nearest", origin="upper", zorder=0)
    ax.set_xlim(p.view[0], p.view[1])
    ax.set_ylim(p.view[2], p.view[3])
    ax.set_xlabel("x (m)", fontsize=8)
    ax.set_ylabel("y (m)", fontsize=8)
    ax.tick_params(labelsize=7)
    ax.set_title(title if title is not None else f"{n} cells, H = {partition.cost:.4g}", fontsize=9)
    fig.legend(handles=renderer.legend_handles(), loc="upper left", fontsize=8, frameon=False,
               bbox_to_anchor=((0.7 + p.width / dpi) / width, (0.48 + p.height / dpi) / height))
    if renderer.show_density:
        cax = fig.add_axes(((0.8 + p.width / dpi) / width, 0.48 / height, 0.14 / width,
                            min(1.6, 0.45 * p.height / dpi) / height))
        bar = fig.colorbar(renderer.density_mappable(), cax=cax)
        bar.set_label("density", fontsize=8)
        bar.ax.tick_params(labelsize=7)
    return fig


def run_figure(run, *, title: str | None = None, **kwargs):
    """A matplotlib figure of a run's end: its final partition, robots, goals, starts and
    trails (:func:`partition_figure`'s keywords pass through)."""
    trails = Trails.from_steps(run.positions[0], run.paths)
    goals = run.goals[-1] if len(run.goals) else None
    if title is None:
        ending = stop_words(run.stop_reason, run.steps, converged_step=run.converged_step, cycle=run.cycle)
        title = f"t = {run.steps * run.dt:g} s, {len(run.positions[0])} robots, H = {run.final_cost:.4g} ({ending})"
    return partition_figure(run.partition, positions=run.positions[-1], goals=goals, starts=run.positions[0],
                            trails=trails, title=title, **kwargs)


def partition_png(partition, **kwargs) -> bytes:
    """PNG bytes of :func:`partition_figure` (what a notebook shows for a partition)."""
    buf = io.BytesIO()
    partition_figure(partition, **kwargs).savefig(buf, format="png")
    return buf.getvalue()


COST_UNITS = "m² × mass"
COST_NOTE = "mass = ∫φ dA; with the uniform density (1 per m²) it is m², and H is in m⁴"


def cost_figure(times, cost, *, converged_time=None, best_time=None, detection=None, covered=None,
                title: str = "", dpi: int = 150, stop: dict | None = None):
    """The locational cost H per step on a log axis, and below it H minus the lowest H
    (the tail, on its own log axis); with a sensing model also the detection value and
    the covered fraction.

    ``stop`` says how the run ended: {"reason": "settled" | "cycle" | "steps",
    "converged_step": N, "cycle": (step, period), "limit": iterations}; it is marked on
    the plots (a line at the settled step, the cycle shaded, the step limit). Without it
    ``converged_time`` marks the settled time as before.
    """
    from matplotlib.ticker import FormatStrFormatter, LogLocator

    times = np.asarray(times, np.float64)
    cost = np.asarray(cost, np.float64)
    dt = float(times[1] - times[0]) if len(times) > 1 else 1.0
    steps = np.arange(len(cost))
    if stop is None and converged_time is not None:
        stop = {"reason": "settled", "converged_step": int(round(converged_time / dt))}
    panels = 2 + (detection is not None)
    fig = figure(6.4, 2.1 * panels + 0.9, dpi)
    axes = fig.subplots(panels, 1, sharex=True, squeeze=False)[:, 0]
    ax, tail = axes[0], axes[1]
    best = int(np.argmin(cost)) if len(cost) else 0
    ax.plot(steps, cost, color="#1f4e9c", linewidth=1.6, label="H")
    if len(cost):
        ax.plot([best], [cost[best]], marker="o", color="#1f4e9c", linestyle="none",
                label=f"lowest H = {cost[best]:.4g} at step {best}")
    if len(cost) and np.all(cost > 0):
        ax.set_yscale("log")
        if cost.max() < 10 * cost.min():       # less than a decade: label the minor ticks plainly
            ax.yaxis.set_minor_formatter(FormatStrFormatter("%.4g"))
            ax.yaxis.set_major_formatter(FormatStrFormatter("%.4g"))
    ax.set_ylabel(f"H ({COST_UNITS})")
    excess = cost - (cost[best] if len(cost) else 0.0)
    shown = excess > 0
    tail.plot(steps[shown], excess[shown], color="#6a3d9a", linewidth=1.3, marker=".", markersize=2.5,
              label="H − lowest H")
    if shown.any():
        tail.set_yscale("log")
        tail.yaxis.set_major_locator(LogLocator(numticks=6))
    tail.set_ylabel(f"H − lowest ({COST_UNITS})")
    if detection is not None:
        ax3 = axes[2]
        ax3.plot(steps, detection, color="#b5451b", linewidth=1.6, label="detection value")
        ax3.set_ylabel("detection value")
        twin = ax3.twinx()
        twin.plot(steps, 100 * np.asarray(covered), color="#2e7d32", linewidth=1.2, linestyle=":",
                  label="covered %")
        twin.set_ylabel("covered (%)")
        lines = ax3.get_lines() + twin.get_lines()
        ax3.legend(lines, [line.get_label() for line in lines], fontsize=8, loc="lower right")
    if stop is not None:
        _mark_stop(axes, stop, len(cost) - 1)
    for a in axes:
        a.grid(True, which="major", alpha=0.3)
    ax.legend(fontsize=8, loc="upper right")
    tail.legend(fontsize=8, loc="upper right")
    axes[-1].set_xlabel(f"step (1 step = {dt:g} s)")
    axes[-1].set_xlim(0, max(1, len(cost) - 1))
    if title:
        fig.suptitle(title, fontsize=10)
    fig.text(0.01, 0.005, COST_NOTE, fontsize=6.5, color="#555555", ha="left", va="bottom")
    fig.subplots_adjust(left=0.13, right=0.87 if detection is not None else 0.96, top=0.92,
                        bottom=0.55 / (2.1 * panels + 0.9), hspace=0.12)
    return fig


def shares_figure(times, shares, targets, *, names=None, tol: float = 0.01, balanced_step=None,
                  title: str = "", dpi: int = 150):
    """Each robot's share of the density's mass against its target: above, the relative
    error share / target - 1 per robot over the run (a symmetric log axis, linear within
    the ``tol`` band, shaded); below, the final shares as bars and the targets as black
    ticks, coloured by kind (``names``, one per robot) when there are several."""
    from matplotlib.lines import Line2D

    times = np.asarray(times, np.float64)
    shares = np.asarray(shares, np.float64).reshape(len(times), -1)
    targets = np.asarray(targets, np.float64)
    n = shares.shape[1]
    kinds = list(dict.fromkeys(names)) if names is not None else [""]
    kind_of = np.array([kinds.index(k) for k in names]) if names is not None else np.zeros(n, np.int64)
    colours = np.asarray(cell_colors(max(n, 1)), np.float64) / 255 * 0.8   # darkened for lines
    fig = figure(6.4, 5.4, dpi)
    err_ax, bar_ax = fig.subplots(2, 1)
    error = 100 * (shares / targets - 1)
    for i in range(n):
        err_ax.plot(times, error[:, i], color=colours[i], linewidth=1.0)
    err_ax.axhspan(-100 * tol, 100 * tol, color="#2e7d32", alpha=0.15, linewidth=0,
                   label=f"within {100 * tol:g} % of the target")
    if balanced_step is not None:
        err_ax.axvline(times[balanced_step], color="#2e7d32", linestyle="--", linewidth=1.1,
                       label=f"all within from t = {times[balanced_step]:g} s")
    err_ax.set_yscale("symlog", linthresh=100 * tol)
    err_ax.set_xlabel("time (s)")
    err_ax.set_ylabel("share / target − 1 (%)")
    err_ax.legend(fontsize=8, loc="upper right")
    x = np.arange(n)
    kind_colours = np.array(["#4c78a8", "#f58518", "#54a24b", "#b279a2", "#9d755d", "#e45756"])
    bar_ax.bar(x, 100 * shares[-1], color=kind_colours[kind_of % len(kind_colours)], width=0.7)
    bar_ax.plot(x, 100 * targets, linestyle="none", marker="_", markersize=14, markeredgewidth=2, color="black")
    handles = [Line2D([], [], linestyle="none", marker="_", markersize=10, markeredgewidth=2, color="black",
                      label="target")]
    handles += [Line2D([], [], linestyle="none", marker="s", color=kind_colours[k % len(kind_colours)],
                       label=f"share: {name}" if name else "final share") for k, name in enumerate(kinds)]
    bar_ax.legend(handles=handles, fontsize=8, loc="upper right")
    bar_ax.set_xticks(x if n <= 30 else x[::max(1, n // 15)])
    bar_ax.set_xlabel("robot")
    bar_ax.set_ylabel("share of the mass (%)")
    bar_ax.set_ylim(0, 100 * max(shares[-1].max(initial=0), targets.max(initial=0)) * 1.35)
    if title:
        fig.suptitle(title, fontsize=10)
    fig.subplots_adjust(left=0.12, right=0.97, top=0.92, bottom=0.1, hspace=0.38)
    return fig


def _mark_stop(axes, stop: dict, last_step: int) -> None:
    reason = stop.get("reason")
    words = stop_words(reason, last_step, converged_step=stop.get("converged_step"), cycle=stop.get("cycle"),
                       limit=stop.get("limit"))
    for k, a in enumerate(axes):
        label = words if k == 0 else None
        if reason == "settled":
            a.axvline(stop["converged_step"], color="#2e7d32", linestyle="--", linewidth=1.1, label=label)
        elif reason == "cycle":
            a.axvspan(stop["cycle"][0], last_step, color="#e6550d", alpha=0.15, linewidth=0, label=label)
        else:
            a.axvline(last_step, color="#888888", linestyle=":", linewidth=1.1, label=label)


__all__ = ["cell_colors", "label_image", "free_view", "figure", "save_figure", "save_png", "cost_figure", "shares_figure",
           "stop_words",
           "partition_figure", "run_figure", "partition_png", "AnimationWriter", "GifStream", "FramePipe",
           "FrameRenderer", "CellColouring", "Trails", "neighbors_of", "CELL_PALETTE", "OBSTACLE_RGB",
           "UNREACHABLE_RGB", "DROPPED_RGB"]
