"""README's speed table, written from benchmarks/results/results.json.

    python -m benchmarks.readme [--results FILE] [--readme FILE]

The table sits between ``<!-- benchmarks:table -->`` and ``<!-- /benchmarks:table -->``
in README.md and is replaced whole, so it always says what the output file says. Each
line names the run it comes from (machine, date, threads, cores and the most cores other
processes held during any of its figures); a figure taken on a busy machine is marked.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
START, END = "<!-- benchmarks:table -->", "<!-- /benchmarks:table -->"


def _find(results: dict, section: str, case: str, sites: int | None = None) -> dict | None:
    for row in results["sections"].get(section, []):
        if row.get("case") == case and (sites is None or row.get("sites") == sites):
            return row
    return None


def _ms(seconds: float) -> str:
    ms = 1e3 * seconds
    return f"{ms:.3g} ms" if ms < 100 else f"{ms:.0f} ms"


def _x(ratio: float, bold: bool = False) -> str:
    text = f"{ratio:.3g}x" if ratio < 100 else f"{ratio:.0f}x"
    return f"**{text}**" if bold else text


def lines(results: dict) -> tuple[list[str], list[str]]:
    """The table's lines and the names of the figures the results lack."""
    rows, missing, used = [], [], []

    def row(what, sources, make):
        """One table line from result rows ``sources`` ((section, case, sites) each)."""
        found = [_find(results, *src) for src in sources]
        if any(f is None for f in found):
            missing.append(what)
            return
        try:
            cells = make(*found)
        except KeyError:   # a results file from an older suite
            missing.append(what)
            return
        used.extend(found)
        busy = any(f.get("busy") for f in found)
        rows.append("| " + " | ".join([what + (" (busy machine)" if busy else ""), *cells]) + " |")

    office, warehouse = ("partitions", "office 1024x1024", 64), ("partitions", "warehouse (Nav2, 0.03 m)", 64)
    row("Dijkstra partition, office 1024 x 1024, 64 sites", [office], lambda r: (
        _ms(r["gridcov_dijkstra_s"]), f"scipy csgraph solve alone {_ms(r['scipy_solve_s'])}",
        _x(r["dijkstra_vs_scipy_solve"], True)))
    row("same, against one pass that sums each cell's moments (one thread)", [office], lambda r: (
        f"{r['dijkstra_ns_per_free_cell']:.1f} ns per free cell", _ms(r["moments_pass_s"]),
        _x(r["dijkstra_vs_moments_pass"]) + " the pass"))
    row("same, against `skimage.graph.MCP_Geometric`", [office], lambda r: (
        _ms(r["gridcov_dijkstra_s"]), _ms(r["skimage_mcp_s"]), _x(r["dijkstra_vs_skimage"])))
    row("Dijkstra partition, Nav2 warehouse (1674 x 1006, real), 64 sites", [warehouse], lambda r: (
        _ms(r["gridcov_dijkstra_s"]), f"scipy solve alone {_ms(r['scipy_solve_s'])}; moments pass "
        f"{_ms(r['moments_pass_s'])}", f"{_x(r['dijkstra_vs_scipy_solve'], True)}; "
        f"{_x(r['dijkstra_vs_moments_pass'])} the pass"))
    small = [("partitions", name, 64) for name in ("willow (ROS, 0.1 m)", "intel (SLAM, 0.05 m)", "64room (MovingAI)")]
    row("Dijkstra partition, Willow / Intel / 64room (real, 0.1-0.25 M free cells)", small, lambda *r: (
        " / ".join(_ms(x["gridcov_dijkstra_s"]) for x in r), "scipy solve alone",
        " / ".join(_x(x["dijkstra_vs_scipy_solve"]) for x in r)))
    row("fast marching partition, office 1024 x 1024, 64 sites", [office], lambda r: (
        _ms(r["gridcov_fmm_s"]), f"scikit-fmm distance alone {_ms(r['skfmm_distance_s'])}",
        _x(r["fmm_vs_skfmm_distance"], True)))
    row("same, labels included", [office], lambda r: (
        _ms(r["gridcov_fmm_s"]), f"scikit-fmm distance + extension velocities {_ms(r['skfmm_distance_labels_s'])}",
        _x(r["fmm_vs_skfmm_labels"])))
    row("fast marching, Nav2 warehouse", [warehouse], lambda r: (
        _ms(r["gridcov_fmm_s"]), f"scikit-fmm distance alone {_ms(r['skfmm_distance_s'])}",
        _x(r["fmm_vs_skfmm_distance"], True)))
    for label, case in (("office 1024 x 1024", "office 1024x1024"), ("Nav2 warehouse", "warehouse (Nav2, 0.03 m)")):
        # minima, as every figure here ("_min_s"; rows of older runs held minima in "_s")
        least = lambda r, k: r.get(f"{k}_min_s", r[f"{k}_s"])
        row(f"any-angle partition (exact), {label}, 64 sites", [("anyangle", case, 64)], lambda r: (
            _ms(least(r, "anyangle")), f"scipy solve alone {_ms(least(r, 'scipy_solve'))}; gridcov's Dijkstra "
            f"{_ms(least(r, 'dijkstra'))}", f"{_x(least(r, 'scipy_solve') / least(r, 'anyangle'))}; "
            f"{_x(least(r, 'anyangle') / least(r, 'dijkstra'))} Dijkstra"))
    step = ("lloyd", "Lloyd step, office 1024x1024, 64 robots, 1 m/s", None)
    row("Lloyd step (partition, centroids, cost, motion), office 1024 x 1024, 64 robots", [step], lambda r: (
        _ms(r["gridcov_step_s"]), f"the same step in scipy + numpy {_ms(r['scipy_numpy_step_s'])}",
        _x(r["vs_scipy_numpy_step"], True)))
    row("the same step from scratch (no incremental update)", [step], lambda r: (
        _ms(r["gridcov_step_from_scratch_s"]),
        f"{_ms(r['scipy_numpy_step_s'])}; the partition alone {_ms(r['partition_alone_s'])}",
        f"{_x(r['scratch_vs_scipy_numpy_step'])}; {_x(r['scratch_step_vs_partition'])} the partition"))
    sizes = ("office 256x256", "office 512x512", "office 1024x1024", "office 2048x2048")
    for phase in ("steps 1-20", "converging tail, steps 60-90"):
        sources = [("steps", f"{size}, 64 robots, 1 m/s, {phase}", None) for size in sizes]
        row(f"Lloyd step against a fresh partition at the same positions, office 256^2 to 2048^2, {phase}",
            sources, lambda *r: (" / ".join(_ms(x["step_s"]) for x in r), " / ".join(_ms(x["partition_s"]) for x in r),
                                 " / ".join(_x(x["step_vs_partition"]) for x in r)))
    tails = [("steps", f"{size}, 64 robots, 1 m/s, converging tail, steps 60-90", None) for size in sizes]
    row("the same tails: cells changed (label or distance) per step, and the steps' time per changed cell", tails,
        lambda *r: (" / ".join(f"{x['mean_changed_cells']:.3g}" for x in r),
                    " / ".join(f"{x['ns_per_changed_cell']:.3g} ns" for x in r),
                    "fixed part " + " / ".join(_ms(x["fit_fixed_s"]) for x in r)))
    reals = [("steps", f"{name}, 64 robots, 1 m/s, {phase}", None) for name in ("willow", "intel")
             for phase in ("steps 1-20", "converging tail, steps 60-90")]
    row("Lloyd step against a fresh partition, Willow / Intel, steps 1-20 and converging tail", reals,
        lambda *r: (" / ".join(_ms(x["step_s"]) for x in r), " / ".join(_ms(x["partition_s"]) for x in r),
                    " / ".join(_x(x["step_vs_partition"]) for x in r)))
    deploys = [("deploy", f"deploy, {name}, 32 robots", None) for name in ("willow (ROS, 0.1 m)", "intel (SLAM, 0.05 m)")]
    row("deploy (defaults), Willow / Intel, 32 robots", deploys, lambda a, b: (
        f"{a['deploy_s']:.2f} / {b['deploy_s']:.2f} s, H {a['deploy_cost']:.0f} / {b['deploy_cost']:.0f}",
        f"one Lloyd run {a['lloyd_run_s']:.2f} / {b['lloyd_run_s']:.2f} s, H {a['lloyd_cost']:.0f} / {b['lloyd_cost']:.0f}",
        f"{a['deploy_vs_lloyd_runs']:.3g} / {b['deploy_vs_lloyd_runs']:.3g} runs"))
    row("deploy with every run and relocation trial to its end (no give-up, no stall stop)", deploys, lambda a, b: (
        f"{a['every_trial_to_the_end_s']:.2f} / {b['every_trial_to_the_end_s']:.2f} s, "
        f"H {a['every_trial_to_the_end_cost']:.0f} / {b['every_trial_to_the_end_cost']:.0f}",
        f"{a['every_trial_to_the_end_steps']} / {b['every_trial_to_the_end_steps']} Lloyd steps; deploy "
        f"{a['deploy_steps']} / {b['deploy_steps']}", ""))
    row("deploy with four k-means++ starts (starts=4, the default before)", deploys, lambda a, b: (
        f"{a['four_starts_s']:.2f} / {b['four_starts_s']:.2f} s, "
        f"H {a['four_starts_cost']:.0f} / {b['four_starts_cost']:.0f}",
        f"{a['four_starts_steps']} / {b['four_starts_steps']} Lloyd steps; deploy "
        f"{a['deploy_steps']} / {b['deploy_steps']}", ""))
    for label, name in (("converging tail", "converging tail (1 m/s), steps 60-90"),
                        ("whole run from a random start", "whole run from a random start (1 m/s), steps 1-60"),
                        ("every robot changing cell every step", "every robot moves up to 3 cells per step (0.15 m/s)")):
        sources = [("incremental", f"{n} robots: {name}", None) for n in (64, 256)]
        row(f"incremental partition, {label}, 64 / 256 robots", sources, lambda a, b: (
            f"{_ms(a['incremental_s'])} / {_ms(b['incremental_s'])}",
            f"gridcov from scratch {_ms(a['from_scratch_s'])} / {_ms(b['from_scratch_s'])}",
            f"{_x(a['speedup'])} / {_x(b['speedup'])}"))
    row("the paper's experiment (20 robots, fast marching)", [("lloyd", "paper experiment (20 robots, fmm, 1 m/s)", None)],
        lambda r: (f"{r['seconds']:.2f} s, {r['steps']} steps", "", ""))
    cores = [("cores", "Dijkstra partition (two halves + exact join), office 1024x1024, 64 sites", None),
             ("cores", "moments (area, mass, centroids, cost), 1024x1024, 64 sites", None)]
    row("second core: Dijkstra partition / moments", cores, lambda p, m: (
        f"{_ms(p['two_cores_s'])} / {_ms(m['two_cores_s'])}",
        f"one core {_ms(p['one_core_s'])} / {_ms(m['one_core_s'])}", f"{_x(p['speedup'])} / {_x(m['speedup'])}"))
    first = [("compile", "first partition (both engines) + two controller steps, small map", None)]
    row("first call in a fresh environment: compile / later processes: cache load", first, lambda r: (
        f"{r['compile_s']:.1f} s / {r['cache_load_s']:.2f} s", "", ""))
    readme_run = [("compile", "README's first gridcov run (Willow, 16 robots) in a fresh environment", None)]
    row("README's first `gridcov run` in a fresh environment, after `gridcov compile` / without", readme_run,
        lambda r: (f"{r['run_after_compile_s']:.1f} s / {r['run_cold_s']:.1f} s",
                   f"`gridcov compile` at install {r['gridcov_compile_s']:.1f} s", ""))
    others = [r["others_cores"] for r in used if r.get("others_cores") is not None]
    threads = sorted({r["threads"] for r in used if "threads" in r})
    cores_seen = sorted({r["cores"] for r in used if "cores" in r})
    header = [f"From `benchmarks/results/results.json`: {results['machine']}.",
              f"gridcov threads: {', '.join(map(str, threads)) or '?'} of {', '.join(map(str, cores_seen)) or '?'} "
              f"cores; other processes held at most {max(others):.2f} cores during any of these figures."
              if others else "The run did not record the machine's load.", "",
              "| what | gridcov | the peer | ratio |", "|---|---|---|---|"]
    return header + rows, missing


def update(readme: Path, results: dict) -> list[str]:
    """Replace README's table with the one written from ``results``; returns what the
    results lacked (those lines are left out)."""
    text = readme.read_text()
    if START not in text or END not in text:
        raise SystemExit(f"{readme}: expected the markers {START} and {END} around the speed table")
    table, missing = lines(results)
    head, rest = text.split(START, 1)
    _, tail = rest.split(END, 1)
    from gridcov._atomic import write_text

    write_text(readme, head + START + "\n" + "\n".join(table) + "\n" + END + tail, overwrite=True)
    return missing


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--results", type=Path, default=ROOT / "benchmarks/results/results.json")
    parser.add_argument("--readme", type=Path, default=ROOT / "README.md")
    args = parser.parse_args(argv)
    missing = update(args.readme, json.loads(args.results.read_text()))
    for what in missing:
        print(f"not in {args.results.name}, left out: {what}", file=sys.stderr)
    print(f"wrote the speed table of {args.readme}")


if __name__ == "__main__":
    main()
