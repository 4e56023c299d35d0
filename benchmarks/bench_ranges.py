"""Range-limited cells, relayed positions and the detection objective (issue 15).

    python benchmarks/bench_ranges.py                    # all sections, prints markdown
    python benchmarks/bench_ranges.py --only sweep       # one section
    python benchmarks/bench_ranges.py --out report.md    # also writes it (refuses to overwrite)
    python benchmarks/bench_ranges.py --only sweep --plot docs/range_modes.png

Sections:
  partition  partition time against the radius r on a 1024 x 1024 office (64 and 256 sites),
             both engines, against the unlimited partition and scipy's csgraph Dijkstra with
             its ``limit`` (the same cutoff), medians of interleaved repeats.
  robot      a robot's compute per step at radius r for 64, 256 and 1024 robots on offices of
             512, 1024 and 2048 cells a side (the same robots per area): it follows the ball.
  messages   messages and bytes per robot per step for 64 and 256 robots, hops 1, 2, 4, None.
  sweep      final cost against centralized, overlap and settling step against radio range
             (1 to 12 m) for hops 1, 2, 4, None and range-limited cells (r = the range's
             exact radius), on the office and Willow maps, clean, with 20 % loss and with
             0-2 step delays. ``--plot`` draws the README's figure from it.
  detection  objective="detection" against plain Lloyd: the paper square (uniform and two
             hotspots; R = 1, 1.5, 2 m) and two building maps, every falloff.

Every figure is a median over repeats or a single deterministic run; the machine's load
is printed with each section (a busy machine slows timings, not results).
"""

from __future__ import annotations

import argparse
import math
import os
import sys
import time
import warnings
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

import gridcov  # noqa: E402
from gridcov import distributed  # noqa: E402
from gridcov.ranges import exact_range  # noqa: E402

from benchmarks.report import parse_report_args, run_sections  # noqa: E402

MAPS = ROOT / "maps"
WILLOW = MAPS / "ros" / "willow_2010" / "willow-2010-02-18-0.10.yaml"


def load() -> str:
    one, five, _ = os.getloadavg()
    return f"load average {one:.1f} (1 min), {five:.1f} (5 min) on {os.cpu_count()} cores"


def best_times(fns, repeats: int) -> list[float]:
    """The least of ``repeats`` interleaved runs of each function (interleaved so that a
    burst of load elsewhere hits all of them alike; the least is the least disturbed)."""
    best = [math.inf] * len(fns)
    for _ in range(repeats):
        for k, fn in enumerate(fns):
            t0 = time.perf_counter()
            fn()
            best[k] = min(best[k], time.perf_counter() - t0)
    return best


# -- partition time against r ---------------------------------------------------------------
def partition(lines, repeats=7):
    from scipy.sparse.csgraph import dijkstra as scipy_dijkstra

    sys.path.insert(0, str(ROOT / "tests"))
    from naive import motion_graph

    grid = gridcov.synthetic.office(51.2, 51.2, 0.05)
    graph = motion_graph(grid.free, grid.resolution)
    lines += ["## Partition time against the cell radius", "",
              f"Office 1024 x 1024 (0.05 m cells), {load()}. Least of {repeats} interleaved runs; scipy: "
              "`csgraph.dijkstra(graph, indices=sites, min_only=True, limit=r)` on the same motion graph "
              "(graph built beforehand, not timed).", "",
              "| sites | r (m) | Dijkstra | fast marching | scipy (limit=r) | scipy / Dijkstra | uncovered |",
              "|---|---|---|---|---|---|---|"]
    for n in (64, 256):
        sites = gridcov.start_positions(grid, n, "random", seed=1)
        cells = grid.world_to_cell(sites)
        index = cells[:, 0] * grid.shape[1] + cells[:, 1]
        for r in (0.5, 1.0, 2.0, 4.0, 8.0, math.inf):
            kw = {} if r == math.inf else {"radius": r}
            part = gridcov.geodesic_voronoi(grid, sites, method="dijkstra", **kw)          # compiled, warm
            d, f, s = best_times([lambda: gridcov.geodesic_voronoi(grid, sites, method="dijkstra", **kw),
                                  lambda: gridcov.geodesic_voronoi(grid, sites, method="fmm", **kw),
                                  lambda: scipy_dijkstra(graph, indices=index, min_only=True, limit=r)], repeats)
            lines.append(f"| {n} | {r:g} | {1e3 * d:.1f} ms | {1e3 * f:.1f} ms | {1e3 * s:.0f} ms | {s / d:.1f} | "
                         f"{100 * part.uncovered_area / (grid.free_count * grid.cell_area):.1f} % |")
    lines.append("")


