"""The ROS 2 coverage node: what one tick costs, and what it puts on the wire.

    python benchmarks/bench_ros.py                  # prints markdown
    python benchmarks/bench_ros.py --out ros.md     # also writes it (refuses to overwrite)

For each map: the node's tick split into its parts, medians over ``--repeats`` ticks at
the same poses (after a warm-up): the coverage law (partition and goals, as
gridcov.Coverage computes them), the RViz markers and the partition grid; and the
serialized sizes of a goal, the markers and the partition (CDR bytes, as DDS sends them).
Poses are a settled team's, from gridcov.lloyd. Needs the ``ros`` extra; no DDS traffic.
Timings vary with the machine's load; the numbers are medians.
"""

from __future__ import annotations

import argparse
import array
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

import gridcov  # noqa: E402
from gridcov._atomic import write_text  # noqa: E402

CASES = [  # (label, map, robots)
    ("paper square 200 x 200", lambda: gridcov.load_map(ROOT / "maps" / "paper_square.yaml"), 20),
    ("willow 0.10 m", lambda: gridcov.load_map(ROOT / "maps/ros/willow_2010/willow-2010-02-18-0.10.yaml")
     .largest_component(), 16),
    ("office 1024 x 1024", lambda: gridcov.synthetic.office(51.2, 51.2), 64),
]


def median_ms(func, repeats):
    func()
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        func()
        times.append(time.perf_counter() - t0)
    return 1000 * float(np.median(times))


def case(label, grid, n, repeats):
    from geometry_msgs.msg import PoseStamped
    from nav_msgs.msg import OccupancyGrid
    from rclpy.serialization import serialize_message

    from gridcov.ros.controller import CoverageLaw
    from gridcov.ros.convert import occupancy_from_labels
    from gridcov.ros.markers import MarkedRobot, coverage_markers

    settled = gridcov.lloyd(grid, "random", method="dijkstra", robots=n, seed=0, iterations=60).final_positions
    law = CoverageLaw()
    result = law.evaluate(grid, None, settled)
    labels = result.partition.labels
    robots = [MarkedRobot(i, f"robot_{i}", result.positions[i], result.goals[i], []) for i in range(n)]

    def markers():
        return coverage_markers(grid, labels, robots, n, "map", _zero_stamp())

    def partition():
        msg = OccupancyGrid()
        msg.info.height, msg.info.width = grid.shape
        msg.data = array.array("b", occupancy_from_labels(labels).tobytes())
        return msg

    return {
        "case": label, "cells": grid.shape[0] * grid.shape[1], "robots": n,
        "law_ms": median_ms(lambda: law.evaluate(grid, None, settled), repeats),
        "markers_ms": median_ms(markers, repeats),
        "partition_ms": median_ms(partition, repeats),
        "goal_bytes": len(serialize_message(PoseStamped())),
        "markers_kB": len(serialize_message(markers())) / 1000,
        "partition_kB": len(serialize_message(partition())) / 1000,
    }


def _zero_stamp():
    from builtin_interfaces.msg import Time

    return Time()


def to_markdown(rows) -> str:
    head = ("| map | cells | robots | law (ms) | markers (ms) | partition grid (ms) | goal (B) | markers (kB) "
            "| partition (kB) |")
    lines = [head, "|" + " --- |" * 9]
    for r in rows:
        lines.append(f"| {r['case']} | {r['cells']} | {r['robots']} | {r['law_ms']:.1f} | {r['markers_ms']:.1f} | "
                     f"{r['partition_ms']:.1f} | {r['goal_bytes']} | {r['markers_kB']:.1f} | "
                     f"{r['partition_kB']:.1f} |")
    return "\n".join(lines) + "\n"


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--repeats", type=int, default=7)
    parser.add_argument("--out", type=Path, default=None)
    args = parser.parse_args()
    rows = [case(label, make(), n, args.repeats) for label, make, n in CASES]
    text = "# The ROS 2 node's tick\n\n" + to_markdown(rows)
    print(text)
    if args.out is not None:
        write_text(args.out, text)


if __name__ == "__main__":
    main()
