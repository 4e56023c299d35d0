"""The parts of a picture that never change from frame to frame, drawn once by matplotlib:
axes in metres around each panel, the legend and the density's colour bar."""

from __future__ import annotations

import numpy as np

from .palette import DENSITY_CMAP, DROPPED_RGB, OBSTACLE_RGB, ROBOT_MARKERS, TRAIL_DARK, UNREACHABLE_RGB


def draw_chrome(r) -> np.ndarray:
    """The sheet of renderer ``r`` with no partition on it: white panels, axes in metres,
    the legend and the colour bar, drawn by matplotlib."""
    height, width = r.size
    if not (r.axes or r.legend):
        return np.full((height, width, 3), 255, np.uint8)
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(width / r.dpi, height / r.dpi), dpi=r.dpi, facecolor="white")
    FigureCanvasAgg(fig)
    if r.axes:
        for p in r.panels:
            ax = fig.add_axes((p.left / width, (height - p.top - p.height) / height,
                               p.width / width, p.height / height))
            ax.set_xlim(p.view[0], p.view[1])
            ax.set_ylim(p.view[2], p.view[3])
            ax.set_xlabel("x (m)", fontsize=8)
            ax.set_ylabel("y (m)", fontsize=8)
            ax.tick_params(labelsize=7, direction="out")
            for spine in ax.spines.values():
                spine.set_visible(False)
            ax.patch.set_visible(False)
    if r.legend:
        _draw_legend(r, fig, width, height)
    fig.canvas.draw()
    return np.asarray(fig.canvas.buffer_rgba())[:, :, :3].copy()

def legend_handles(r) -> list:
    """matplotlib artists for the legend, sized like the marks on the panels."""
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    k = r.dpi / 72           # pixels per point
    dot = 2 * r.dot_r / k
    number = " (number)" if r.numbers else ""
    robots = [Line2D([], [], linestyle="none", marker=ROBOT_MARKERS[j % len(ROBOT_MARKERS)], markersize=dot,
                     markerfacecolor="black", markeredgecolor="white", markeredgewidth=0.6,
                     label=(f"robot: {name}" if name else "robot") + number)
              for j, name in enumerate(r.kind_names or [""])]
    marks = {
        "goal": Line2D([], [], linestyle="none", marker="+", markersize=2 * r.plus_r / k, color="black",
                       markeredgewidth=1.2, label="goal (centroid)"),
        "start": Line2D([], [], linestyle="none", marker="s", markersize=dot * 0.8, markerfacecolor="none",
                        markeredgecolor="black", markeredgewidth=0.7, label="start"),
        "trail": Line2D([], [], color=np.array(TRAIL_DARK) / 255, linewidth=r.line_w / k * 1.2, label="trail"),
    }
    handles = [h for m in r.marks for h in (robots if m == "robot" else [marks[m]])] + [
        Patch(facecolor=np.array(UNREACHABLE_RGB) / 255, label="unreachable"),
        Patch(facecolor=np.array(OBSTACLE_RGB) / 255, label="obstacle"),
    ]
    if r.dropped is not None:
        handles.append(Patch(facecolor=np.array(DROPPED_RGB) / 255, label="dropped component"))
    return handles

def density_mappable(r):
    """A matplotlib ScalarMappable of the heat map's colours and range, for a colour bar."""
    from matplotlib import cm, colors

    return cm.ScalarMappable(norm=colors.Normalize(*r.density_range), cmap=DENSITY_CMAP)

def _draw_legend(r, fig, width, height) -> None:
    handles = legend_handles(r)
    top = r.panels[0].top
    fig.legend(handles=handles, loc="upper left", fontsize=8, frameon=False, handlelength=1.6,
               borderaxespad=0, bbox_to_anchor=((r.side_left + 0.02 * r.dpi) / width, 1 - top / height))
    if r.show_density:
        legend_h = round((0.28 + 0.19 * r.legend_count()) * r.dpi)
        bar_top = top + legend_h
        bottom_px = max(r.panels[0].top + r.panels[0].height, bar_top + round(1.1 * r.dpi) -
                        round(0.1 * r.dpi))
        bar_h = max(round(0.6 * r.dpi), bottom_px - bar_top)
        cax = fig.add_axes(((r.side_left + 0.1 * r.dpi) / width, (height - bar_top - bar_h) / height,
                            0.14 * r.dpi / width, bar_h / height))
        bar = fig.colorbar(density_mappable(r), cax=cax)
        bar.set_label("density", fontsize=8)
        bar.ax.tick_params(labelsize=7)
        bar.outline.set_linewidth(0.5)

# frames


__all__ = ["draw_chrome", "legend_handles", "density_mappable"]
