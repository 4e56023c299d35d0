"""Regenerate the golden partitions in tests/data/golden (run from the repository root).

    python tools/make_golden.py [--overwrite] [--png DIR]

Each golden file holds a map, its sites and the expected labels, distances and areas of
both engines. tests/test_golden.py compares gridcov's output with them and checks the
files themselves against scipy's Dijkstra and the exact geometry, so a golden file is
never trusted on its own. --png writes a picture of each, to look at.
"""

import argparse
from pathlib import Path

import numpy as np

import gridcov
from gridcov import synthetic

ROOT = Path(__file__).resolve().parent.parent
OUT = ROOT / "tests" / "data" / "golden"


def cases():
    willow = gridcov.load_map(ROOT / "maps" / "ros" / "willow_2010" / "willow-2010-02-18-0.10.yaml")
    crop = willow.free[340:440, 130:250]  # rooms and clutter in the south-west wing
    yield "office_small", synthetic.office(12.0, 8.0, resolution=0.1, room_m=2.5, corridor_m=1.2), 8
    yield "u_passage_coarse", synthetic.u_passage(resolution=0.1), 5
    yield "maze_small", synthetic.maze(4, 4, resolution=0.1, seed=3), 4
    yield "willow_crop", gridcov.GridMap(crop, resolution=0.1, origin=(3.0, -2.0)), 7


def main():
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--overwrite", action="store_true")
    parser.add_argument("--png", type=Path)
    args = parser.parse_args()
    OUT.mkdir(parents=True, exist_ok=True)
    for name, grid, n_sites in cases():
        grid = grid.largest_component()
        rng = np.random.default_rng(len(name) * 7919)  # fixed per case
        cells = np.argwhere(grid.free)[rng.choice(grid.free_count, n_sites, replace=False)]
        sites = grid.cell_to_world(cells) + rng.uniform(-0.4, 0.4, (n_sites, 2)) * grid.resolution
        dij = gridcov.geodesic_voronoi(grid, sites, method="dijkstra")
        fmm = gridcov.geodesic_voronoi(grid, sites, method="fmm")
        path = OUT / f"{name}.npz"
        if path.exists() and not args.overwrite:
            raise SystemExit(f"{path} exists; pass --overwrite")
        np.savez_compressed(path, free=grid.free, resolution=grid.resolution, origin=grid.origin,
                            sites=sites, dijkstra_labels=dij.labels, dijkstra_distance=dij.distance,
                            dijkstra_area=dij.area, fmm_labels=fmm.labels, fmm_distance=fmm.distance,
                            fmm_area=fmm.area)
        print(f"{path.relative_to(ROOT)}: {grid.shape}, {n_sites} sites, {path.stat().st_size} bytes")
        if args.png:
            import matplotlib
            matplotlib.use("Agg")
            import matplotlib.pyplot as plt
            args.png.mkdir(parents=True, exist_ok=True)
            fig, axes = plt.subplots(1, 2, figsize=(10, 4))
            for ax, part, title in ((axes[0], dij, "dijkstra"), (axes[1], fmm, "fmm")):
                img = np.where(part.labels >= 0, part.labels, np.nan)
                ax.imshow(img, cmap="tab10", interpolation="nearest")
                ax.contour(np.where(np.isfinite(part.distance), part.distance, np.nan), 12, colors="k", linewidths=0.3)
                rc = grid.world_to_cell(sites)
                ax.plot(rc[:, 1], rc[:, 0], "k.")
                ax.set_title(f"{name} {title}")
            fig.savefig(args.png / f"{name}.png", dpi=80)
            plt.close(fig)


if __name__ == "__main__":
    main()
