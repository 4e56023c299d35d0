"""Running a distributed team: the robots, the medium between them, and an observer.

The runner is the world, not a coordinator: it delivers what the medium says is due,
lets every live robot run a phase, hands what they sent to the medium, and moves them
where they moved themselves. The observer's numbers (the locational cost H with the true
density, how the robots' claims compare with the true partition) are computed from the
robots' positions and claims after the fact and are never shown to a robot.
"""

from __future__ import annotations

import math
import numbers
import time
import warnings

import numpy as np

from .._kernels.common import padded_state
from .._validate import choice, fraction, positive_int, positive_number, radii, radius_setting, readonly
from ..choices import CENTROID_LAWS, DEFAULT_METHOD, method_for
from ..starts import resolve_start
from ..stepping import RunRecord, Step, StopRule, iter_steps, stop_tolerance
from ..density import as_density
from ..errors import GridcovWarning, InputError, describe
from ..grid import GridMap
from ..detection import cell_radius, check_objective, required_range
from ..partition import Partition, geodesic_voronoi
from ..ranges import exact_range
from ..sensing import Sensing
from . import messages as msg
from .agent import AgentSettings
from .medium import LINKS, Medium, PhasePlan, alone_note

# fast marching has no window certificate (its values depend on the whole front's order)
DISTRIBUTED_METHODS = ("dijkstra", "anyangle")
from .processes import PHASE_TIMEOUT_S, ProcessTeam, RobotLost
from .result import DistributedRun, verify_provenance
from .team import InProcessTeam, build_agent

KNOWLEDGE = ("known", "sensed")
ROBOT_LOSS = ("raise", "fault")