# -- a robot's work follows its ball ------------------------------------------------------
def robot(lines, steps=6):
    r = 1.5
    lines += ["## A robot's compute at radius r follows its ball", "",
              f"Radius {r} m, radio range 2r plus a cell diagonal, 1 m/s, {steps} steps (step 0 left out); "
              f"offices of growing size with the same robots per area (one per 16 m^2); {load()}.", "",
              "| map | robots | robot compute median | p90 | window cells | centralized step | bit-equal |",
              "|---|---|---|---|---|---|---|"]
    for side, n in ((25.6, 64), (51.2, 256), (102.4, 1024)):
        grid = gridcov.synthetic.office(side, side, 0.05)
        start = gridcov.start_positions(grid, n, "random", seed=0)
        kw = dict(radius=r, iterations=steps, max_speed=1.0, tol=0.0)
        t0 = time.perf_counter()
        central = gridcov.lloyd(grid, start, method="dijkstra", **kw)
        central_s = (time.perf_counter() - t0) / steps
        run = distributed.run(grid, start, method="dijkstra", comm_range=exact_range(grid, r), **kw)
        comp = run.compute_s[1:]
        lines.append(f"| {grid.shape[0]}x{grid.shape[1]} | {n} | {1e3 * np.median(comp):.2f} ms | "
                     f"{1e3 * np.percentile(comp, 90):.2f} ms | {int(np.median(run.window_cells))} | "
                     f"{1e3 * central_s:.0f} ms | {'yes' if np.array_equal(run.positions, central.positions) else 'NO'} |")
    lines.append("")


# -- messages per hops ----------------------------------------------------------------------
def messages(lines, steps=8):
    lines += ["## Messages per robot per step against hops", "",
              f"Radio range 5 m, 1 m/s, {steps} steps; offices with one robot per 10 m^2; {load()}.", "",
              "| robots | hops | sent messages | sent bytes | received messages | received bytes |",
              "|---|---|---|---|---|---|"]
    for side, n in ((25.6, 64), (51.2, 256)):
        grid = gridcov.synthetic.office(side, side, 0.05)
        start = gridcov.start_positions(grid, n, "random", seed=0)
        for hops in (1, 2, 4, None):
            run = distributed.run(grid, start, method="dijkstra", comm_range=5.0, iterations=steps, max_speed=1.0, tol=0.0, hops=hops)
            s = run.message_summary()
            lines.append(f"| {n} | {hops} | {s['sent_messages']:.2f} | {s['sent_bytes']:.0f} | "
                         f"{s['received_messages']:.1f} | {s['received_bytes']:.0f} |")
    lines.append("")


# -- the range sweep ----------------------------------------------------------------------
RANGES = (1.0, 2.0, 3.0, 4.0, 6.0, 8.0, 10.0, 12.0)
MODES = (("direct", dict(hops=1)), ("hops 2", dict(hops=2)), ("hops 4", dict(hops=4)),
         ("relayed", dict(hops=None)), ("range-limited", dict(hops=1)))
CONDITIONS = (("clean", {}), ("20 % loss", dict(loss=0.2)), ("delay 0-2", dict(delay=(0, 2))))


SWEEP_MAPS = (("office", MAPS / "office.yaml"), ("Willow", WILLOW))


def sweep_data(iterations=100, robots=12, maps=SWEEP_MAPS, conditions=CONDITIONS, ranges=RANGES, modes=MODES):
    """rows: (map, condition, mode, range, cost / centralized, overlap max, overlap end, settled step)."""
    rows = []
    for label, path in maps:
        grid = gridcov.load_map(path).largest_component()
        start = gridcov.start_positions(grid, robots, "random", seed=0)
        central = gridcov.lloyd(grid, start, method="dijkstra", max_speed=1.0, iterations=iterations)
        for cname, ckw in conditions:
            for mode, mkw in modes:
                for c in ranges:
                    kw = dict(max_speed=1.0, iterations=iterations, comm_range=c, seed=1, **mkw, **ckw)
                    if mode == "range-limited":
                        kw["radius"] = (c - math.sqrt(2) * grid.resolution) / 2
                    with warnings.catch_warnings():
                        warnings.simplefilter("ignore")
                        run = distributed.run(grid, start, method="dijkstra", **kw)
                    # every mode's final positions under the plain locational cost H
                    h = gridcov.geodesic_voronoi(grid, run.final_positions, method="dijkstra").cost
                    rows.append((label, cname, mode, c, h / central.final_cost, float(run.overlap_fraction.max()),
                                 float(run.overlap_fraction[-1]), run.converged_step))
                    print(f"  {label} {cname} {mode} {c:g} m: {rows[-1][4]:.3f}", file=sys.stderr, flush=True)
    return rows


