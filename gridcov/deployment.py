"""Better than a local optimum: seeding, relocation and multi-start.

Lloyd's algorithm stops at a local optimum of the coverage cost, and on maps with rooms
and bottlenecks it can stop badly: robots that start in one wing seep slowly through a
door and the other wing stays under-covered. ``deploy`` searches further:

1. **Starts**: geodesic k-means++ seeding (each new site drawn with probability
   proportional to phi(q) d(q)^2, d the geodesic distance to the sites placed so far)
   from ``starts`` seeds (one by default), plus the robots' own positions when given.
2. **Lloyd** (discrete, jump to the goal) from each start until it settles or stops
   improving.
3. **Relocation**: take the robot whose removal costs least and the cell that costs most;
   split that cell in two with a two-site Lloyd inside it, put the robot on one half and
   the cell's owner on the other, run Lloyd again, and keep the result only if the cost
   fell. Try the next pairs until none helps or the budget is spent.
4. Keep the best configuration over all starts.

Everything is deterministic for a given seed (the budget counts partitions, not
seconds). A grid Lloyd run ends when it settles or comes back to a state it has seen
(it can cycle between neighbouring cells); it returns the best state it passed.
:func:`gridcov.assign_goals` (:mod:`gridcov.assignment`) then sends each robot to a
goal of the deployment, and :func:`plan_deployment` does both.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np

from ._kernels import common, search
from .assignment import Assignment, Drive, assign_goals, drive, geodesic_distance_matrix, shortest_path
from ._validate import choice, positive_int, readonly, seed_rng
from .choices import DEFAULT_METHOD, METHODS, OBJECTIVES, SEEDING_MODES
from .coverage import Coverage
from .density import as_density
from .errors import InputError, describe
from .grid import GridMap
from .incremental import IncrementalPartition
from .partition import Partition
from .starts import resolve_start, seeded_start, start_positions
from .stepping import RunRecord, StopRule


# -- results -------------------------------------------------------------------------------
@dataclass(frozen=True, eq=False, repr=False)
class Deployment:
    """The best configuration ``deploy`` found, and how.

    Attributes
    ----------
    positions : (N, 2) ndarray
        World metres.
    cost : float
        The locational cost H at ``positions``.
    partition : Partition
        The partition at ``positions``.
    start : str
        The start that led to it ("given", "kmeans++ seed 3", ...).
    history : tuple of dict
        One per stage: start, stage, steps, cost, accepted.
    steps_used : int
        Lloyd steps spent in all.
    relocations : int
        Relocations accepted on the way to the best.
    seconds : float
    settings : dict
    """

    positions: np.ndarray
    cost: float
    partition: Partition
    start: str
    history: tuple
    steps_used: int
    relocations: int
    seconds: float
    settings: dict = field(default_factory=dict)

    def __repr__(self) -> str:
        return (f"Deployment({len(self.positions)} robots, H = {self.cost:.4g} from the {self.start} start after "
                f"{self.relocations} relocations; {self.steps_used} Lloyd steps in {self.seconds:.2g} s)")


def deploy(grid: GridMap, start=None, *, robots: int | None = None, density=None, method: str = DEFAULT_METHOD,
           starts: int = 1, budget_steps: int = 4000, relocation_rounds: int = 20, candidates: int = 3,
           seed=0, lloyd_iterations: int = 500, progress=None) -> Deployment:
    """A near-optimal deployment of a team on ``grid``.

    Parameters
    ----------
    grid : GridMap
    start : (N, 2) array_like or str, optional
        The robots' current positions (then also a start of the search), or a start mode
        (with ``robots``; see :func:`gridcov.start_positions`).
    robots : int, optional
        The team size; needed when ``start`` is not given positions. (A team size as the
        second argument, or positions as ``robots=``, the old forms, still work with a
        DeprecationWarning.)
    density : array_like or callable, optional
    method : {"dijkstra", "fmm", "anyangle"}
        Cells and distances, as in :func:`gridcov.lloyd`.
    starts : int
        k-means++ starts (seeds ``seed``, ``seed + 1``, ...), besides the given positions.
        One by default: relocation does most of the work (on Willow and Intel, 32 robots,
        four starts' Lloyd costs spread over 9 and 18 %, their relocated ones over 2 and 1 %), and
        each start costs a whole search; ``starts=4`` keeps the best of four at about
        four times the time (0-1.4 % lower H for seeds 1-3 there, the same for seed 0).
    budget_steps : int
        The most Lloyd steps to spend in all (every partition computed counts one).
    relocation_rounds : int
        The most accepted relocations per start.
    candidates : int
        How many cheapest robots and costliest cells a relocation round tries.
    seed : int
    lloyd_iterations : int
        The most steps of one Lloyd run.
    progress : callable, optional
        ``progress("deploy", steps_used, budget_steps, detail)`` after every stage (a
        Lloyd run, a relocation tried); ``detail`` names the start, the stage, its cost
        and the best so far.

    Returns
    -------
    Deployment
    """
    t0 = time.perf_counter()
    if not isinstance(grid, GridMap):
        raise InputError(f"grid: expected a GridMap, got {describe(grid)}")
    start, robots = _old_deploy_arguments(start, robots)
    method = choice(method, "method", METHODS)
    starts = positive_int(starts, "starts", allow_zero=True)
    budget = positive_int(budget_steps, "budget_steps")
    rounds = positive_int(relocation_rounds, "relocation_rounds", allow_zero=True)
    candidates = positive_int(candidates, "candidates")
    lloyd_iterations = positive_int(lloyd_iterations, "lloyd_iterations")
    phi = as_density(grid, density)
    rng = seed_rng(seed)
    base_seed = int(rng.integers(0, 2 ** 31)) if isinstance(seed, np.random.Generator) else int(seed or 0)
    initial = []
    if start is None:
        if robots is None:
            raise InputError("robots: expected the team size (robots=N) or the robots' positions (start), got "
                             "neither")
        n = positive_int(robots, "robots")
        if starts == 0:
            raise InputError("starts: expected at least 1 when only the team size is given, got 0")
    else:
        given = resolve_start(grid, start, robots, seed=base_seed, density=phi)
        n = len(given)
        initial.append(("given" if not isinstance(start, str) else f"{start} start", given))
    for k in range(starts):
        initial.append((f"kmeans++ seed {base_seed + k}",
                        start_positions(grid, n, "kmeans++", seed=base_seed + k, density=phi)))
    search = _Search(grid, phi, method, budget, lloyd_iterations, progress)
    best = None
    for name, start in initial:
        if search.spent >= budget:
            break
        result = search.from_start(name, start, rounds, candidates)
        if best is None or result[1] < best[1]:
            best = result
    positions, cost, part, name, accepted = best
    return Deployment(positions=readonly(positions), cost=float(cost), partition=part, start=name,
                      history=tuple(search.history), steps_used=search.spent, relocations=accepted,
                      seconds=time.perf_counter() - t0,
                      settings={"method": method, "starts": starts, "budget_steps": budget,
                                "relocation_rounds": rounds, "candidates": candidates,
                                "seed": base_seed, "robots": n})


def _old_deploy_arguments(start, robots):
    """(start, robots) from the spellings of the last release: ``deploy(grid, 8)`` and
    ``deploy(grid, robots=positions)``."""
    import warnings

    if isinstance(start, (int, np.integer)) and not isinstance(start, bool):
        warnings.warn("deploy(grid, N) is deprecated; use deploy(grid, robots=N)", DeprecationWarning, stacklevel=3)
        if robots is not None:
            raise InputError(f"robots: given twice (as the second argument {start} and robots={robots!r})")
        return None, int(start)
    if robots is not None and not (isinstance(robots, (int, np.integer)) and not isinstance(robots, bool)):
        warnings.warn("deploy(grid, robots=positions) is deprecated; use deploy(grid, positions)",
                      DeprecationWarning, stacklevel=3)
        if start is not None:
            raise InputError("start: given twice (as start and as robots=)")
        return robots, None
    return start, robots


#: A relocation trial is given up once, after t >= 2 steps, the lowest cost it reached
#: is still above the cost it must beat by more than GIVE_UP / t (2.5 % after two steps,
#: 0.5 % after ten): a trial's cost falls mostly in its first steps. Measured on Willow and
#: Intel (32 robots), no trial given up this way would have won; it saves 29 % and 48 %
#: of the trials' steps.
GIVE_UP = 0.05


#: A run with nothing to beat (a start's Lloyd), or a trial already below the cost it
#: must beat, stops once its best cost is STALL steps old: it returns its best state
#: anyway, and a grid Lloyd's tail mostly shuffles robots between neighbouring cells at
#: a cost that creeps up as often as down. Measured on Willow, Intel and office (32, 32,
#: 24 robots, seeds 0-3): 8-25 % fewer steps; the default deployments' costs unchanged.
STALL = 3


class _Search:
    """Lloyd runs and relocations sharing one step budget."""

    def __init__(self, grid, phi, method, budget, lloyd_iterations, progress=None):
        self.grid = grid
        self.phi = phi
        self.method = method
        self.budget = budget
        self.lloyd_iterations = lloyd_iterations
        self.spent = 0
        self.history = []
        self.progress = progress
        self.best = math.inf
        self._partitions = None

    def note(self, entry: dict) -> None:
        self.history.append(entry)
        if entry["accepted"]:
            self.best = min(self.best, entry["cost"])
        if self.progress is not None:
            self.progress("deploy", self.spent, self.budget,
                          f"{entry['start']}, {entry['stage']}: H {entry['cost']:.4g} (best {self.best:.4g})")

    def lloyd(self, positions, beat: float | None = None, base: Partition | None = None):
        """Discrete Lloyd until no robot moves, the team returns to a state it has seen (a
        grid Lloyd can cycle between cells), or the budget ends; with ``beat`` (a trial
        that must end below that cost), also once it cannot (see ``GIVE_UP``). ``base``:
        the partition the positions were made from (a relocation's), to update from.
        Returns the best (positions, cost, partition) it passed through."""
        if self.method == "dijkstra" and self._partitions is None:
            self._partitions = IncrementalPartition(self.grid, density=self.phi)
        # a trial differs from its base in two robots, from the last trial's end in ~13
        if base is not None and self._partitions is not None and base.method == "dijkstra":
            self._partitions.restore(base)
        team = Coverage(self.grid, positions, density=self.phi, method=self.method, partitions=self._partitions)
        grid = self.grid
        # a Dijkstra partition depends on the robots' cells only: the same cells again is a cycle
        key = (lambda p: grid.world_to_cell(p).tobytes()) if self.method == "dijkstra" else None
        rule = StopRule(0.0, 1, team.positions, min_period=1 if key else 2, key=key)
        record = RunRecord(team.positions, tol=0.0, patience=1, keep=(), rule=rule, keep_best_partition=True)
        # every partition counts against the budget: one per step and the final one
        for _ in team.iter_steps(min(self.lloyd_iterations, self.budget - self.spent - 1), record):
            t, best = record.steps, record.best_cost
            if beat is not None and t >= 2 and best > beat * (1 + GIVE_UP / t):
                break     # given up: its best partition was the last one computed
            if (beat is None or best < beat) and t - 1 - record.best_step >= STALL:
                break     # it has what it came for and stopped improving
        unmoved = record.steps > 0 and not record.moved[-1].any()   # the team kept its partition
        self.spent += record.steps + (0 if unmoved or not record.finished else 1)
        return record.best_positions, record.best_cost, record.best_partition

    def from_start(self, name, start, rounds, candidates):
        positions, cost, part = self.lloyd(start)
        self.note({"start": name, "stage": "lloyd", "steps": self.spent, "cost": cost, "accepted": True})
        accepted = 0
        while accepted < rounds and self.spent < self.budget:
            better = self.relocate(positions, cost, part, candidates, name)
            if better is None:
                break
            positions, cost, part = better
            accepted += 1
        return positions, cost, part, name, accepted

    def relocate(self, positions, cost, part, candidates, name):
        """First improving relocation among the cheapest robots and costliest cells."""
        removal = removal_costs(part)
        cheapest = np.argsort(removal, kind="stable")[:candidates]
        costliest = np.argsort(-part.cell_cost, kind="stable")[:candidates]
        for j in costliest:
            halves = split_cell(part, int(j))
            if halves is None:
                continue
            for i in cheapest:
                if i == j or self.spent >= self.budget:
                    continue
                trial = positions.copy()
                trial[j], trial[i] = halves
                new_positions, new_cost, new_part = self.lloyd(trial, beat=cost, base=part)
                ok = new_cost < cost
                self.note({"start": name, "stage": f"relocate robot {int(i)} into cell {int(j)}",
                           "steps": self.spent, "cost": new_cost, "accepted": bool(ok)})
                if ok:
                    return new_positions, new_cost, new_part
        return None


def removal_costs(part: Partition) -> np.ndarray:
    """(N,) rise of H if each robot alone were removed and the others took its cell: the
    integral over its cell of phi (d2^2 - d^2), d2 the distance to the nearest other
    robot (inf where no other robot can reach the cell). One pass for all robots. Exact
    for Dijkstra partitions; for fast marching an upper estimate (d2 is grown on the
    grid from the cell's boundary)."""
    out = np.zeros(part.n_sites)
    unreachable = np.zeros(part.n_sites, dtype=np.bool_)
    search.removal_sums(part.flat_labels, part.flat_distance, _second_distances_flat(part),
                        np.ascontiguousarray(part.density, dtype=np.float64), part.padded_width, out, unreachable)
    out *= part.grid.cell_area
    out[unreachable] = np.inf
    out[part.mass == 0] = 0.0
    return out


def second_distances(part: Partition) -> np.ndarray:
    """(H, W) metres from each cell to the nearest robot other than its own."""
    return common.crop(_second_distances_flat(part), part.grid.shape).copy()


def _second_distances_flat(part: Partition) -> np.ndarray:
    from ._kernels import reduce

    pw = part.padded_width
    labels = part.flat_labels
    dist = part.flat_distance
    n = labels.shape[0]
    cells = np.empty(n, dtype=np.int64)
    keys = np.empty(n)
    count = reduce.boundary_candidates(labels, dist, pw, part.grid.resolution, cells, keys)
    order = np.argsort(keys[:count], kind="stable")
    out = np.full(n, np.inf)
    buckets = np.empty((4, int(part.grid.free_count) + count + 8), dtype=np.int64)
    blen = np.zeros(4, dtype=np.int64)
    reduce.second_distance(labels, dist, pw, part.grid.resolution, cells[:count][order],
                           keys[:count][order], out, buckets, blen)
    return out


def split_cell(part: Partition, j: int):
    """Two positions that split robot j's cell: a two-site Lloyd inside the cell (cropped
    to its bounding box), from the robot and the cell's point with the largest phi d^2.
    None if the cell is a single grid cell."""
    r0, r1, c0, c1 = part.bounding_boxes[j]
    if r1 < 0:
        return None
    grid = part.grid
    mask = part.labels[r0:r1 + 1, c0:c1 + 1] == j
    if mask.sum() < 2:
        return None
    h = grid.shape[0]
    origin = (grid.origin[0] + c0 * grid.resolution, grid.origin[1] + (h - 1 - r1) * grid.resolution)
    sub = GridMap(mask, grid.resolution, origin)
    density = np.where(mask, part.density[r0:r1 + 1, c0:c1 + 1], 0.0)
    dist = part.distance[r0:r1 + 1, c0:c1 + 1]
    score = np.full(mask.shape, -1.0)
    score[mask] = (density[mask] if density.any() else 1.0) * dist[mask] ** 2
    far = np.unravel_index(int(np.argmax(score)), score.shape)
    start = np.array([part.sites[j], sub.cell_to_world([far])[0]])
    if np.array_equal(sub.world_to_cell(start[:1]), sub.world_to_cell(start[1:])):
        return None
    if not density.any():
        density = mask.astype(np.float64)
    team = Coverage(sub, start, density=density, method=part.method, tol=0.0, patience=1)
    run = team.run(50)
    return run.final_positions[0], run.final_positions[1]


def plan_deployment(grid: GridMap, start, *, density=None, method: str = DEFAULT_METHOD, starts: int = 1,
                    budget_steps: int = 4000, objective: str = "total", seed=0, progress=None):
    """What ``gridcov run --deploy`` does before driving: the near-optimal deployment
    from ``start`` and the assignment of the robots to its positions (``progress`` as
    in :func:`deploy`). Returns (Deployment, Assignment)."""
    found = deploy(grid, start, density=density, method=method, starts=starts,
                   budget_steps=budget_steps, seed=seed, progress=progress)
    return found, assign_goals(grid, start, found.positions, objective=objective, method=method)


__all__ = ["deploy", "Deployment", "assign_goals", "Assignment", "shortest_path", "drive", "Drive",
           "plan_deployment",
           "seeded_start", "removal_costs", "split_cell", "geodesic_distance_matrix",
           "SEEDING_MODES", "OBJECTIVES"]