def run(grid: GridMap, start, *, density=None, iterations: int = 200, centroid: str = "projected",
        max_speed: float | None = None, dt: float = 1.0, tol: float | None = None, patience: int = 3,
        comm_range: float = math.inf, link: str = "euclidean", delay=0, loss: float = 0.0,
        knowledge: str = "known", sensing_radius: float | None = None, prior: float | None = None,
        faults: dict | None = None, timeout: int | None = None, robots: int | None = None, seed=0,
        processes: bool = False, record: bool = False, min_margin: int = 8, radius=None,
        hops: int | None = 1, objective: str = "locational", sensing=None,
        method: str | None = None, robot_timeout: float = PHASE_TIMEOUT_S, robot_loss: str = "raise") -> DistributedRun:
    """Run the distributed coverage controller: each robot its own agent, talking over a
    simulated radio.

    Parameters (as :func:`gridcov.lloyd` where they share a name)
    ----------
    comm_range : float
        Metres within which a robot hears another (inf: everyone).
    link : {"euclidean", "line_of_sight"}
        ``"line_of_sight"`` also needs a straight line through free cells.
    delay : int or (int, int)
        Steps a message takes, or an inclusive range drawn per copy.
    loss : float
        Probability that a copy is lost (0 <= loss < 1).
    knowledge : {"known", "sensed"}
        ``"known"``: every robot knows the density. ``"sensed"``: a robot knows it only
        within ``sensing_radius`` metres (one number, or one per robot) of where it has
        been and where a previous owner handed it over; elsewhere it assumes ``prior``
        per m^2 (default: the mean of what it knows).
    faults : {robot: step}, optional
        Robots that fail (go silent and stop) at the start of a step.
    timeout : int, optional
        A robot forgets a neighbour whose newest news is more than ``timeout`` steps old
        (0 keeps only what was heard this step). Default: 0 on a perfect radio (no delay,
        no loss), where a robot not heard this step is out of range and its last position
        could only make a cell wrong; else the longest delay + 3.
    processes : bool
        Run every robot in its own operating-system process (multiprocessing, spawn),
        exchanging the same bytes through queues; results equal the in-process run.
        Robot processes exit when this process dies.
    robot_timeout : float
        With ``processes``: seconds a phase may take before a robot that has not
        answered (stopped, hung) is declared lost (the first step, which compiles each
        robot's kernels, may take the start's bound, 300 s); a robot whose process dies is
        lost at once. A lost robot's process is killed.
    robot_loss : {"raise", "fault"}
        With ``processes``: ``"raise"`` stops the run at a lost robot with
        :class:`~gridcov.distributed.processes.RobotLost` naming it (its ``run`` holds
        the finished steps); ``"fault"`` goes on without it, as with a fault at that step
        (its last position kept; ``DistributedRun.lost`` says what happened).
    record : bool
        Keep every robot's cell, every delivery and every robot's provenance record (for
        :func:`verify_provenance` and tests; memory grows with the run).
    min_margin : int
        Cells of window, at least, around a robot's previous cell.
    method : {"dijkstra", "anyangle"}, optional
        The robots' cells: Dijkstra's, or the exact any-angle ones (certified on each
        window, see :mod:`gridcov.distributed.anyangle_window`); the observer's cost uses
        the same. Robots walk down their window's distances either way. None: "anyangle",
        or "dijkstra" with ``radius`` or the detection objective (Dijkstra's only).
    hops : int or None
        Relaying: positions travel up to ``hops`` radio hops within the position phase
        (1: only what a robot hears itself), stamped with the step they were true at;
        None: as far as the network reaches. With None and a connected communication
        graph every robot knows every position, and the run is ``gridcov.lloyd``'s to
        the bit; where the graph splits, each part works as a team of its own.
    objective, sensing : str, gridcov.Sensing
        As :func:`gridcov.lloyd`'s (with a sensing model the run reports ``detection``
        and ``covered_fraction`` per step): ``objective="detection"`` spreads the team with
        Lloyd's law, and once the team has settled the operator starts the ascent of
        the detection value (see :mod:`gridcov.detection`); each robot then needs the
        robots within ``gridcov.detection.required_range`` (a warning says when the
        radio range is shorter), and the run is the centralized one's to the bit.
    radius : float or (N,) array_like, optional
        Range-limited cells, as :func:`gridcov.lloyd`'s ``radius``: a robot computes its
        cell V_i ∩ B(p_i, r) on a window of 2r around it. With ``comm_range`` >= 2r
        (Euclidean links) every robot hears every robot that competes for its ball, so
        cells and trajectories equal ``gridcov.lloyd(radius=r)`` to the bit (grid
        distances run from cell centres: 2r plus a cell diagonal, ``exact_range``); with
        less, or with line-of-sight links (a robot behind a wall can compete for a cell
        within 2r along free paths), a warning says that exactness is lost, and
        ``overlap_fraction`` measures it.

    Returns
    -------
    DistributedRun
    """
    if not isinstance(grid, GridMap):
        raise InputError(f"grid: expected a GridMap, got {describe(grid)}")
    phi = as_density(grid, density)
    pos = resolve_start(grid, start, robots, seed=seed, density=phi)
    n = len(pos)
    iterations = positive_int(iterations, "iterations", allow_zero=True)
    centroid = choice(centroid, "centroid", CENTROID_LAWS)
    max_speed = None if max_speed is None else positive_number(max_speed, "max_speed")
    dt = positive_number(dt, "dt")
    tol = stop_tolerance(tol, grid.resolution)
    patience = positive_int(patience, "patience")
    if not (isinstance(comm_range, numbers.Real) and comm_range == math.inf):
        comm_range = positive_number(comm_range, "comm_range")
    link = choice(link, "link", LINKS)
    delay_range = _delay(delay)
    loss = fraction(loss, "loss")
    if loss >= 1:
        raise InputError(f"loss: expected a probability below 1, got {loss}")
    knowledge = choice(knowledge, "knowledge", KNOWLEDGE)
    sensed_radius = [sensing_radius] * n
    if knowledge == "sensed":
        if sensing_radius is None:
            raise InputError("sensing_radius: the sensed mode needs a sensing radius in metres")
        sensed_radius = radii(sensing_radius, "sensing_radius", n)      # one per robot
        if sensed_radius is None:
            raise InputError("sensing_radius: the sensed mode needs a finite sensing radius in metres, got inf")
        sensing_radius = radius_setting(sensed_radius)
    if prior is not None:
        prior = positive_number(prior, "prior", allow_zero=True)
    faults = _faults(faults, n)
    if timeout is None:   # on a perfect radio a robot not heard this step is out of range: forget it
        timeout = 0 if delay_range == (0, 0) and loss == 0 else delay_range[1] + 3
    else:
        timeout = positive_int(timeout, "timeout", allow_zero=True)
    if timeout < delay_range[1]:
        raise InputError(f"timeout: expected at least the longest delay ({delay_range[1]} steps), got {timeout}")
    min_margin = positive_int(min_margin, "min_margin")
    robot_timeout = positive_number(robot_timeout, "robot_timeout")
    robot_loss = choice(robot_loss, "robot_loss", ROBOT_LOSS)
    if hops is not None and not (isinstance(hops, numbers.Integral) and not isinstance(hops, bool) and hops >= 1):
        raise InputError(f"hops: expected an integer >= 1, or None (as far as the network reaches), "
                         f"got {describe(hops)}")
    hops = None if hops is None else int(hops)
    site_radius = radii(radius, "radius", n)
    if sensing is not None and not isinstance(sensing, Sensing):
        raise InputError(f"sensing: expected a gridcov.Sensing, got {describe(sensing)}")
    method = choice(method_for(method, objective, site_radius), "method", DISTRIBUTED_METHODS)
    if method == "anyangle" and site_radius is not None:
        raise InputError(f'method: range-limited distributed cells (radius=) are Dijkstra\'s; pass '
                         f'method="dijkstra" or leave method out, got {describe(method)}')
    objective = check_objective(objective, sensing, method, radius)
    medium = Medium(grid, n, comm_range=comm_range, link=link, delay=delay_range, loss=loss, seed=seed,
                    keep_log=record)
    lonely = alone_note(medium, pos, comm_range, link, site_radius is not None)
    if objective == "detection":
        need = required_range(grid, sensing, None if max_speed is None else max_speed * dt)
        if comm_range < need and hops is not None:
            warnings.warn(f"comm_range: {comm_range:g} m is less than {need:.4g} m, the range at which every robot "
                          f"hears all robots its detection ascent depends on: the ascent is no longer exact and "
                          f"the detection value can fall", GridcovWarning, stacklevel=2)
    if site_radius is not None and comm_range < exact_range(grid, site_radius) and hops is not None:
        warnings.warn(f"comm_range: {comm_range:g} m is less than {exact_range(grid, site_radius):.4g} m (twice the "
                      f"cell radius, plus a cell diagonal: grid distances run from cell centres), the range at "
                      f"which every robot hears all that compete for its cell: cells are no longer exact and "
                      f"can overlap (see overlap_fraction){lonely and '; ' + lonely}", GridcovWarning, stacklevel=2)
    elif site_radius is not None and link == "line_of_sight" and hops is not None:
        warnings.warn("link: a robot out of sight behind a wall can still compete for a cell within 2r along "
                      "free paths, and line-of-sight links do not hear it: cells are not guaranteed exact "
                      f"(see overlap_fraction){lonely and '; ' + lonely}", GridcovWarning, stacklevel=2)

    settings = AgentSettings(centroid=centroid, max_speed=max_speed, dt=dt, timeout=timeout, min_margin=min_margin,
                             hops=hops, relay_rounds=n if hops is None else hops, objective=objective,
                             sensing=sensing, method=method)
    state = padded_state(grid.free)
    specs = [{"robot_id": i, "position": pos[i], "grid": grid, "knowledge": knowledge, "phi": phi,
              "prior": prior, "sensing_radius": sensed_radius[i], "settings": settings, "record": record,
              "state": None if processes else state,
              "radius": None if site_radius is None else float(site_radius[i])} for i in range(n)]
    if lonely and site_radius is None:
        warnings.warn(lonely, GridcovWarning, stacklevel=2)
    team = ProcessTeam(specs, phase_timeout=robot_timeout) if processes else InProcessTeam(specs)
    t_start = time.perf_counter()
    try:
        out = _simulate(grid, team, medium, pos, phi, iterations, tol, patience, faults, timeout, knowledge,
                        record, site_radius, PhasePlan(settings.relay_rounds), hops is None, sensing,
                        objective == "detection", method, robot_loss)
        provenance = team.finish() if record and "error" not in out else None
    finally:
        team.close()
    out["timings"]["total_s"] = time.perf_counter() - t_start
    error = out.pop("error", None)
    result = DistributedRun(
        grid=grid, dt=dt, provenance=provenance, deliveries=medium.log if record else None,
        messages={k: readonly(v) for k, v in medium.counters.arrays().items()},
        settings={"centroid": centroid, "max_speed": max_speed, "dt": dt, "tol": tol, "patience": patience,
                  "comm_range": comm_range, "link": link, "delay": delay_range, "loss": loss,
                  "knowledge": knowledge, "sensing_radius": sensing_radius, "prior": prior,
                  "faults": dict(faults), "timeout": timeout, "robots": n, "seed": seed,
                  "processes": processes, "min_margin": min_margin, "radius": radius_setting(site_radius),
                  "hops": hops, "objective": objective, "method": method, "robot_timeout": robot_timeout,
                  "robot_loss": robot_loss,
                  "sensing": None if sensing is None else {"radius": sensing.radius, "falloff": sensing.falloff,
                                                           "scale": sensing.scale}},
        **out)
    if error is not None:
        error.run = result          # the finished steps
        raise error
    return result


