"""Run gridcov's benchmark suite and write benchmarks/results/results.{md,json}.

    python -m benchmarks [--quick] [--repeats N] [--only partitions,lloyd,...] [--out DIR]
                         [--max-others CORES] [--retries N] [--wait SECONDS] [--readme]
                         [--cases 'office 1024x1024 64 sites,warehouse']

Sections: partitions (gridcov's engines against scipy, scikit-image and scikit-fmm, and
against one pass that sums each cell's moments), lloyd (one controller step against the
same step in scipy + numpy; whole runs), steps (a step against a fresh partition on
every map size, and on a converging tail), deploy (against whole Lloyd runs), incremental
(updates against fresh partitions), cores (the second core), compile (numba compile and cache-load time), memory (peak bytes
per cell), sweep (Dask's cost per task and the speed-up of a local cluster), render (frames
per second against map size; the warehouse's drawing time against its steps), scaling
(fitted exponents from the partition rows), anyangle (the exact any-angle engine against
scipy and the other engines, benchmarks/anyangle.py), fastmarching (the partitions section's
fast-marching rows against scikit-fmm on the office 1024^2 and the warehouse alone, in a
minute; benchmarks/fastmarching.py).

Every figure is the minimum of interleaved repeats, and every row records the threads
gridcov used, the machine's cores and the cores other processes held while it was taken.
A case taken while they held more than ``--max-others`` cores is re-taken (after waiting
up to ``--wait`` seconds for the machine to be idle) at most ``--retries`` times, and
marked busy if it never was. ``--readme`` then rewrites README's speed table from the
output file (``python -m benchmarks.readme`` does that alone).
"""

import argparse
import platform
import time
from pathlib import Path

import numpy as np

from . import anyangle, bench_render, fastmarching, load, readme, suite

SECTIONS = ("partitions", "lloyd", "steps", "deploy", "incremental", "cores", "compile", "memory", "sweep",
            "render", "anyangle", "fastmarching")


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--quick", action="store_true", help="smaller sizes, for a first look")
    parser.add_argument("--repeats", type=int, default=7, help="timed runs per case (minimum kept)")
    parser.add_argument("--only", default=",".join(SECTIONS), help="comma-separated sections")
    parser.add_argument("--out", type=Path, default=Path(__file__).resolve().parent / "results")
    parser.add_argument("--max-others", type=float, default=suite.LOAD_LIMIT,
                        help="cores other processes may hold while a figure is taken (default %(default)s)")
    parser.add_argument("--retries", type=int, default=suite.RETRIES,
                        help="re-takes of a case taken on a busier machine (default %(default)s)")
    parser.add_argument("--wait", type=float, default=suite.WAIT_S,
                        help="seconds to wait for an idle machine before each take (default %(default)s)")
    parser.add_argument("--readme", action="store_true", help="rewrite README's speed table from the results")
    parser.add_argument("--cases", default="",
                        help="partitions: only the cases whose '<label> <sites> sites' contains one of these "
                             "comma-separated strings, e.g. 'office 1024x1024 64 sites,warehouse' (give --out "
                             "another folder to keep the full results)")
    args = parser.parse_args()
    chosen = [s.strip() for s in args.only.split(",") if s.strip()]
    unknown = set(chosen) - set(SECTIONS)
    if unknown:
        parser.error(f"--only: unknown section(s) {', '.join(sorted(unknown))}; expected some of {', '.join(SECTIONS)}")
    if args.repeats < 1 or args.retries < 0 or args.max_others < 0 or args.wait < 0:
        parser.error("--repeats must be >= 1; --retries, --max-others and --wait >= 0")
    suite.LOAD_LIMIT, suite.RETRIES, suite.WAIT_S = args.max_others, args.retries, args.wait
    suite.CASES = tuple(c.strip() for c in args.cases.split(",") if c.strip())
    import gridcov, numba, scipy
    from gridcov._parallel import worker_count
    results = {
        "machine": (f"{platform.processor() or platform.machine()}, {load.cores()} cores, Python "
                    f"{platform.python_version()}, numpy {np.__version__}, scipy {scipy.__version__}, "
                    f"numba {numba.__version__}, gridcov {gridcov.__version__}; minimum of {args.repeats} "
                    f"interleaved runs; {time.strftime('%Y-%m-%d')}"),
        "cores": load.cores(), "threads": worker_count(), "load_limit": args.max_others,
        "loadavg_at_start": load.loadavg(), "sections": {},
    }
    for name in chosen:
        t0 = time.perf_counter()
        sections = {"render": bench_render.section_render, "anyangle": anyangle.section_anyangle,
                    "fastmarching": fastmarching.section_fastmarching}
        section = sections[name] if name in sections else getattr(suite, f"section_{name}")
        rows = section(args.quick, args.repeats)
        results["sections"][name] = rows
        busy = sum(bool(r.get("busy")) for r in rows)
        print(f"{name}: {len(rows)} rows in {time.perf_counter() - t0:.0f} s"
              + (f"; {busy} taken on a busy machine (marked)" if busy else ""), flush=True)
        suite.write(results, args.out)
    if "partitions" in results["sections"]:
        results["sections"]["scaling"] = suite.section_scaling(results["sections"]["partitions"])
    suite.write(results, args.out)
    print(f"wrote {args.out / 'results.md'}")
    if args.readme:
        for what in readme.update(readme.ROOT / "README.md", results):
            print(f"not measured in this run, left out of README: {what}")
        print("wrote README's speed table")


if __name__ == "__main__":
    main()
