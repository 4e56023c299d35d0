"""The pictures of a run, drawn while it runs.

:class:`RunPictures` is fed the state after every step (the partition, positions, goals,
cost) and the paths travelled; a worker thread draws and encodes the animation frame,
and the snapshots when their time comes, while the caller computes the next step. At the
end :meth:`RunPictures.finish` draws the final partition, the snapshot sheet and the cost
plot, and closes the animation. Nothing but the frame being encoded and the snapshot
sheet is held in memory.

Which steps are frames is fixed before the run from its step budget: every
``ceil((iterations + 1) / max_frames)``-th step, and the last state always; so a run and
``gridcov render`` of its folder draw the same frames.
"""

from __future__ import annotations

import contextlib
import math
import time
from pathlib import Path

import numpy as np

from .encode import AnimationWriter, FramePipe
from .frames import CellColouring, FrameRenderer, Trails
from .render import cost_figure, save_figure, save_png, shares_figure, stop_words

SNAPSHOT_GLOB = "snapshot_t*s.png"
ANIMATION_DPI = 100
ANIMATION_LONG_SIDE_PX = 600
STILL_LONG_SIDE_IN = 6.0


def snapshot_name(time_s: float) -> str:
    return f"snapshot_t{time_s:g}s.png"


def frame_stride(iterations: int, max_frames: int) -> int:
    """Steps between animation frames, so that a run of ``iterations`` steps has at most
    ``max_frames`` frames (plus its last state)."""
    return max(1, math.ceil((int(iterations) + 1) / max(1, int(max_frames))))


