"""Load every map in a folder and print its size, resolution, free and unknown fractions
and component count, as a Markdown table.

    python tools/survey_maps.py [FOLDER ...]

Images that a YAML in the same folder names are read through that YAML only.
"""

import argparse
import sys
from pathlib import Path

import numpy as np
import yaml

from gridcov import GridcovError, load_map

MAP_SUFFIXES = {".yaml", ".yml", ".map", ".npy", ".png", ".pgm", ".bmp", ".jpg", ".jpeg"}


def map_files(folder: Path):
    files = sorted(p for p in folder.rglob("*") if p.suffix.lower() in MAP_SUFFIXES)
    named_by_yaml = set()
    for p in files:
        if p.suffix.lower() in (".yaml", ".yml"):
            try:
                doc = yaml.safe_load(p.read_text())
                named_by_yaml.add((p.parent / doc["image"]).resolve())
            except (OSError, yaml.YAMLError, KeyError, TypeError):
                pass
    return [p for p in files if p.resolve() not in named_by_yaml]


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("folders", nargs="*", type=Path, default=[Path("maps")])
    args = parser.parse_args(argv)
    print("| map | rows x cols | resolution (m) | free | unknown | components | largest component (cells) |")
    print("|---|---|---|---|---|---|---|")
    failures = 0
    for folder in args.folders:
        for path in map_files(folder):
            try:
                grid = load_map(path)
            except GridcovError as exc:
                failures += 1
                print(f"| {path} | error: {exc} | | | | | |")
                continue
            s = grid.summary()
            labels, count = grid.components()
            largest = int(np.bincount(labels[labels >= 0]).max()) if count else 0
            print(f"| {path.relative_to(folder)} | {s['rows']} x {s['cols']} | {s['resolution_m']:g} | "
                  f"{100 * s['free_fraction']:.1f} % | {100 * s['unknown_fraction']:.1f} % | {count} | {largest} |")
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
