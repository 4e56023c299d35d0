"""Redraw the synthetic maps bundled in maps/ (run from the repository root).

    python tools/make_maps.py [--overwrite]
"""

import argparse
from pathlib import Path

from gridcov import save_map, synthetic

ROOT = Path(__file__).resolve().parent.parent

MAPS = {
    "paper_square": synthetic.empty_square,   # the paper's 10 m x 10 m experiment
    "u_passage": synthetic.u_passage,         # the paper script's narrow-passage world
    "office": synthetic.office,               # rooms and doors along corridors
    "maze": synthetic.maze,                   # a seeded perfect maze
}


def main():
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--overwrite", action="store_true")
    args = parser.parse_args()
    for name, make in MAPS.items():
        path = save_map(make(), ROOT / "maps" / f"{name}.yaml", overwrite=args.overwrite)
        print(path.relative_to(ROOT), make())


if __name__ == "__main__":
    main()
