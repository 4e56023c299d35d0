"""Scale figures of issue 18: a sweep of 10^6 tasks, and a long run's record.

    .venv/bin/python -m benchmarks.scale            # prints a Markdown table
    .venv/bin/python -m benchmarks.scale --quick    # 10^5 tasks, 2*10^4 steps

Measured:

* ``gridcov sweep --dry-run`` of a 10^6-task grid: wall time and peak memory (a fresh
  process: imports included), and the time to compute every task id (what a dry run or
  a session needs once its folder has rows);
* a run's record of 16 robots: memory per step kept in memory (the library's record)
  and with the runner's trajectory files, bytes per step on disk, and what a checkpoint
  costs after T steps: appending (now) against rewriting the whole record (``run.npz``,
  before).
"""

from __future__ import annotations

import argparse
import io
import os
import resource
import subprocess
import sys
import tempfile
import time
import tracemalloc
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent


def sweep_file(folder: Path, seeds: int) -> Path:
    """The issue's sweep (2 maps x 5 robot counts x 2 starts x 2 methods x ``seeds``
    seeds: 10^6 tasks at 25 000 seeds), written to ``folder``/million.toml; the test of
    its dry run writes it here too."""
    path = folder / "million.toml"
    path.write_text(f"""
[motion]
iterations = 50
[sweep]
dir = "out"
maps = ["{ROOT / 'maps/u_passage.yaml'}", "{ROOT / 'maps/maze.yaml'}"]
robots = [4, 8, 16, 32, 64]
starts = ["random", "kmeans++"]
methods = ["dijkstra", "fmm"]
seeds = [{", ".join(map(str, range(seeds)))}]
""")
    return path


def dry_run(path: Path) -> dict:
    before = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss
    t0 = time.perf_counter()
    proc = subprocess.run([sys.executable, "-m", "gridcov", "sweep", str(path), "--dry-run"], capture_output=True,
                          text=True, env=dict(os.environ, PYTHONPATH=str(ROOT)), check=True)
    seconds = time.perf_counter() - t0
    peak = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss
    return {"seconds": seconds, "peak_mb": max(peak, before) / 1024, "said": proc.stdout.strip().splitlines()[-1]}


def task_ids(path: Path) -> float:
    import warnings

    from gridcov import sweep as sweeps

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        grid = sweeps.load_sweep(path)
    t0 = time.perf_counter()
    grid.tasks.ids()
    return time.perf_counter() - t0


def fake_step(t, n, rng):
    from gridcov.stepping import Step

    before, after = rng.random((n, 2)), rng.random((n, 2))
    return Step(index=t, positions=before, goals=rng.random((n, 2)), new_positions=after, moved=rng.random(n),
                paths=tuple(np.stack([before[i], (before[i] + after[i]) / 2, after[i]]) for i in range(n)),
                partition=None, cost=float(t), seconds=0.001)


def record_figures(steps: int, n: int = 16) -> dict:
    from gridcov.runner.trajectory import TrajectoryFiles
    from gridcov.stepping import RunRecord

    rng = np.random.default_rng(0)
    out = {}
    with tempfile.TemporaryDirectory() as tmp:
        for name in ("memory", "files"):
            store = TrajectoryFiles.create(Path(tmp) / name, np.zeros((n, 2))) if name == "files" else None
            record = RunRecord(np.zeros((n, 2)), tol=0.0, patience=10 ** 9, store=store)
            tracemalloc.start()
            base = tracemalloc.get_traced_memory()[0]
            for t in range(steps):
                record.add(fake_step(t, n, rng))
            out[f"{name}_bytes_per_step"] = (tracemalloc.get_traced_memory()[0] - base) / steps
            tracemalloc.stop()
            if store is not None:
                for _ in range(3):                      # a checkpoint: 1000 new steps appended
                    for t in range(1000):
                        record.add(fake_step(steps + t, n, rng))
                    t0 = time.perf_counter()
                    store.commit()
                    out["append_checkpoint_ms"] = (time.perf_counter() - t0) * 1e3
                total = sum(f.stat().st_size for f in (Path(tmp) / name).iterdir())
                out["disk_bytes_per_step"] = total / record.steps
                # before: every checkpoint wrote the whole record as run.npz
                t0 = time.perf_counter()
                buf = io.BytesIO()
                ends = np.asarray(record.store._files["path_ends.npy"].array()).reshape(-1)
                np.savez(buf, positions=record.positions, cost=record.costs, goals=record.goals, moved=record.moved,
                         path_points=record.store._files["path_points.npy"].array(), path_index=ends,
                         step_seconds=record.step_seconds)
                out["rewrite_checkpoint_ms"] = (time.perf_counter() - t0) * 1e3
                out["rewrite_mb"] = len(buf.getvalue()) / 2 ** 20
                store.close()
    return out


def main(argv=None) -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--quick", action="store_true")
    args = parser.parse_args(argv)
    seeds, steps = (2_500, 20_000) if args.quick else (25_000, 200_000)
    load = os.getloadavg()[0]
    with tempfile.TemporaryDirectory() as tmp:
        path = sweep_file(Path(tmp), seeds)
        dry = dry_run(path)
        ids_s = task_ids(path)
    rec = record_figures(steps)
    print(f"load average {load:.1f} on {os.cpu_count()} cores\n")
    print("| what | figure |\n|---|---|")
    print(f"| `--dry-run`, {seeds * 40:,} tasks | {dry['seconds']:.2f} s, peak {dry['peak_mb']:.0f} MB |")
    print(f"| every task id, {seeds * 40:,} tasks | {ids_s:.2f} s |")
    print(f"| record in memory, 16 robots | {rec['memory_bytes_per_step']:.0f} bytes/step |")
    print(f"| record in trajectory files, 16 robots | {rec['files_bytes_per_step']:.0f} bytes/step in memory, "
          f"{rec['disk_bytes_per_step']:.0f} bytes/step on disk |")
    print(f"| checkpoint after {steps + 3000:,} steps: append 1000 steps | {rec['append_checkpoint_ms']:.1f} ms |")
    print(f"| the same, rewriting the whole record (before) | {rec['rewrite_checkpoint_ms']:.0f} ms, "
          f"{rec['rewrite_mb']:.0f} MB in memory before writing |")
    print(f"\n({dry['said']})")


if __name__ == "__main__":
    main()