class ObservedTeam:
    """The world of a distributed run, stepped by :func:`gridcov.stepping.iter_steps`:
    each step applies the faults due, partitions the live robots' true positions for the
    observer (never shown to a robot), runs the four phases through the medium and moves
    the robots where they moved themselves."""

    def __init__(self, grid, team, medium, positions, phi, faults, record_cells: bool, radius=None,
                 plan: PhasePlan = PhasePlan(), flood: bool = False, sensing=None, ascend: bool = False,
                 method: str = DEFAULT_METHOD, robot_loss: str = "raise", rule: StopRule | None = None,
                 timeout: int = 0):
        self.grid = grid
        self.method = method
        self.team = team
        self.medium = medium
        self.positions = positions.copy()
        self.phi = phi
        self.faults = faults
        self.record_cells = record_cells
        self.alive = np.ones(len(positions), dtype=bool)
        self.radius = radius
        self.plan = plan
        self.flood = flood          # relay rounds until no robot has news to pass on
        self.sensing = sensing
        self.stage = "spread" if ascend else None     # objective="detection": spread, then ascend
        self._announce = False
        self.robot_loss = robot_loss
        self.rule = rule
        self.timeout = timeout
        self.lost: dict = {}        # processes: robot -> (step, what happened to its process)
        self.index = 0
        self.observer_s = 0.0

    def _observe(self):
        t0 = time.perf_counter()
        live = np.flatnonzero(self.alive)
        radius = None if self.radius is None else self.radius[live]
        if self.stage == "ascend":
            radius = cell_radius(self.sensing, self.grid.resolution)
        part = geodesic_voronoi(self.grid, self.positions[live], density=self.phi, radius=radius,
                                method=self.method)
        self.observer_s += time.perf_counter() - t0
        return part

    def enter_stage(self, k: int) -> None:
        """The team settled while spreading (stage 1 of the record): the operator starts
        the ascent, told to every robot at the start of this step."""
        if k >= 1 and self.stage == "spread":
            self.stage, self._announce = "ascend", True

    def cost_of(self, partition: Partition) -> float:
        return -self.sensing.detection(partition) if self.stage is not None else partition.cost

    @property
    def partition(self) -> Partition:
        """The true partition of the live robots at their current positions."""
        return self._observe()

    def _phase(self, k: int, t: int, inboxes: dict) -> dict:
        """The team's replies to a phase; a robot whose process is lost is, with
        ``robot_loss="fault"``, dead from the next step on (its neighbours learn it as
        from a fault: by their timeout, so the team may not settle before)."""
        try:
            return self.team.phase(k, t, inboxes)
        except RobotLost as lost:
            if self.robot_loss != "fault":
                lost.args = (f"{lost}; the {t} finished steps are in the error's .run (robot_loss=\"fault\" "
                             f"goes on without it)",)
                raise
            for i in lost.robots:
                self.lost[i] = (t, lost.reasons[i])
                self.alive[i] = False
            if self.rule is not None:
                self.rule.hold = max(self.rule.hold, t + 1 + self.timeout + 1)
            warnings.warn(f"{lost}; the team goes on without it", GridcovWarning, stacklevel=2)
            return lost.replies

    def step(self) -> Step:
        t, n, grid, medium = self.index, len(self.positions), self.grid, self.medium
        for robot, step in self.faults.items():
            if step == t:
                self.alive[robot] = False
        alive = self.alive.copy()
        alive_start = alive.copy()
        live = np.flatnonzero(alive)
        before = self.positions.copy()
        part = self._observe()
        medium.begin_step(t)
        row = {name: np.zeros(n) for name in ("moved", "window", "attempts", "compute", "agent", "known")}
        goals = np.full((n, 2), np.nan)
        cells = [None] * n
        plan = self.plan
        sent = 0
        for k in range(plan.count):
            if self.flood and plan.is_relay(k) and sent == 0:
                continue             # nobody had news to pass on: the position phase is over
            due = medium.due(t, k, alive)
            if k == 0 and self._announce:
                self._announce = False
                for i in live:
                    due.setdefault(int(i), []).append((-1, msg.stage_message(t, 1)))
            replies = self._phase(k, t, {int(i): due.get(int(i), []) for i in live})
            live = np.array([i for i in live if int(i) in replies], dtype=np.int64)
            alive[np.setdiff1d(np.flatnonzero(alive), live)] = False
            sent = 0
            for i in live:
                out, info = replies[int(i)]
                for recipient, payload in out:
                    medium.send(t, k, int(i), recipient, payload, self.positions, alive)
                sent += len(out)
                row["agent"][i] += info["agent_s"]
                if k == plan.cell:
                    row["window"][i] = info["window_cells"]
                    row["attempts"][i] = info["attempts"]
                    row["compute"][i] += info["compute_s"]
                    cells[i] = (info["region"], info.get("distance"))
                elif k == plan.move:
                    row["compute"][i] += info["compute_s"]
                    row["moved"][i] = info["moved"]
                    goals[i] = info["goal"]
                    self.positions[i] = info["position"]
                    row["known"][i] = info.get("known_cells", 0)
        t0 = time.perf_counter()
        overlap, gap, mismatch = _claims(grid, part, live, cells)
        self.observer_s += time.perf_counter() - t0
        extras = {"alive": alive_start, "window": row["window"], "attempts": row["attempts"], "compute": row["compute"],
                  "agent": row["agent"], "known": row["known"] / max(1, grid.free_count), "overlap": overlap,
                  "gap": gap, "mismatch": mismatch}
        if self.record_cells:
            extras["cells"] = tuple(cells)
        self.index += 1
        return Step(index=t, positions=before, goals=goals, new_positions=self.positions.copy(), moved=row["moved"],
                    paths=(), partition=part, cost=self.cost_of(part), extras=extras)


