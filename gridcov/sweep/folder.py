"""A sweep's folder: ``sweep.json`` (what was swept, every session) and ``parts/``, one
row per finished task. A folder is taken only when new or empty, or when its sweep.json
is a gridcov sweep record; one session at a time writes into it (an OS file lock,
:mod:`gridcov._lock`), its temporary files named with the sweep's id."""

from __future__ import annotations

import contextlib
import json
import re
from pathlib import Path

from .._atomic import write_json
from .._lock import LOCK_NAME
from ..errors import OutputExistsError, SweepError
from .spec import Sweep

FORMAT = "gridcov-sweep"


def sweep_dir(sweep: Sweep, out_dir=None) -> Path:
    """Where a sweep's folder is: ``out_dir``, else ``[sweep] dir``, else ``sweeps/<name>``."""
    if out_dir is not None:
        return Path(out_dir)
    if sweep.dir is not None:
        return sweep.dir
    return Path("sweeps") / re.sub(r"[^A-Za-z0-9._-]+", "_", sweep.name or "sweep")


def claim(out: Path) -> dict | None:
    """The folder's sweep.json, or None for a new folder; refuses anything else."""
    if out.exists() and not out.is_dir():
        raise OutputExistsError(f"{out}: exists and is not a folder")
    record = out / "sweep.json"
    if record.exists():
        try:
            data = json.loads(record.read_text(encoding="utf-8"))
        except (ValueError, UnicodeDecodeError) as exc:
            raise SweepError(f"{record}: not readable JSON ({exc})") from None
        if not isinstance(data, dict) or data.get("format") != FORMAT:
            raise SweepError(f"{record}: not a gridcov sweep record")
        return data
    if out.exists() and any(e.name != LOCK_NAME for e in out.iterdir()):
        raise OutputExistsError(f"{out}: exists and is not a gridcov sweep folder (no sweep.json); refusing to "
                                f"write into it; choose another folder")
    return None


def read_parts(out_dir) -> dict:
    """Every finished row in a sweep folder, by task id (unreadable parts are skipped:
    they are written atomically, so only a foreign file can be one)."""
    rows = {}
    parts = Path(out_dir) / "parts"
    if parts.is_dir():
        for path in sorted(parts.glob("*.json")):
            with contextlib.suppress(ValueError, UnicodeDecodeError, OSError):
                row = json.loads(path.read_text(encoding="utf-8"))
                if isinstance(row, dict) and row.get("task_id") == path.stem:
                    rows[path.stem] = row
    return rows


def write_part(out: Path, row: dict) -> None:
    write_json(out / "parts" / f"{row['task_id']}.json", row, indent=None, overwrite=True)


def write_record(out: Path, record: dict) -> None:
    write_json(out / "sweep.json", record, overwrite=True)


__all__ = ["sweep_dir", "claim", "read_parts", "write_part", "write_record", "FORMAT"]
