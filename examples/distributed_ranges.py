"""Coverage of the bundled office at a real radio range: what a short range does to plain
distributed Lloyd, and the three ways out (relaying positions, range-limited cells, the
paper's detection objective, which needs a longer range).

    python examples/distributed_ranges.py               # 3 m radio range, prints the comparison
    python examples/distributed_ranges.py --range 5     # another range
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

import gridcov  # noqa: E402
from gridcov import detection, distributed  # noqa: E402
from gridcov.ranges import exact_range  # noqa: E402


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--robots", type=int, default=12)
    parser.add_argument("--range", type=float, default=3.0, help="radio range in metres")
    parser.add_argument("--iterations", type=int, default=100)
    args = parser.parse_args(argv)

    grid = gridcov.load_map(ROOT / "maps" / "office.yaml")
    start = gridcov.start_positions(grid, args.robots, "random", seed=0)
    # Dijkstra cells: the relay, range-limited windows and the detection ascent are theirs
    kw = dict(iterations=args.iterations, max_speed=1.0, method="dijkstra")
    central = gridcov.lloyd(grid, start, **kw)
    print(f"centralized Lloyd: H = {central.final_cost:.1f}, settled at step {central.converged_step}")

    def report(name, run):
        h = gridcov.geodesic_voronoi(grid, run.final_positions, method="dijkstra").cost
        settled = "not settled" if run.converged_step is None else f"settled at step {run.converged_step}"
        print(f"{name:42s} H / centralized {h / central.final_cost:5.2f}, cells claimed twice up to "
              f"{100 * run.overlap_fraction.max():5.1f} %, {settled}")

    c = args.range
    report(f"direct (hears {c:g} m only)", distributed.run(grid, start, comm_range=c, **kw))
    report("relayed (hops=None: the network's reach)", distributed.run(grid, start, comm_range=c, hops=None, **kw))
    r = (c - math.sqrt(2) * grid.resolution) / 2          # the largest radius the range keeps exact
    limited = distributed.run(grid, start, comm_range=c, radius=r, **kw)
    report(f"range-limited (r = {r:.2f} m)", limited)
    same = gridcov.lloyd(grid, start, radius=r, **kw)
    print(f"  range-limited equals centralized lloyd(radius={r:.2f}) to the bit: "
          f"{np.array_equal(limited.positions, same.positions)}; radio range needed {exact_range(grid, r):.2f} m")

    # the detection objective spreads the team with plain Lloyd first, which settles only
    # when robots hear their Voronoi neighbours; the ascent then needs `required_range`
    sensing = gridcov.Sensing(1.0, "none")
    reach = max(16.0, detection.required_range(grid, sensing, 1.0))
    plain = distributed.run(grid, start, comm_range=reach, sensing=sensing, **kw)
    ascent = distributed.run(grid, start, comm_range=reach, sensing=sensing, objective="detection", **kw)
    began = f"from step {ascent.stage_steps[0]}" if ascent.stage_steps else "(not begun: Lloyd did not settle)"
    print(f"detection value (R = 1 m, step falloff: the covered area) at {reach:g} m range: plain Lloyd "
          f"{plain.detection[-1]:.2f} m^2, with the ascent {began} "
          f"{ascent.detection[-1]:.2f} m^2 ({100 * (ascent.detection[-1] / plain.detection[-1] - 1):+.1f} %)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