def _simulate(grid, team, medium, pos, phi, iterations, tol, patience, faults, timeout, knowledge, record,
              radius=None, plan=PhasePlan(), flood=False, sensing=None, ascend=False, method=DEFAULT_METHOD,
              robot_loss="raise"):
    n = len(pos)
    # a fault shows only when the neighbours' timeout runs out: no convergence before
    settle_from = max(faults.values()) + timeout + 1 if faults else 0
    rule = StopRule(tol, patience, pos, hold=settle_from, stages=2 if ascend else 1)
    world = ObservedTeam(grid, team, medium, pos, phi, faults, record, radius, plan, flood, sensing, ascend,
                         method, robot_loss, rule, timeout)
    steps = RunRecord(pos, tol=tol, patience=patience, keep=("goals",) if sensing is None else ("goals", "sensing"),
                      rule=rule)
    error = None
    try:
        for _ in iter_steps(world, steps, iterations, sensing=sensing):
            pass
    except RobotLost as lost:            # the finished steps are kept, in the error's run
        steps.consistent()
        world.positions = steps.position_at(-1).copy()
        steps.finish(world.partition)
        error = lost

    def stack(name, dtype=np.float64):
        return readonly(np.array(steps.extra(name), dtype=dtype).reshape(-1, n))

    compute = stack("compute")
    live_steps = np.array(steps.extra("alive"), dtype=bool).reshape(-1, n)
    return dict(
        **steps.run_fields(), alive=readonly(np.array(steps.extra("alive") + [world.alive.copy()])),
        window_cells=stack("window", np.int64), attempts=stack("attempts", np.int64), compute_s=compute,
        agent_s=stack("agent"), overlap_fraction=readonly(np.array(steps.extra("overlap"))),
        gap_fraction=readonly(np.array(steps.extra("gap"))), mismatch_fraction=readonly(np.array(steps.extra("mismatch"))),
        known_fraction=stack("known") if knowledge == "sensed" else None,
        detection=None if sensing is None else readonly(steps.detection),
        covered_fraction=None if sensing is None else readonly(steps.covered_fraction),
        cells=tuple(steps.extra("cells")) if record else None,
        timings={"observer_s": world.observer_s,
                 "robot_step_median_s": float(np.median(compute[live_steps])) if live_steps.any() else 0.0},
        lost=dict(world.lost), **({"error": error} if error is not None else {}))


