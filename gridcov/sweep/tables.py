"""The tables of a sweep: every finished row of its grid, in grid order, as CSV and
Parquet, and the mean and standard deviation over the seeds per combination of the
other axes (CSV and Markdown)."""

from __future__ import annotations

import csv
import io
from pathlib import Path

import numpy as np

from .._atomic import write_bytes, write_text
from .folder import read_parts
from .plots import plot_summary
from .spec import INPUT_COLUMNS, RESULT_COLUMNS, TRAILING_COLUMNS, Sweep, hashable


def write_tables(sweep: Sweep, out_dir) -> tuple[list, list, dict]:
    """Write results.csv (and .parquet), summary.csv/.md and the plots from the finished
    rows of this sweep's grid; returns (rows, files written, notes)."""
    out = Path(out_dir)
    parts = read_parts(out)
    columns = sweep.columns
    ids = sweep.tasks.ids() if parts else np.empty(0, dtype="S16")
    mine = ids[np.isin(ids, np.array(sorted(parts), dtype="S16"))] if parts else ids    # in grid order
    rows = [{c: parts[i.decode()].get(c) for c in columns} for i in mine]
    files, notes = [], {}
    stale = len(parts) - len(rows)
    if stale:
        notes["parts"] = f"{stale} finished rows in parts/ are of tasks not in this grid; not in the tables"
    write_text(out / "results.csv", _csv(rows, columns), overwrite=True)
    files.append("results.csv")
    parquet = _parquet(rows, columns)
    if parquet is None:
        notes["parquet"] = "pyarrow is not installed: results.csv only"
    else:
        write_bytes(out / "results.parquet", parquet, overwrite=True)
        files.append("results.parquet")
    groups = summarise(rows, sweep)
    group_columns = [c for c in sweep.varying if c != "seed"]
    write_text(out / "summary.csv", _csv(groups, group_columns + list(SUMMARY_COLUMNS)), overwrite=True)
    write_text(out / "summary.md", summary_markdown(groups, group_columns), overwrite=True)
    files += ["summary.csv", "summary.md"]
    drawn = plot_summary(rows, sweep, out / "plots")
    files += [f"plots/{name}" for name in drawn]
    if not drawn:
        notes["plots"] = "no finished task to plot"
    return rows, files, notes


def _csv(rows: list, columns) -> str:
    buf = io.StringIO()
    writer = csv.writer(buf, lineterminator="\n")
    writer.writerow(columns)
    for row in rows:
        writer.writerow(["" if row.get(c) is None else repr(row[c]) if isinstance(row[c], float) else
                         str(row[c]).lower() if isinstance(row[c], bool) else row[c] for c in columns])
    return buf.getvalue()


def _parquet(rows: list, columns) -> bytes | None:
    try:
        import pyarrow as pa
        import pyarrow.parquet as pq
    except ImportError:
        return None
    table = pa.table({c: pa.array([row.get(c) for row in rows], type=_arrow_type(pa, c, rows)) for c in columns})
    sink = pa.BufferOutputStream()
    pq.write_table(table, sink)
    return sink.getvalue().to_pybytes()


INT_COLUMNS = ("robots", "iterations", "seed", "patience", "steps", "converged_step", "free_cells")


BOOL_COLUMNS = ("deploy", "converged")


FLOAT_COLUMNS = ("max_speed", "dt", "tol", "sensing_radius", "initial_cost", "final_cost", "improvement",
                 "best_cost", "covered_fraction", "detection", "distance_m", "wall_s")


def _arrow_type(pa, column: str, rows: list):
    """The column's type: fixed for gridcov's columns, inferred for [sweep.vary] ones."""
    if column in INT_COLUMNS:
        return pa.int64()
    if column in BOOL_COLUMNS:
        return pa.bool_()
    if column in FLOAT_COLUMNS:
        return pa.float64()
    if column in INPUT_COLUMNS or column in RESULT_COLUMNS or column in TRAILING_COLUMNS:
        return pa.string()
    return None


SUMMARY_COLUMNS = ("runs", "failed", "final_cost_mean", "final_cost_std", "initial_cost_mean", "improvement_mean",
                   "settled", "converged_step_mean", "converged_step_std", "covered_fraction_mean", "wall_s_mean")


def summarise(rows: list, sweep: Sweep) -> list[dict]:
    """Per combination of the varying inputs other than the seed (in grid order): the
    runs, the failures, mean and standard deviation (n - 1) of the final cost over the
    successful runs, mean start cost and improvement, how many settled and the mean and
    standard deviation of the step at which they did, the mean covered fraction and time."""
    keys = [c for c in sweep.varying if c != "seed"]
    groups: dict = {}
    for row in rows:
        groups.setdefault(tuple(hashable(row.get(c)) for c in keys), []).append(row)
    out = []
    for key, members in groups.items():
        ok = [r for r in members if r.get("status") == "ok"]
        settled = [r["converged_step"] for r in ok if r.get("converged")]
        covered = [r["covered_fraction"] for r in ok if r.get("covered_fraction") is not None]
        out.append({**dict(zip(keys, key)), "runs": len(members), "failed": len(members) - len(ok),
                    "final_cost_mean": _mean([r["final_cost"] for r in ok]),
                    "final_cost_std": _std([r["final_cost"] for r in ok]),
                    "initial_cost_mean": _mean([r["initial_cost"] for r in ok]),
                    "improvement_mean": _mean([r["improvement"] for r in ok if r.get("improvement") is not None]),
                    "settled": len(settled), "converged_step_mean": _mean(settled),
                    "converged_step_std": _std(settled), "covered_fraction_mean": _mean(covered),
                    "wall_s_mean": _mean([r["wall_s"] for r in members if r.get("wall_s") is not None])})
    return out


def _mean(values) -> float | None:
    return float(np.mean(values)) if len(values) else None


def _std(values) -> float | None:
    return float(np.std(values, ddof=1)) if len(values) > 1 else None


def _number(x: float) -> str:
    """Readable at a glance: 94,612 / 518 / 9.98 / 0.0123 / 1.234e+08."""
    if x != 0 and not 1e-3 <= abs(x) < 1e7:
        return f"{x:.3e}"
    return f"{x:,.0f}" if abs(x) >= 100 else f"{x:.3g}"


def _pm(mean, std) -> str:
    if mean is None:
        return "-"
    return _number(mean) if std is None else f"{_number(mean)} ± {_number(std)}"


def summary_markdown(groups: list[dict], keys: list) -> str:
    """The summary as a Markdown table."""
    head = [*keys, "runs", "final cost H", "improvement", "settled", "settled at step", "covered", "s/run"]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for g in groups:
        cells = [str(g[k]) for k in keys]
        cells += [f"{g['runs']}" + (f" ({g['failed']} failed)" if g["failed"] else ""),
                  _pm(g["final_cost_mean"], g["final_cost_std"]),
                  "-" if g["improvement_mean"] is None else f"{100 * g['improvement_mean']:.1f} %",
                  f"{g['settled']}/{g['runs'] - g['failed']}",
                  _pm(g["converged_step_mean"], g["converged_step_std"]),
                  "-" if g["covered_fraction_mean"] is None else f"{100 * g['covered_fraction_mean']:.1f} %",
                  "-" if g["wall_s_mean"] is None else f"{g['wall_s_mean']:.2f}"]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


__all__ = ["write_tables", "summarise", "summary_markdown", "SUMMARY_COLUMNS"]