def sweep(lines, plot: Path | None = None, **kw):
    t0 = time.perf_counter()
    rows = sweep_data(**kw)
    lines += ["## Cost against centralized, overlap and settling against radio range", "",
              "12 robots from a random start (seed 0), 1 m/s, at most 100 steps. Cost: the plain locational H "
              "of the final positions over centralized Lloyd's final H. Range-limited: cells of radius "
              "r = (range - a cell diagonal) / 2, the largest the range keeps exact. Overlap: the largest "
              "fraction of reachable cells claimed twice in any step (end: in the last). Settled: the step "
              f"from which no robot moved 1 cm for 3 steps (- : not within the budget). {load()}; "
              f"{time.perf_counter() - t0:.0f} s.", ""]
    for label in dict.fromkeys(r[0] for r in rows):
        for cname in dict.fromkeys(r[1] for r in rows):
            sel = [r for r in rows if r[0] == label and r[1] == cname]
            ranges = sorted(dict.fromkeys(r[3] for r in sel))
            lines += [f"### {label}, {cname}", "", "| mode | " + " | ".join(f"{c:g} m" for c in ranges) + " |",
                      "|---|" + "---|" * len(ranges)]
            for mode in dict.fromkeys(r[2] for r in sel):
                cells = []
                for c in ranges:
                    (r,) = [x for x in sel if x[2] == mode and x[3] == c]
                    settled = "-" if r[7] is None else str(r[7])
                    cells.append(f"{r[4]:.2f} / {100 * r[5]:.0f} % ({100 * r[6]:.0f}) / {settled}")
                lines.append(f"| {mode} | " + " | ".join(cells) + " |")
            lines += ["", "Each entry: cost / centralized, overlap max % (end %), settled step.", ""]
    if plot is not None:
        draw(rows, plot)
        lines += [f"Figure: {plot}", ""]


def draw(rows, path: Path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    maps = list(dict.fromkeys(r[0] for r in rows))
    fig, axes = plt.subplots(1, len(maps), figsize=(5.2 * len(maps), 3.8), squeeze=False)
    styles = {"direct": ("C0", "o"), "hops 2": ("C1", "^"), "hops 4": ("C2", "v"), "relayed": ("C3", "s"),
              "range-limited": ("C4", "D")}
    for ax, label in zip(axes[0], maps):
        for mode in ("direct", "relayed", "range-limited"):
            sel = sorted((r[3], r[4]) for r in rows if r[0] == label and r[1] == "clean" and r[2] == mode)
            if sel:
                colour, marker = styles[mode]
                ax.plot(*zip(*sel), marker=marker, color=colour, label=mode)
        ax.axhline(1.0, color="0.5", lw=0.8, ls="--")
        ax.set_yscale("log")
        ax.set_xlabel("radio range (m)")
        ax.set_ylabel("final H / centralized")
        ax.set_title(f"{label}: 12 robots, clean radio", fontsize=10)
        ax.legend(fontsize=8)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=130)
    plt.close(fig)


# -- the detection objective against plain Lloyd -------------------------------------------
def hotspots(grid):
    x0, x1, y0, y1 = grid.extent
    w, h = x1 - x0, y1 - y0
    return gridcov.density.gaussian_mixture(grid, [[x0 + 0.25 * w, y0 + 0.3 * h], [x0 + 0.75 * w, y0 + 0.7 * h]],
                                            sigma=0.12 * min(w, h), baseline=0.05)