class RunPictures:
    """Draws a run's pictures into ``out`` as the run goes.

    Parameters
    ----------
    out : path
        The run folder.
    grid : GridMap
    start : (N, 2) array
        Start positions (drawn as squares; trails begin there).
    name : str
        The run's name, in titles.
    dt : float
        Seconds per step.
    iterations : int
        The step budget (which steps are frames, and the words "stopped at the step limit").
    snapshots : sequence of float
        Times (s) with a picture of their own and a panel in ``snapshots.png``.
    animation, mp4 : bool
        Write ``animation.gif`` and, where OpenCV can encode MPEG-4, ``animation.mp4``.
    fps, max_frames, dpi
        As in a scenario's ``[output]``; ``dpi`` is that of the stills.
    density, show_density, dropped, numbers, robot_scale, kinds
        See :class:`gridcov.frames.FrameRenderer`; a moving density (``show_density=True``:
        drawn even where its first state is uniform) is given again with each :meth:`state`
        and with :meth:`finish`, and the colour bar keeps the first one's range.
    threaded : bool
        Draw on a worker thread (the default); False draws in the caller's thread.
    clear_snapshots : bool
        Remove every ``snapshot_t*s.png`` in ``out`` first (default); a run folder passes
        False, having removed its own stale ones.

    Feed it with :meth:`state` (the state after ``t`` steps) and :meth:`moved` (the paths
    of the step that follows), then :meth:`finish`; :meth:`abort` on an error.
    """

    def __init__(self, out, grid, start, *, name: str, dt: float = 1.0, iterations: int = 300,
                 snapshots=(), animation: bool = True, mp4: bool = True, fps: float = 10.0,
                 max_frames: int = 301, dpi: int = 150, density=None, dropped=None, numbers=None,
                 robot_scale=None, threaded: bool = True, clear_snapshots: bool = True, show_density=None,
                 kinds=None):
        self.out = Path(out)
        self.grid = grid
        self.start = np.array(start, np.float64)
        self.n = len(self.start)
        self.name = name
        self.dt = float(dt)
        self.iterations = int(iterations)
        self.stride = frame_stride(iterations, max_frames)
        self.snapshots = list(dict.fromkeys(float(t) for t in snapshots))
        self.snapshot_steps = {t: int(round(t / self.dt)) for t in self.snapshots}
        self.animation, self.mp4, self.fps, self.dpi = bool(animation), bool(mp4), float(fps), int(dpi)
        self._options = dict(density=density, dropped=dropped, numbers=numbers, robot_scale=robot_scale,
                             show_density=show_density, kinds=kinds)
        self.kinds = None if kinds is None else list(kinds)
        self.colouring = CellColouring()
        self.trails = Trails(self.start)
        self.still = self.sheet_renderer = self.anim = self.writer = None
        self.sheet = None
        self.frames = 0
        self.drawn: list[str] = []
        self.notes: dict[str, str] = {}
        self.timings = {"setup_s": 0.0, "frames_s": 0.0, "stills_s": 0.0, "plots_s": 0.0}
        self._snapped: set[float] = set()
        self._wait_s = 0.0
        if clear_snapshots:      # a run folder removes only its own (its manifest says which)
            for stale in self.out.glob(SNAPSHOT_GLOB):
                stale.unlink()
        self.pipe = FramePipe(self._work, threaded=threaded)
        self._put(("setup",))

    # -- the caller's side: references only; the worker reads the partitions (they never change) --
    def state(self, t: int, partition, positions, goals, cost: float, *, density=None) -> None:
        """The state after ``t`` steps, for t = 0 .. T - 1 (the last one goes to :meth:`finish`):
        its ``partition`` (a :class:`gridcov.Partition`, or an object with ``labels`` and
        ``neighbors`` arrays that are not changed afterwards), ``positions`` and ``goals``
        (N, 2), ``cost``; ``density`` when it has changed since the last state (a moving one:
        copied only for the states that are drawn)."""
        frame = self.animation and t % self.stride == 0
        snaps = [s for s, k in self.snapshot_steps.items() if k == t]
        if not (frame or snaps):     # not drawn; the colouring still follows the cells
            self._put(("keep", partition))
            return
        if density is not None:
            self._put(("density", np.array(density, np.float64)))
        self._put(("state", t, partition, np.array(positions), np.array(goals), float(cost), frame, snaps))

    def moved(self, paths) -> None:
        """The polylines (one per robot) travelled by the step after the last state."""
        self._put(("moved", [np.array(p) for p in paths]))

    def _put(self, item) -> None:
        t0 = time.perf_counter()
        self.pipe.put(item)
        self._wait_s += time.perf_counter() - t0

    def finish(self, final_partition, positions, goals, cost_series, *, reason: str, converged_step=None,
               cycle=None, detection=None, covered=None, density=None, shares=None, targets=None,
               balance_tol: float = 0.01, balanced_step=None) -> dict:
        """Draw the final state and the plots; wait for the worker. ``cost_series`` (T + 1,)
        is H after every step; ``density`` the final state's (a moving one); ``shares``
        (T + 1, N) and ``targets`` (N,) each robot's share of the mass and its target (a
        balanced team: drawn in ``shares.png``, with the ``balance_tol`` band and the
        ``balanced_step``). Returns {"drawn": file names, "notes": {what: why},
        "timings": thread CPU seconds of setup, frames, stills and plots, "wait_s": time the
        caller waited}."""
        t0 = time.perf_counter()
        if density is not None:
            self._put(("density", np.array(density, np.float64)))
        balance = None if shares is None or targets is None else \
            (np.array(shares, np.float64), np.array(targets, np.float64), float(balance_tol), balanced_step)
        self.pipe.put(("final", len(cost_series) - 1, final_partition, np.array(positions), np.array(goals), np.asarray(cost_series, np.float64), reason,
                       converged_step, cycle, detection, covered, balance))
        self.pipe.close()
        self._wait_s += time.perf_counter() - t0
        return {"drawn": list(self.drawn), "notes": dict(self.notes), "timings": dict(self.timings),
                "wait_s": self._wait_s}

    def abort(self) -> None:
        """Drop the animation and stop the worker (an error or an interruption)."""
        self.pipe.abort()
        if self.writer is not None:
            self.writer.abort()

    # -- the worker's side ------------------------------------------------------------------------
    @contextlib.contextmanager
    def _clock(self, key: str):
        t0 = time.thread_time()     # this thread's CPU time: what drawing costs, whatever else runs
        try:
            yield
        finally:
            self.timings[key] += time.thread_time() - t0

    def _work(self, item) -> None:
        kind = item[0]
        if kind == "setup":
            with self._clock("setup_s"):
                self._setup()
        elif kind == "moved":
            with self._clock("frames_s"):
                self.trails.add(item[1])
        elif kind == "density":
            with self._clock("frames_s"):
                for r in (self.still, self.sheet_renderer, self.anim):
                    if r is not None and r.show_density:
                        r.set_density(item[1])
        elif kind == "keep":
            with self._clock("frames_s"):
                self.colouring.update(self.n, item[1].neighbors)
        elif kind == "state":
            _, t, partition, positions, goals, cost, frame, snaps = item
            labels = partition.labels
            with self._clock("frames_s"):
                colours = self.colouring.palette[self.colouring.update(self.n, partition.neighbors)]
                if frame:
                    self._frame(t, labels, colours, positions, goals, cost)
            for s in snaps:
                title = f"t = {s:g} s, H = {cost:.4g}"
                self._snapshot(s, labels, colours, positions, goals, t, f"{self.name}: {title}", title)
        else:
            self._final(*item[1:])

    def _setup(self) -> None:
        common = dict(self._options, colouring=self.colouring)
        long_px = round(STILL_LONG_SIDE_IN * self.dpi)
        self.still = FrameRenderer(self.grid, self.n, long_side_px=long_px, dpi=self.dpi, **common)
        if self.snapshots:
            self.sheet_renderer = FrameRenderer(self.grid, self.n, panels=len(self.snapshots), long_side_px=long_px,
                                                dpi=self.dpi, **common)
        if self.animation:
            self.anim = FrameRenderer(self.grid, self.n, long_side_px=ANIMATION_LONG_SIDE_PX, dpi=ANIMATION_DPI,
                                      **common)
            self.anim.chrome()
            self.writer = AnimationWriter(self.out / "animation.gif", self.out / "animation.mp4" if self.mp4 else None,
                                          fps=self.fps, key_colors=self.anim.key_colors(),
                                          palette_sample=self.anim.palette_sample())

    def _frame(self, t, labels, colours, positions, goals, cost, suffix: str = "") -> None:
        title = f"{self.name}: t = {t * self.dt:g} s (step {t}), H = {cost:.4g}{suffix}"
        picture = self.anim.draw(labels, colours=colours, positions=positions, goals=goals,
                                 starts=self.start, trails=self.trails, step=t, title=title)
        self.writer.add(picture)
        self.frames += 1

    def _snapshot(self, time_s, labels, colours, positions, goals, t, title, panel_title) -> None:
        with self._clock("stills_s"):
            picture = self.still.draw(labels, colours=colours, positions=positions, goals=goals,
                                      starts=self.start, trails=self.trails, step=t, title=title)
            save_png(picture, self.out / snapshot_name(time_s))
            self.drawn.append(snapshot_name(time_s))
            if self.sheet is None:
                self.sheet = self.sheet_renderer.blank()
            self.sheet_renderer.paint(self.sheet, labels, colours=colours, positions=positions, goals=goals,
                                      starts=self.start, trails=self.trails, step=t, title=panel_title,
                                      panel=self.snapshots.index(time_s))
            self._snapped.add(time_s)

    def _final(self, steps, partition, positions, goals, cost, reason, converged_step, cycle,
               detection, covered, balance) -> None:
        labels, neighbors = partition.labels, partition.neighbors
        words = stop_words(reason, steps, converged_step=converged_step, cycle=cycle, limit=self.iterations)
        h = float(cost[-1])
        with self._clock("frames_s"):
            colours = self.colouring.palette[self.colouring.update(self.n, neighbors)]
            if self.writer is not None:
                self._frame(steps, labels, colours, positions, goals, h, f" ({words})")
                written = self.writer.close()
                self.drawn.append("animation.gif")
                if written["mp4"] is not None:
                    self.drawn.append("animation.mp4")
                elif self.mp4:
                    self.notes["mp4"] = written["mp4_note"]
                if self.stride > 1:
                    self.notes["animation"] = (f"{self.frames} of {steps + 1} steps shown: every {self.stride}th "
                                               f"step (max_frames) and the last")
        with self._clock("stills_s"):
            picture = self.still.draw(labels, colours=colours, positions=positions, goals=goals,
                                      starts=self.start, trails=self.trails, step=steps,
                                      title=f"{self.name}: t = {steps * self.dt:g} s, {self.n} robots, H = {h:.4g} "
                                            f"({words})")
            save_png(picture, self.out / "partition.png")
            self.drawn.insert(0, "partition.png")
        for s in self.snapshots:
            if s in self._snapped:
                continue
            if self.snapshot_steps[s] == steps:
                title = f"t = {s:g} s, H = {h:.4g}"
                full = f"{self.name}: {title}"
            else:       # a time after the run ended: its last state, and the words say so
                title = f"t = {s:g} s: the run ended at t = {steps * self.dt:g} s"
                full = f"{self.name}: t = {s:g} s: the run {words} (t = {steps * self.dt:g} s)"
            self._snapshot(s, labels, colours, positions, goals, steps, full, title)
        if self.sheet is not None:
            with self._clock("stills_s"):
                save_png(self.sheet, self.out / "snapshots.png")
                self.drawn.append("snapshots.png")
        with self._clock("plots_s"):
            stop = {"reason": reason, "converged_step": converged_step, "cycle": cycle, "limit": self.iterations}
            times = np.arange(len(cost)) * self.dt
            save_figure(cost_figure(times, cost, detection=detection, covered=covered, stop=stop,
                                    title=f"{self.name}: {self.n} robots, {words}", dpi=self.dpi),
                        self.out / "cost.png")
            self.drawn.append("cost.png")
            if balance is not None:
                shares, targets, tol, balanced_step = balance
                save_figure(shares_figure(np.arange(len(shares)) * self.dt, shares, targets, names=self.kinds,
                                          tol=tol, balanced_step=balanced_step,
                                          title=f"{self.name}: mass shares against their targets", dpi=self.dpi),
                            self.out / "shares.png")
                self.drawn.append("shares.png")