def _claims(grid, part, live, step_cells):
    """How the robots' claims compare with the true partition of the live robots."""
    h, w = grid.shape
    count = np.zeros((h, w), dtype=np.int32)
    claimant = np.full((h, w), -1, dtype=np.int64)
    for k, i in enumerate(live):
        region = step_cells[i][0] if step_cells[i] is not None else None
        if region is None:
            continue
        rows = slice(region.row, region.row + region.mask.shape[0])
        cols = slice(region.col, region.col + region.mask.shape[1])
        count[rows, cols] += region.mask
        claimant[rows, cols][region.mask] = k
    reach = part.labels >= 0
    total = max(1, int(reach.sum()))
    exact = (count == 1) & (claimant == part.labels)
    return (float(((count >= 2) & reach).sum() / total), float(((count == 0) & reach).sum() / total),
            float((reach & ~exact).sum() / total))


def _delay(delay):
    if isinstance(delay, (tuple, list)) and len(delay) == 2:
        lo = positive_int(delay[0], "delay[0]", allow_zero=True)
        hi = positive_int(delay[1], "delay[1]", allow_zero=True)
        if hi < lo:
            raise InputError(f"delay: expected (low, high) with low <= high, got {tuple(delay)}")
        return (lo, hi)
    d = positive_int(delay, "delay", allow_zero=True)
    return (d, d)


def _faults(faults, n):
    if faults is None:
        return {}
    if not isinstance(faults, dict):
        raise InputError(f"faults: expected a dict {{robot: step}}, got {describe(faults)}")
    out = {}
    for robot, step in faults.items():
        robot = positive_int(robot, "faults robot", allow_zero=True)
        if robot >= n:
            raise InputError(f"faults: robot {robot} does not exist (the team has {n} robots, 0..{n - 1})")
        out[robot] = positive_int(step, f"faults[{robot}]", allow_zero=True)
    if len(out) >= n:
        raise InputError(f"faults: at least one of the {n} robots must survive, got faults for {len(out)}")
    return out


__all__ = ["run", "DistributedRun", "verify_provenance", "InProcessTeam", "build_agent", "KNOWLEDGE"]