def detection_table(lines, iterations=300, falloffs=("exponential", "linear", "none")):
    t0 = time.perf_counter()
    lines += ["## The detection objective against plain Lloyd", "",
              "The same start, 1 m/s, 1 s steps, Dijkstra cells. `objective=\"detection\"` runs plain Lloyd until "
              "the team settles, then ascends; its value never falls in the ascent and it never ends below "
              "plain Lloyd (it cannot: the ascent starts where Lloyd ends). Gain: detection over plain Lloyd's. "
              "On the grid a ball is the octile one, of area 2 sqrt(2) R^2 (90 % of pi R^2): on the uniform "
              "paper square 20 robots cover at most 20 x 2.83 / 100 = 56.6 % with R = 1 m, not 62.8 %.", "",
              "| map | density | robots | R (m) | falloff | Lloyd detection | detection | gain | Lloyd covered | "
              "covered | ascent steps | moves taken |", "|---|---|---|---|---|---|---|---|---|---|---|---|"]
    square = gridcov.load_map(MAPS / "paper_square.yaml")
    cases = [(square, "paper square", d, 20, "corner", R) for d in ("uniform", "hotspots") for R in (1.0, 1.5, 2.0)]
    cases += [(gridcov.load_map(MAPS / "office.yaml"), "office", "hotspots", 12, "random", 1.5),
              (gridcov.load_map(WILLOW).largest_component(), "Willow", "hotspots", 16, "random", 2.0)]
    for grid, name, dens, n, start_mode, R in cases:
        phi = hotspots(grid) if dens == "hotspots" else None
        start = gridcov.start_positions(grid, n, start_mode, seed=0)
        for falloff in falloffs:
            sensing = gridcov.Sensing(R, falloff)
            kw = dict(density=phi, sensing=sensing, max_speed=1.0, iterations=iterations)
            run = gridcov.lloyd(grid, start, method="dijkstra", objective="detection", **kw)
            # the first stage is plain Lloyd to the bit (tests/test_detection.py), and plain
            # Lloyd stops where it settles: its final values are the run's at the switch
            switch = run.stage_steps[0] if run.stage_steps else run.steps
            lloyd_det, lloyd_cov = run.detection[switch], run.covered_fraction[switch]
            taken = int(np.count_nonzero(run.moved[switch:] > 0))
            lines.append(f"| {name} | {dens} | {n} | {R:g} | {falloff} | {lloyd_det:.4g} | "
                         f"{run.detection[-1]:.4g} | {100 * (run.detection[-1] / lloyd_det - 1):+.2f} % | "
                         f"{100 * lloyd_cov:.2f} % | {100 * run.covered_fraction[-1]:.2f} % | "
                         f"{run.steps - switch} | {taken} |")
            print(f"  {name} {dens} R={R} {falloff}: {lines[-1]}", file=sys.stderr, flush=True)
    lines += ["", f"{load()}; {time.perf_counter() - t0:.0f} s.", ""]


SECTIONS = {"partition": partition, "robot": robot, "messages": messages, "sweep": sweep,
            "detection": detection_table}


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--plot", type=Path, help="with the sweep: draw the README's figure here")
    parser.add_argument("--ranges", help="sweep: radio ranges in metres, comma-separated (default: 1-12 m)")
    parser.add_argument("--conditions", help=f"sweep: some of {', '.join(n for n, _ in CONDITIONS)}, comma-separated".replace("%", "%%"))
    parser.add_argument("--modes", help=f"sweep: some of {', '.join(n for n, _ in MODES)}, comma-separated")
    parser.add_argument("--maps", help="sweep: some of office, Willow, comma-separated")
    parser.add_argument("--falloffs", default="exponential,linear,none", help="detection: falloffs, comma-separated")
    args = parse_report_args(parser, SECTIONS, argv)
    sweep_kw = {}
    if args.ranges:
        sweep_kw["ranges"] = tuple(float(c) for c in args.ranges.split(","))
    for option, table, key in ((args.conditions, CONDITIONS, "conditions"), (args.modes, MODES, "modes"),
                               (args.maps, SWEEP_MAPS, "maps")):
        if option:
            names = option.split(",")
            unknown = sorted(set(names) - {n for n, _ in table})
            if unknown:
                parser.error(f"--{key}: expected some of {', '.join(n for n, _ in table)}, got {', '.join(unknown)}")
            sweep_kw[key] = tuple(entry for entry in table if entry[0] in names)

    def run(name, lines):
        if name == "sweep":
            sweep(lines, plot=args.plot, **sweep_kw)
        elif name == "detection":
            detection_table(lines, falloffs=tuple(args.falloffs.split(",")))
        else:
            SECTIONS[name](lines)

    run_sections("# Range-limited cells, relay and the detection objective", args.only or SECTIONS, run, args.out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
