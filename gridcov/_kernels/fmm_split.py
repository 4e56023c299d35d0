"""Fast marching on two cores: the map's two halves, split at one row, and their join
(see ``march_split``); the queue itself is gridcov._kernels.fmm."""

from __future__ import annotations

import numpy as np

from .. import config
from .._parallel import map_tasks
from .fmm import FROZEN, OBSTACLE, REVISIT, SEED, march_all


def march_seeded(free, state, T, labels, first, resolution, order, seeded, site_rc, want_waypoints,
                 limit=np.inf, above=None):
    """March from the ``seeded`` cells (see ``_seed``) over the whole map; the cells no
    site reaches keep the label -1 (UNLABELLED).

    A map with at least ``config.FMM_SPLIT_MIN_CELLS`` free cells (and 64 rows) is
    marched as two halves and their join (``march_split``), on two threads when there
    are two, one after the other otherwise: the result depends on the map, never on
    the cores. ``above``: the free cells in each row and all rows above it, if the
    caller keeps them with the map."""
    h, w = free.shape
    pw = w + 2
    if above is None:
        above = np.cumsum(np.count_nonzero(free, axis=1))
    if h >= 64 and int(above[-1]) >= config.FMM_SPLIT_MIN_CELLS:
        march_split(free, state, T, labels, first, resolution, order, seeded, site_rc, want_waypoints, limit,
                    above)
    else:
        march_all(state, T, labels, first, pw, resolution, order, seeded, want_waypoints, site_rc,
               capacity=max(4096, 4 * (h + w)), limit=limit)


def march_split(free, state, T, labels, first, resolution, order, seeded, site_rc, want_waypoints,
                limit=np.inf, above=None):
    """Fast marching as two halves and their join.

    One map row (``cut_row``, chosen from the map and the sites alone) becomes a wall
    for a while; the halves above and below it march at once from their own seeds.
    Then the row is opened: its seeds and the frozen cells beside it (REVISIT) start a
    march of the join, which freezes the row and opens again any cell another site now
    reaches sooner, and so on outward, as the marcher had done on the whole map (it
    differs from that only by the order within buckets, as the untidy queue does
    anyway)."""
    h, w = free.shape
    pw = w + 2
    cut = cut_row(free, site_rc, above)
    wall = slice((cut + 1) * pw, (cut + 2) * pw)
    row_state = state[wall].copy()
    state[wall] = OBSTACLE
    seed_rows = seeded // pw
    halves = [seeded[seed_rows < cut + 1], seeded[seed_rows > cut + 1]]
    map_tasks(lambda placed: march_all(state, T, labels, first, pw, resolution, order, placed, want_waypoints,
                                    site_rc, capacity=max(4096, 2 * (h + w)), limit=limit), halves)
    state[wall] = row_state
    beside = np.arange(cut * pw, (cut + 3) * pw)
    beside = beside[(state[beside] == FROZEN) | (state[beside] == SEED)]
    state[beside[state[beside] == FROZEN]] = REVISIT
    order_by_time = np.argsort(T[beside], kind="stable")
    march_all(state, T, labels, first, pw, resolution, order, np.zeros(0, dtype=np.int64), want_waypoints, site_rc,
           seeds=beside[order_by_time], rejoin=True, capacity=max(4096, 4 * (h + w)), limit=limit)


def cut_row(free: np.ndarray, site_rc: np.ndarray, above: np.ndarray | None = None) -> int:
    """The map row ``march_split`` walls off: where half the free cells lie above,
    moved within 1/32 of the rows to the row with the fewest free cells and no site
    within the seeding radius and a cell of it (a thin row is crossed by fewer fronts);
    from the map and the sites alone, so the result is the same on any machine.
    ``above``: the free cells in each row and the rows above it, if already known."""
    h = free.shape[0]
    if above is None:
        above = np.cumsum(np.count_nonzero(free, axis=1))
    target = int(np.clip(np.searchsorted(above, above[-1] / 2), 1, h - 2))
    reach = max(1, h // 32)
    rows = np.arange(max(1, target - reach), min(h - 2, target + reach) + 1)
    in_row = np.diff(above, prepend=0)[rows]
    near = float(config.FMM_SEED_RADIUS) + 1.0
    near_site = (np.abs(rows[:, None] - site_rc[None, :, 0]) <= near).any(axis=1) if len(site_rc) else \
        np.zeros(len(rows), dtype=bool)
    best = np.lexsort((np.abs(rows - target), near_site, in_row))[0]
    return int(rows[best])
