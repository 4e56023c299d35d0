"""Heterogeneous teams and moving densities: what weighted cells cost, how fast the
balancing rule balances, and what a moving hotspot does to coverage.

    python benchmarks/bench_heterogeneous.py                  # all sections, prints markdown
    python benchmarks/bench_heterogeneous.py --only cells     # one section
    python benchmarks/bench_heterogeneous.py --out report.md  # also writes it (refuses to overwrite)

Sections:
  cells     weighted partitions (power, multiplicative) against the plain partition of the
            same sites, Dijkstra and fast marching, medians of interleaved repeats; and the
            cells the weighted fronts pop, per free cell.
  anyangle  weighted cells on the any-angle engine against its plain partition, and the
            share of free cells whose owner is the weighted Dijkstra cells' owner.
  balance   the balancing rule on the bundled building maps: steps until every robot's mass
            share is within 1 % of its target, and the shares then.
  hotspot   a hotspot crossing the office map: detection value and covered fraction over time
            for plain re-targeting, the TVD-D1 feed-forward and a team that ignores the motion.

Every table carries the machine's load average while it ran: on a shared machine the
ratios, taken in one run, hold better than the seconds.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

import gridcov  # noqa: E402
from gridcov._atomic import write_text  # noqa: E402

from benchmarks.suite import interleaved  # noqa: E402


def load_note() -> str:
    one, five, _ = os.getloadavg()
    return f"load average {one:.1f} (1 min), {five:.1f} (5 min) on {os.cpu_count()} cores"


def timed(funcs: dict, repeats: int) -> dict:
    """Median seconds of each function, interleaved round by round, after a warm-up (the
    suite's rounds, without its waiting for an idle machine)."""
    for f in funcs.values():
        f()
    return {k: float(np.median(v)) for k, v in interleaved(funcs, repeats).items()}


def building_maps(quick: bool) -> dict:
    maps = {"office (maps/office.yaml)": ROOT / "maps/office.yaml",
            "willow (ROS, 0.1 m)": ROOT / "maps/ros/willow_2010/willow-2010-02-18-0.10.yaml"}
    if not quick:
        maps.update({"intel (SLAM, 0.05 m)": ROOT / "maps/slam/intel.yaml",
                     "small house (ROS)": ROOT / "maps/ros/aws_small_house/map.yaml",
                     "warehouse (Nav2, 0.03 m)": ROOT / "maps/ros/nav2_warehouse/warehouse.yaml"})
    return {name: gridcov.load_map(path).largest_component() for name, path in maps.items()}


def front_work(grid, sites, weights, kind) -> float:
    """Cells the weighted fronts set, per free cell (one group, as on one core)."""
    from gridcov import config
    from gridcov import weighted

    counts = []
    original = weighted.kernel.reset_front

    def counting(dist, seen, touched, n):
        counts.append(int(n))
        original(dist, seen, touched, n)

    threads, config.THREADS = config.THREADS, 1
    weighted.kernel.reset_front = counting
    try:
        gridcov.geodesic_voronoi(grid, sites, method="dijkstra", weights=weights, kind=kind)
    finally:
        weighted.kernel.reset_front = original
        config.THREADS = threads
    return sum(counts) / grid.free_count


def section_cells(quick: bool, repeats: int) -> str:
    grids = building_maps(quick)
    grids["office 1024 x 1024 (synthetic, 0.05 m)"] = gridcov.synthetic.office(51.2, 51.2, 0.05)
    rows = []
    note = load_note()
    for name, grid in grids.items():
        for n in ((12,) if quick else (12, 64)):
            sites = gridcov.start_positions(grid, n, seed=1)
            rng = np.random.default_rng(2)
            # power weights of the order of a cell's area; multiplicative within a factor 2
            area = grid.free_count * grid.cell_area / n
            power = rng.uniform(0.0, 1.0, n) * area
            mult = rng.uniform(0.7, 1.4, n)
            funcs = {
                "plain": lambda: gridcov.geodesic_voronoi(grid, sites, method="dijkstra"),
                "power": lambda: gridcov.geodesic_voronoi(grid, sites, method="dijkstra", weights=power),
                "mult": lambda: gridcov.geodesic_voronoi(grid, sites, method="dijkstra", weights=mult, kind="multiplicative"),
            }
            fmm_too = grid.shape[0] * grid.shape[1] <= 300_000 and n <= 12
            if fmm_too:
                funcs["fmm plain"] = lambda: gridcov.geodesic_voronoi(grid, sites, method="fmm")
                funcs["fmm power"] = lambda: gridcov.geodesic_voronoi(grid, sites, method="fmm", weights=power)
            t = timed(funcs, repeats)
            rows.append(f"| {name} | {grid.shape[0]} x {grid.shape[1]} | {n} | {t['plain'] * 1e3:.1f} | "
                        f"{t['power'] * 1e3:.1f} ({t['power'] / t['plain']:.1f}x) | "
                        f"{t['mult'] * 1e3:.1f} ({t['mult'] / t['plain']:.1f}x) | "
                        f"{front_work(grid, sites, power, 'power'):.2f} / "
                        f"{front_work(grid, sites, mult, 'multiplicative'):.2f} | "
                        + (f"{t['fmm plain'] * 1e3:.0f} / {t['fmm power'] * 1e3:.0f} "
                           f"({t['fmm power'] / t['fmm plain']:.1f}x) |" if fmm_too else "- |"))
            print(rows[-1], flush=True)
    head = ("| map | cells | robots | plain Dijkstra ms | power ms (ratio) | multiplicative ms (ratio) | "
            "front cells per free cell, power / mult. | fmm plain / power ms (ratio) |\n"
            "|---|---|---|---|---|---|---|---|")
    return (f"### Weighted cells against plain ones\n\n{head}\n" + "\n".join(rows) +
            f"\n\nMedians of {repeats} interleaved runs; {note} (at the start). Power weights uniform in "
            "[0, free area / robots] m^2, multiplicative in [0.7, 1.4]. Weighted Dijkstra includes its "
            "plain pre-pass; fast marching marches every robot alone (both cores).\n")


def section_anyangle(quick: bool, repeats: int) -> str:
    """Weighted cells on the any-angle engine (one lone flood per robot, each keeping its
    taut paths) against its plain partition, and how far the weighted cells are from the
    weighted Dijkstra cells of the same weights (the engines' metrics differ)."""
    grids = building_maps(True)
    if not quick:
        grids["small house (ROS)"] = gridcov.load_map(ROOT / "maps/ros/aws_small_house/map.yaml").largest_component()
    rows = []
    note = load_note()
    for name, grid in grids.items():
        n = 12
        sites = gridcov.start_positions(grid, n, seed=1)
        rng = np.random.default_rng(2)
        power = rng.uniform(0.0, 1.0, n) * grid.free_count * grid.cell_area / n
        mult = rng.uniform(0.7, 1.4, n)
        funcs = {
            "plain": lambda: gridcov.geodesic_voronoi(grid, sites, method="anyangle"),
            "power": lambda: gridcov.geodesic_voronoi(grid, sites, method="anyangle", weights=power),
            "mult": lambda: gridcov.geodesic_voronoi(grid, sites, method="anyangle", weights=mult,
                                                     kind="multiplicative"),
        }
        t = timed(funcs, repeats)
        agree = []
        for w, kind in ((power, "power"), (mult, "multiplicative")):
            a = gridcov.geodesic_voronoi(grid, sites, method="anyangle", weights=w, kind=kind).labels
            d = gridcov.geodesic_voronoi(grid, sites, method="dijkstra", weights=w, kind=kind).labels
            agree.append(100 * float((a == d)[grid.free].mean()))
        rows.append(f"| {name} | {grid.shape[0]} x {grid.shape[1]} | {n} | {t['plain'] * 1e3:.0f} | "
                    f"{t['power'] * 1e3:.0f} ({t['power'] / t['plain']:.1f}x) | "
                    f"{t['mult'] * 1e3:.0f} ({t['mult'] / t['plain']:.1f}x) | {agree[0]:.1f} % / {agree[1]:.1f} % |")
        print(rows[-1], flush=True)
    head = ("| map | cells | robots | plain any-angle ms | power ms (ratio) | multiplicative ms (ratio) | "
            "free cells with the Dijkstra owner, power / mult. |\n|---|---|---|---|---|---|---|")
    return (f"### Weighted cells on the any-angle engine\n\n{head}\n" + "\n".join(rows) +
            f"\n\nMedians of {repeats} interleaved runs; {note} (at the start). Weights as above; "
            "every robot flooded alone (both cores), each keeping its taut paths.\n")


def balance_case(grid, kind: str, n: int, seed: int, iterations: int) -> dict:
    speeds = np.array([1.0, 2.0, 1.5] * (n // 3))
    start = gridcov.start_positions(grid, n, seed=seed)
    t = time.perf_counter()
    team = gridcov.Coverage(grid, start, method="dijkstra", max_speed=speeds, capacity="speed", kind=kind)
    run = team.run(iterations)
    seconds = time.perf_counter() - t
    error = np.abs(run.shares / run.targets - 1.0).max(axis=1)
    trials = team.last_record.extra("balance_partitions")
    return {"stop": run.stop_reason, "settled": run.converged_step, "balanced": run.balanced_step,
            "error": float(error[-1]), "worst_after": float(error[run.balanced_step:].max())
            if run.balanced_step is not None else float("nan"),
            "trials": float(np.mean(trials)) if trials else 0.0, "steps": run.steps, "seconds": seconds}


def section_balance(quick: bool, repeats: int) -> str:
    note = load_note()
    rows = []
    n = 12
    for name, grid in building_maps(quick).items():
        for kind in ("power", "multiplicative"):
            r = balance_case(grid, kind, n, seed=3, iterations=300)
            rows.append(f"| {name} | {kind} | {r['stop']} | {r['settled']} | {r['balanced']} | "
                        f"{100 * r['error']:.2f} % | {r['trials']:.1f} | {r['seconds']:.0f} |")
            print(rows[-1], flush=True)
    seeds = range(3) if quick else range(6)
    robust = []
    for name in ("office (maps/office.yaml)", "willow (ROS, 0.1 m)"):
        grid = building_maps(True)[name]
        for n_robots in (6, 12):
            cases = [balance_case(grid, "power", n_robots, seed, 200) for seed in seeds]
            settled = [c for c in cases if c["stop"] == "settled"]
            robust.append(f"| {name} | {n_robots} | {len(settled)} / {len(cases)} | "
                          + (f"{int(np.median([c['settled'] for c in settled]))}" if settled else "-")
                          + " | " + ", ".join(f"{c['stop']} {c['settled'] if c['settled'] is not None else ''}"
                                              .strip() for c in cases) + " |")
            print(robust[-1], flush=True)
    head = ("| map | cells | stop | settled at step | balanced from step | largest share error at the end | "
            "partitions per step | seconds |\n|---|---|---|---|---|---|---|---|")
    head2 = "| map | robots | settled | median settling step | each start |\n|---|---|---|---|---|"
    return (f"### Balancing work: shares proportional to top speed\n\n{head}\n" + "\n".join(rows) +
            f"\n\n12 robots, top speeds 1, 2 and 1.5 m/s (four of each), capacity = speed, random start "
            f"seed 3, at most 300 steps; 'balanced from' is the first step from which every share stays "
            f"within 1 % of its target; 'partitions per step' counts the balancing trials. {note} (at "
            f"the start).\n\nPower cells over several starts (seeds {seeds.start}..{seeds.stop - 1}, at most "
            f"200 steps):\n\n{head2}\n" + "\n".join(robust) + "\n")


def tracking_run(grid, start, moving, mode: str, steps: int, sensing, dt: float = 1.0):
    """Detection value and covered fraction against the true density at every step, for a
    team that re-targets ("plain"), adds the feed-forward ("tvd-d1") or ignores the motion
    ("static": the density at t = 0 throughout)."""
    import dataclasses

    density = moving.at(grid, 0.0) if mode == "static" else moving
    team = gridcov.Coverage(grid, start, method="dijkstra", density=density, max_speed=1.0, dt=dt,
                            feedforward=mode if mode in ("tvd-d1", "dcdt") else None)
    detection, covered = [], []
    for k in range(steps + 1):
        part = team.partition
        truth = dataclasses.replace(part, density=moving.at(grid, k * dt))
        detection.append(sensing.detection(truth))
        covered.append(sensing.covered_fraction(truth))
        if k < steps:
            team.step()
    return np.array(detection), np.array(covered)


def section_hotspot(quick: bool, repeats: int) -> str:
    from gridcov.moving import MovingGaussians

    note = load_note()
    grid = gridcov.load_map(ROOT / "maps/office.yaml").largest_component()
    sensing = gridcov.Sensing(1.5, "none")
    start = gridcov.start_positions(grid, 10, seed=2)
    parts = []
    for speed in ((0.1,) if quick else (0.1, 0.3)):
        crossing = 18.0 / speed
        steps = int(crossing) + 20
        moving = MovingGaussians([[1.0, 5.0], [19.0, 5.0]], sigma=1.5, baseline=0.005, speed=speed)
        results = {mode: tracking_run(grid, start, moving, mode, steps, sensing)
                   for mode in ("plain", "tvd-d1", "dcdt", "static")}
        times = [int(round(f * crossing)) for f in (0.0, 0.25, 0.5, 0.75, 1.0)] + [steps]
        head = ("| team | " + " | ".join(f"t = {t} s" for t in times) + " | mean over the crossing |\n|---|"
                + "---|" * (len(times) + 1))
        rows = []
        for label, idx in (("detection value", 0), ("covered fraction", 1)):
            for mode, name in (("plain", "re-targeting"), ("tvd-d1", "TVD-D1 feed-forward"),
                               ("dcdt", "dc/dt term only"), ("static", "ignores the motion")):
                series = results[mode][idx]
                rows.append(f"| {label}, {name} | " + " | ".join(f"{series[t]:.3f}" for t in times) +
                            f" | {series[:int(crossing) + 1].mean():.3f} |")
        parts.append(f"Hotspot at {speed:g} m/s (crossing in {crossing:.0f} s):\n\n{head}\n" + "\n".join(rows))
        print(parts[-1], flush=True)
    return ("### A hotspot crossing the office map\n\n" + "\n\n".join(parts) +
            "\n\n10 robots (random start, seed 2) at 1 m/s on maps/office.yaml; the hotspot is a Gaussian "
            "(sigma 1.5 m, baseline 0.005 per m^2) moving from (1, 5) to (19, 5) m along the corridor. Values "
            "are taken against the true density at each step: detection value sum_i int_{V_i} f(d) phi with "
            "f = 1 within 1.5 m (the mass seen), covered fraction = that over all the mass. "
            f"{note} (at the start).\n")


SECTIONS = {"cells": section_cells, "anyangle": section_anyangle, "balance": section_balance,
            "hotspot": section_hotspot}


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--only", default=",".join(SECTIONS), help="comma-separated sections")
    parser.add_argument("--quick", action="store_true", help="fewer maps and sizes")
    parser.add_argument("--repeats", type=int, default=7)
    parser.add_argument("--out", type=Path)
    args = parser.parse_args(argv)
    chosen = [s.strip() for s in args.only.split(",") if s.strip()]
    unknown = set(chosen) - set(SECTIONS)
    if unknown:
        parser.error(f"--only: unknown section(s) {', '.join(sorted(unknown))}; expected some of "
                     f"{', '.join(SECTIONS)}")
    if args.out is not None and args.out.exists():
        parser.error(f"--out: {args.out} exists; give a new file name")
    parts = [SECTIONS[name](args.quick, args.repeats) for name in chosen]
    text = "\n".join(parts)
    print(text)
    if args.out is not None:
        write_text(args.out, text)


if __name__ == "__main__":
    main()
