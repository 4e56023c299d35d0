"""Section 'render': how fast pictures are drawn and written.

* Frames per second against map size: one animation frame (600 px panel, 100 dpi, with
  trails, starts, goals, robots) drawn by :class:`gridcov.frames.FrameRenderer`, then
  encoded into the streamed GIF and the MP4, on office maps of 256^2 to 2048^2 cells
  with 32 robots; against the same frame drawn the way gridcov did before (one
  matplotlib figure whose artists are updated, rendered by Agg), the peer a user has.
* The Nav2 warehouse with 100 robots, run to its stop rule: the steps' time against the
  CPU time the picture thread spent (animation, snapshots, stills, cost plot), and the
  run's wall time with and without pictures.
"""

from __future__ import annotations

import tempfile
import time
from pathlib import Path

import numpy as np

import gridcov
from gridcov import frames, marks
from gridcov.stepping import StopRule
from gridcov.encode import AnimationWriter
from gridcov.run_pictures import RunPictures

from . import peers
from .suite import ROOT, load_fields, measured, sites_on, synthetic_map, timed

WAREHOUSE = ROOT / "maps/ros/nav2_warehouse/warehouse.yaml"


def _states(grid, n, steps):
    grid, start = sites_on(grid, n)
    team = gridcov.Coverage(grid, start, method="dijkstra", max_speed=1.0)
    out = [team.step() for _ in range(steps)]
    return grid, start, out


def frame_case(n_cells: int, robots: int, repeats: int, steps: int = 12) -> dict:
    grid, start, states = _states(synthetic_map("office", n_cells), robots, steps)
    trails = marks.Trails(start)
    for s in states[:-1]:
        trails.add(s.paths)
    last = states[-1]
    renderer = frames.FrameRenderer(grid, robots)
    renderer.chrome()
    renderer.colouring.update(robots, last.partition.neighbors)
    kwargs = dict(positions=last.positions, goals=last.goals, starts=start, trails=trails, title="t = 11 s, H = 1")

    peer = peers.MatplotlibFrame(grid, robots)
    polylines = [a[0] for a in trails.arrays()]

    def matplotlib_frame():
        return peer.draw(last.partition.labels, last.positions, last.goals, polylines, "t = 11 s, H = 1")

    pictures = [renderer.draw(s.partition.labels, neighbors=s.partition.neighbors, **kwargs) for s in states]
    h, w = (d - d % 2 for d in pictures[0].shape[:2])        # the sizes the encoders take
    pictures = [np.ascontiguousarray(p[:h, :w]) for p in pictures]
    with tempfile.TemporaryDirectory() as tmp:
        writer = AnimationWriter(Path(tmp) / "a.gif", Path(tmp) / "a.mp4", key_colors=renderer.key_colors(),
                                 palette_sample=renderer.palette_sample())
        writer.add(pictures[0])
        gif_times, mp4_times = [], []
        for _ in range(max(1, repeats // 3)):
            for p in pictures[1:]:
                t = time.perf_counter()
                writer.gif.add(p)
                gif_times.append(time.perf_counter() - t)
                if writer._video is not None:
                    t = time.perf_counter()
                    writer._video.write(p[:, :, ::-1])
                    mp4_times.append(time.perf_counter() - t)
        writer.abort()
    timing = timed({"draw": lambda: renderer.draw(last.partition.labels, **kwargs), "matplotlib": matplotlib_frame},
                   repeats)
    t = timing.best
    gif_s = float(np.median(gif_times))
    mp4_s = float(np.median(mp4_times)) if mp4_times else float("nan")
    total = t["draw"] + gif_s + (mp4_s if mp4_times else 0.0)
    return {"case": f"office {n_cells}x{n_cells}, {robots} robots", "cells": grid.shape[0] * grid.shape[1],
            "frame px": f"{renderer.size[1]}x{renderer.size[0]}", "draw ms": 1e3 * t["draw"],
            "gif ms": 1e3 * gif_s, "mp4 ms": 1e3 * mp4_s, "frames/s": 1.0 / total,
            "matplotlib ms": 1e3 * t["matplotlib"], "draw speed-up": t["matplotlib"] / t["draw"],
            **load_fields(timing.load, threads=timing.threads)}


def warehouse_case(robots: int = 100, iterations: int = 300, rounds: int = 3) -> dict:
    grid = gridcov.load_map(WAREHOUSE).largest_component()
    start = gridcov.start_positions(grid, robots, "random", seed=0)

    def run(mode: str):
        team = gridcov.Coverage(grid, start, method="dijkstra", max_speed=1.0)
        rule = StopRule(0.01, 3, start)
        with tempfile.TemporaryDirectory() as tmp:
            pics = None if mode == "none" else RunPictures(tmp, grid, start, name="warehouse", iterations=iterations,
                                                           snapshots=(5, 15, 40), threaded=mode == "thread")
            t0 = time.perf_counter()
            steps_s, costs = 0.0, []
            for k in range(iterations):
                ts = time.perf_counter()
                step = team.step()
                steps_s += time.perf_counter() - ts
                costs.append(step.cost)
                if pics is not None:
                    pics.state(k, step.partition, step.positions, step.goals, step.cost)
                    pics.moved(step.paths)
                if rule.update(step.moved.max(), step.new_positions):
                    break
            final = team.partition
            costs.append(final.cost)
            cpu = {}
            if pics is not None:
                cpu = pics.finish(final, team.positions, team.goals(final), np.array(costs), reason=rule.reason,
                                  converged_step=rule.converged_step, cycle=rule.cycle)["timings"]
            wall = time.perf_counter() - t0
        return {"steps": len(costs) - 1, "steps_s": steps_s, "wall_s": wall, "cpu": cpu,
                "frames": pics.frames if pics else 0}

    run("none")                                     # compile and cache warm-up
    def interleaved():                              # the same load for every mode
        runs = {m: [] for m in ("none", "serial", "thread")}
        for _ in range(rounds):
            for mode in runs:
                runs[mode].append(run(mode))
        return runs

    runs, load = measured(interleaved)
    med = lambda mode, key: float(np.median([r[key] for r in runs[mode]]))
    cpu = {k: float(np.median([r["cpu"][k] for r in runs["thread"]])) for k in runs["thread"][0]["cpu"]}
    drawing = sum(cpu.values())
    steps_alone = med("none", "steps_s")
    return {"case": f"warehouse (Nav2, 0.03 m) {grid.shape[0]}x{grid.shape[1]}, {robots} robots",
            "steps": runs["none"][0]["steps"], "frames": runs["thread"][0]["frames"],
            "steps s": steps_alone, "picture CPU s": drawing,
            "of which frames s": cpu["frames_s"], "stills s": cpu["stills_s"], "plots s": cpu["plots_s"],
            "setup s": cpu["setup_s"], "drawing / steps": drawing / steps_alone,
            "wall s, no pictures": med("none", "wall_s"), "wall s, pictures in turn": med("serial", "wall_s"),
            "wall s, pictures on a thread": med("thread", "wall_s"), **load_fields(load)}


def section_render(quick: bool, repeats: int) -> list:
    sizes = (256, 1024) if quick else (256, 512, 1024, 2048)
    rows = [frame_case(n, 32, repeats) for n in sizes]
    rows.append(warehouse_case(rounds=1 if quick else 3))
    return rows
