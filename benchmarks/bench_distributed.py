"""Distributed coverage: what it costs a robot, what it says, and what range, loss and
faults do to the team.

    python benchmarks/bench_distributed.py                  # all sections, prints markdown
    python benchmarks/bench_distributed.py --out report.md  # also writes it (refuses to overwrite)
    python benchmarks/bench_distributed.py --only scaling   # one section

Sections:
  scaling   per-robot compute time against the centralized step: 256 robots on a 1024 x 1024
            office (gridcov.synthetic.office(51.2, 51.2)) and 64 robots on a 512 x 512 one (the
            same cell size), medians over steps and robots; also the message volume there.
  range     cost against communication range on maps/office.yaml.
  loss      20 % message loss and 0-2 step delays against the loss-free run.
  faults    a robot going silent mid-run against a fresh run with one robot fewer.
  sensed    the sensed-density mode against the clairvoyant run.

Timings vary +-15 % on a noisy machine; the numbers are medians.
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

import gridcov  # noqa: E402
from gridcov import distributed  # noqa: E402

from benchmarks.report import parse_report_args, run_sections  # noqa: E402


def _central_step_median(grid, start, steps, **kw):
    team = gridcov.Coverage(grid, start, method="dijkstra", **kw)
    times = []
    for _ in range(steps):
        t0 = time.perf_counter()
        team.step()
        times.append(time.perf_counter() - t0)
    return float(np.median(times[1:]))


def _office_two_peaks():
    """maps/office.yaml and the two-peak density the range, loss, fault and sensed tables share."""
    grid = gridcov.load_map(ROOT / "maps" / "office.yaml")
    return grid, gridcov.density.gaussian_mixture(grid, [[5.0, 5.0], [15.0, 8.0]], sigma=2.0, baseline=0.05)


def scaling(lines):
    lines += ["## Per-robot cost against the centralized step", "",
              "Same cell size on both maps (about 3 850 free cells per robot); robots hear each other "
              "within 10 m (3 cell spacings). Steps 1.. (step 0 sizes the first windows). `compute` is "
              "the cell, centroid and motion; `agent` adds message coding and bookkeeping.", "",
              "| map | robots | centralized step | robot compute median | p90 | agent median | "
              "window cells (median) | windows refused / step | bit-equal to centralized |",
              "|---|---|---|---|---|---|---|---|---|"]
    volume = None
    for side, n in ((25.6, 64), (51.2, 256)):
        grid = gridcov.synthetic.office(side, side)
        start = gridcov.start_positions(grid, n, "random", seed=0)
        steps = 10
        central_s = _central_step_median(grid, start, steps, max_speed=0.5)
        run = distributed.run(grid, start, method="dijkstra", iterations=steps, max_speed=0.5, comm_range=10.0, tol=0.0)
        ref = gridcov.lloyd(grid, start, method="dijkstra", iterations=steps, max_speed=0.5, tol=0.0)
        comp = run.compute_s[1:]
        equal = np.array_equal(run.positions, ref.positions)
        lines.append(f"| {grid.shape[0]}x{grid.shape[1]} | {n} | {1e3 * central_s:.1f} ms | "
                     f"{1e3 * np.median(comp):.2f} ms | {1e3 * np.percentile(comp, 90):.2f} ms | "
                     f"{1e3 * np.median(run.agent_s[1:]):.2f} ms | {int(np.median(run.window_cells[1:]))} | "
                     f"{(run.attempts[1:] - 1).mean():.3f} | {'yes' if equal else 'NO'} |")
        volume = (grid, n, run)
    grid, n, run = volume
    s = run.message_summary()
    sent_by_kind = _bytes_by_kind(grid, n)
    lines += ["", f"Message volume per robot per step ({n} robots, 10 m range, {grid.shape[0]}x{grid.shape[1]}):",
              "", "| sent messages | sent bytes | received messages | received bytes |", "|---|---|---|---|",
              f"| {s['sent_messages']:.2f} | {s['sent_bytes']:.0f} | {s['received_messages']:.1f} | "
              f"{s['received_bytes']:.0f} |", "", sent_by_kind, ""]


def _bytes_by_kind(grid, n):
    """Mean bytes of each message kind, from a short recorded run (sizes only)."""
    from gridcov.distributed import messages as msg

    start = gridcov.start_positions(grid, n, "random", seed=0)
    run = distributed.run(grid, start, method="dijkstra", iterations=4, max_speed=0.5, comm_range=10.0, record=True, tol=0.0)
    sizes = {}
    for d in run.deliveries.values():
        kind = msg.KIND_NAMES[d.payload[0]]
        sizes.setdefault(kind, []).append(len(d.payload))
    parts = [f"{k}: {np.mean(v):.0f} B" for k, v in sorted(sizes.items())]
    cells = [len(msg.cell_message(0, 0, (0, 0), 0, 0, c[0])) for step in run.cells[1:] for c in step if c[0]]
    rows = [c[0].mask.shape[0] for step in run.cells[1:] for c in step if c[0]]
    return (f"Mean size of a delivered message by kind: {', '.join(parts)}. A CELL summary of a cell "
            f"{np.mean(rows):.0f} rows tall is {np.mean(cells):.0f} B "
            f"(a bitmap of its box would be about {np.mean([c[0].mask.size / 8 for s in run.cells[1:] for c in s if c[0]]):.0f} B).")


def range_table(lines):
    grid, phi = _office_two_peaks()
    start = gridcov.start_positions(grid, 12, "random", seed=4)
    kw = dict(density=phi, iterations=150, max_speed=0.5)
    central = gridcov.lloyd(grid, start, method="dijkstra", **kw)
    lines += ["## Cost against communication range", "",
              f"maps/office.yaml ({grid.shape[0]}x{grid.shape[1]}, 20 m x 12 m), 12 robots, two-peak density, "
              f"0.5 m/step, 150 steps at most. Centralized final cost {central.costs[-1]:.2f} "
              f"(converged at step {central.converged_step}). Cost is H of the robots' positions with the true "
              "partition; overlap/mismatch are the fractions of the reachable free cells claimed by two robots "
              "or more / not claimed by exactly their true owner.", "",
              "| range (m) | final cost / centralized | last 20 steps, min .. max / centralized | converged at | "
              "max overlap | final overlap | final mismatch | received msgs / robot / step |",
              "|---|---|---|---|---|---|---|---|"]
    for r in (1.0, 2.0, 3.0, 4.0, 6.0, 8.0, 12.0, math.inf):
        run = distributed.run(grid, start, method="dijkstra", comm_range=r, **kw)
        tail = run.costs[-20:] / central.costs[-1]
        lines.append(f"| {r:g} | {run.costs[-1] / central.costs[-1]:.3f} | {tail.min():.3f} .. {tail.max():.3f} | "
                     f"{run.converged_step if run.converged else 'no'} | {run.overlap_fraction.max():.3f} | "
                     f"{run.overlap_fraction[-1]:.3f} | {run.mismatch_fraction[-1]:.3f} | "
                     f"{run.message_summary()['received_messages']:.1f} |")
    lines.append("")


def loss_table(lines):
    grid, phi = _office_two_peaks()
    lines += ["## Message loss and delay", "",
              "maps/office.yaml, 12 robots, everyone in range, 0.5 m/step; five seeds each.", "",
              "| channel | converged | steps (median) | final cost / loss-free (min .. max) | copies lost |",
              "|---|---|---|---|---|"]
    for label, kw in (("loss-free", {}), ("20 % loss", {"loss": 0.2}), ("delay 0-2 steps", {"delay": (0, 2)}),
                      ("20 % loss + delay 0-2", {"loss": 0.2, "delay": (0, 2)})):
        ratios, conv, steps, lost = [], 0, [], []
        for seed in range(5):
            start = gridcov.start_positions(grid, 12, "random", seed=10 + seed)
            clean = distributed.run(grid, start, method="dijkstra", density=phi, iterations=200, max_speed=0.5)
            run = distributed.run(grid, start, method="dijkstra", density=phi, iterations=200, max_speed=0.5, seed=seed, **kw)
            ratios.append(run.costs[-1] / clean.costs[-1])
            conv += run.converged
            steps.append(run.steps)
            m = run.messages
            lost.append(m["lost"].sum() / max(1, m["lost"].sum() + m["received_messages"].sum()))
        lines.append(f"| {label} | {conv}/5 | {int(np.median(steps))} | {min(ratios):.4f} .. {max(ratios):.4f} | "
                     f"{100 * np.mean(lost):.1f} % |")
    lines.append("")


def fault_table(lines):
    grid, phi = _office_two_peaks()
    lines += ["## A robot going silent", "",
              "maps/office.yaml, 12 robots, everyone in range, timeout 3 steps; robot k fails at step 40 "
              "(after the team settled). Fresh run: the centralized controller from the same start without "
              "robot k.", "",
              "| seed | failed robot | re-converged at step | steps with unclaimed cells | final cost | "
              "fresh run cost | ratio |", "|---|---|---|---|---|---|---|"]
    for seed in range(5):
        start = gridcov.start_positions(grid, 12, "random", seed=20 + seed)
        k = seed * 2
        kw = dict(density=phi, iterations=200, max_speed=0.5)
        run = distributed.run(grid, start, method="dijkstra", faults={k: 40}, timeout=3, **kw)
        fresh = gridcov.lloyd(grid, np.delete(start, k, axis=0), method="dijkstra", **kw)
        gaps = int((run.gap_fraction > 0).sum())
        lines.append(f"| {seed} | {k} | {run.converged_step} | {gaps} | {run.costs[-1]:.2f} | {fresh.costs[-1]:.2f} | "
                     f"{run.costs[-1] / fresh.costs[-1]:.4f} |")
    lines.append("")


def sensed_table(lines):
    grid, phi = _office_two_peaks()
    start = gridcov.start_positions(grid, 12, "random", seed=4)
    kw = dict(density=phi, iterations=200, max_speed=0.5)
    clair = distributed.run(grid, start, method="dijkstra", **kw)
    lines += ["## Sensed density against the clairvoyant run", "",
              f"maps/office.yaml, 12 robots, 0.5 m/step; clairvoyant (density known) final cost "
              f"{clair.costs[-1]:.2f}. A robot knows phi where it sensed (disc of the radius) or was handed it "
              "with R_ij, and assumes the mean of what it knows elsewhere.", "",
              "| sensing radius (m) | start cost | cost at step 10 | final cost | final / clairvoyant | converged at | "
              "phi known per robot (mean, end) | sent bytes / robot / step |", "|---|---|---|---|---|---|---|---|",
              f"| (clairvoyant) | {clair.costs[0]:.1f} | {clair.costs[min(10, clair.steps)]:.1f} | {clair.costs[-1]:.2f} "
              f"| 1 | {clair.converged_step} | 100 % | {clair.message_summary()['sent_bytes']:.0f} |"]
    for radius in (0.5, 1.0, 2.0):
        run = distributed.run(grid, start, method="dijkstra", knowledge="sensed", sensing_radius=radius, **kw)
        lines.append(f"| {radius:g} | {run.costs[0]:.1f} | {run.costs[min(10, run.steps)]:.1f} | {run.costs[-1]:.2f} | "
                     f"{run.costs[-1] / clair.costs[-1]:.4f} | {run.converged_step} | "
                     f"{100 * run.known_fraction[-1].mean():.1f} % | {run.message_summary()['sent_bytes']:.0f} |")
    lines.append("")


SECTIONS = {"scaling": scaling, "range": range_table, "loss": loss_table, "faults": fault_table,
            "sensed": sensed_table}


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    args = parse_report_args(parser, SECTIONS, argv)
    run_sections("# Distributed coverage benchmark", args.only or SECTIONS, lambda name, lines: SECTIONS[name](lines),
                 args.out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
