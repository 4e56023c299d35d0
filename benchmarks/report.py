"""The markdown report of the stand-alone benchmark scripts (bench_ranges, bench_distributed)."""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from gridcov._atomic import write_text


def parse_report_args(parser: argparse.ArgumentParser, sections, argv) -> argparse.Namespace:
    """Add the scripts' common options to ``parser`` (--only, repeatable, one of
    ``sections``; --out) and parse ``argv``; an --out that exists is refused (exit 2)
    before anything runs."""
    parser.add_argument("--only", choices=sorted(sections), action="append")
    parser.add_argument("--out", type=Path, help="also write the markdown here (refuses to overwrite)")
    args = parser.parse_args(argv)
    if args.out and args.out.exists():
        parser.error(f"--out: {args.out} exists; remove it or choose another path")
    return args


def run_sections(title: str, names, run, out: Path | None = None) -> None:
    """Print ``title``, then each section's markdown lines as soon as ``run(name, lines)``
    has filled them (its seconds on stderr); the whole report goes to ``out`` at the end,
    in one write (the caller refuses an ``out`` that exists before anything runs)."""
    report = [title, ""]
    print("\n".join(report))
    for name in names:
        t0 = time.perf_counter()
        lines = []
        run(name, lines)
        print("\n".join(lines), flush=True)
        print(f"[{name}: {time.perf_counter() - t0:.0f} s]", file=sys.stderr)
        report += lines
    if out:
        write_text(out, "\n".join(report) + "\n")
