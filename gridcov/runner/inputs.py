"""A scenario's inputs as a run uses them: the map (after largest_component and
inflate), the density, the start positions, and with [deploy] the planned trips.
Bad inputs fail here, before anything is written."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .. import density as densities
from ..coverage import Coverage, Sensing
from ..deployment import Drive, plan_deployment
from ..errors import GridcovError, InputError
from ..grid import GridMap
from ..maps import load_map
from ..moving import DensityFrames, MovingDensity, MovingGaussians
from ..partition import geodesic_voronoi
from ..provenance import map_files, sha256_file
from ..scenario import Scenario
from ..starts import resolve_start
from ..stepping import stop_tolerance


@dataclass(frozen=True)
class Inputs:
    """What a scenario becomes: the map as used, the density, the start positions."""

    scenario: Scenario
    grid: GridMap
    density: np.ndarray | MovingDensity | None      # None: uniform
    start: np.ndarray
    info: dict
    plan: tuple | None = None       # [deploy]: (goal of each robot (N, 2), the paths there)
    dropped: np.ndarray | None = None   # free cells cut off by largest_component (drawn in their own shade)

    @property
    def tol(self) -> float:
        """The stop tolerance in metres: ``[motion] tol``, else 0.2 of a cell."""
        return stop_tolerance(self.scenario.motion.tol, self.grid.resolution)

    @property
    def sensing(self) -> Sensing | None:
        s = self.scenario.sensing
        if s is None:
            return None
        radii = self.scenario.team_arrays()["sensing_radius"]       # robots that differ: one each
        return Sensing(s.radius if radii is None else tuple(radii), s.falloff, s.scale)

    def field_at(self, t: float) -> np.ndarray | None:
        """The density field at ``t`` seconds (None: uniform)."""
        return self.density.at(self.grid, t) if isinstance(self.density, MovingDensity) else self.density

    @property
    def stages(self) -> int:
        """Stages of a run (objective="detection": spread, then ascend)."""
        return 2 if self.plan is None and self.scenario.motion.objective == "detection" else 1

    def controller(self, positions, *, step: int = 0, weights=None) -> Coverage | Drive:
        """The controller with the scenario's settings, at ``positions``: Lloyd's
        (:class:`Coverage`), or with ``[deploy]`` the drive to the planned deployment
        (:class:`Drive`, whose state is its step index, set by the caller). ``step``: the
        step it stands at (a moving density's time); ``weights``: the cells' weights
        there (a weighted team's, as its record says; the scenario's at the start)."""
        m = self.scenario.motion
        if self.plan is not None:
            goals, paths = self.plan
            return Drive(self.grid, goals, paths, max_speed=m.max_speed, dt=m.dt, density=self.field_at(0.0),
                         method=m.method, positions=positions)
        team = self.scenario.team_arrays()
        r = self.scenario.robots
        kind = "power" if r.cells == "plain" else r.cells
        start_weights = team["weights"] if weights is None else weights
        coverage = Coverage(self.grid, positions, density=self.density, method=m.method, centroid=m.centroid,
                            max_speed=team["max_speed"], dt=m.dt, tol=self.tol, patience=m.patience,
                            sensing=self.sensing, weights=start_weights, kind=kind, capacity=team["capacity"],
                            balance_tol=r.balance_tol, feedforward=m.feedforward, radius=r.radius,
                            objective=m.objective)
        coverage.index = step
        return coverage


def _load_grid(spec) -> tuple[GridMap, np.ndarray | None, dict]:
    overrides = {k: v for k, v in (("resolution", spec.resolution), ("unknown", spec.unknown),
                                   ("negate", spec.negate)) if v is not None}
    loaded = load_map(spec.path, **overrides)
    grid = loaded.inflate(spec.inflate) if spec.inflate > 0 else loaded
    dropped = None
    if spec.largest_component:
        kept = grid.largest_component()
        if kept.free_count < grid.free_count:
            dropped = grid.free & ~kept.free
        dropped_components = grid.components()[1] - kept.components()[1]
        grid = kept
    if grid.free_count == 0:
        raise InputError(f"{spec.path}: no free cell is left to cover"
                         + (f" after inflating obstacles by {spec.inflate:g} m" if spec.inflate else ""))
    info = {"path": str(spec.path),
            "files": {str(f): sha256_file(f) for f in map_files(Path(spec.path))},
            "as_loaded": loaded.summary(), "used": grid.summary()}
    if spec.largest_component:
        info["dropped"] = {"components": dropped_components,
                           "cells": 0 if dropped is None else int(dropped.sum()),
                           "area_m2": 0.0 if dropped is None else float(dropped.sum() * grid.cell_area)}
    return grid, dropped, info


def make_density(scenario: Scenario, grid: GridMap, source: str):
    """The scenario's density on ``grid``: None (uniform), a field, or a MovingDensity;
    and what summary.json says of it."""
    d = scenario.density
    try:
        if d.kind == "uniform":
            return None, {"kind": "uniform"}
        if d.kind in ("moving_gaussian", "frames"):
            return _make_moving(d, grid)
        if d.kind == "gaussian":
            field = densities.gaussian_mixture(grid, d.means, sigma=d.sigma, cov=d.cov, weights=d.weights,
                                               baseline=d.baseline)
            info = {"kind": "gaussian"}
        else:
            field = densities.from_image(grid, d.image, resize=d.resize, invert=d.invert)
            info = {"kind": "image", "image": str(d.image), "sha256": sha256_file(Path(d.image))}
    except GridcovError as exc:
        text = str(exc) if source == "command line" else \
            str(exc).replace("pass resize=True", "set [density] resize = true")
        raise type(exc)(f"{source}: [density] {text}") from None
    info["mass"] = float(field.sum() * grid.cell_area)
    return field, info


def _make_moving(d, grid: GridMap):
    if d.kind == "moving_gaussian":
        moving = MovingGaussians([list(p) for p in d.paths], sigma=d.sigma, cov=d.cov, weights=d.weights,
                                 baseline=d.baseline, speed=d.speed, mode=d.mode)
        info = {"kind": d.kind}
    else:
        frames = [_read_frame(grid, f, d, k) for k, f in enumerate(d.frames)]
        moving = DensityFrames(frames, d.times)
        info = {"kind": d.kind, "frames": {str(f): sha256_file(Path(f)) for f in d.frames}}
    moving.check(grid)
    info["mass_at_start"] = float(moving.at(grid, 0.0).sum() * grid.cell_area)
    return moving, info


def _read_frame(grid: GridMap, path: Path, d, k: int) -> np.ndarray:
    """Frame ``k`` from a .npy array of the map's shape, or an image (as [density] image);
    what is wrong with it is said of ``frames[k]`` and its file."""
    if Path(path).suffix.lower() == ".npy":
        try:
            values = np.load(path, allow_pickle=False)
        except (OSError, ValueError) as exc:
            raise InputError(f"frames[{k}]: {path} is not a readable .npy array ({exc})") from None
    try:
        if Path(path).suffix.lower() == ".npy":
            return densities.from_array(grid, values)
        return densities.from_image(grid, path, resize=d.resize, invert=d.invert)
    except InputError as exc:
        raise type(exc)(f"frames[{k}] {path}: {exc}") from None


def _make_start(scenario: Scenario, grid: GridMap, source: str, density=None) -> np.ndarray:
    r = scenario.robots
    try:
        start = r.start if isinstance(r.start, str) else np.array(r.start)
        return resolve_start(grid, start, r.count, seed=r.seed, density=density, snap=r.snap)
    except GridcovError as exc:
        text = str(exc) if source == "command line" else \
            str(exc).replace("pass snap=True", "set [robots] snap = true")
        if text.startswith("robots: "):
            text = "count: " + text[len("robots: "):]
        raise type(exc)(f"{source}: [robots] {text}") from None


def prepare(scenario: Scenario, *, source: str = "scenario", progress=None) -> Inputs:
    """Load the map, build the density and place the robots, as the scenario says; with
    ``[deploy]``, also plan the deployment and the robots' trips (deterministic;
    ``progress`` hears of its stages, see :func:`gridcov.deploy`)."""
    grid, dropped, map_info = _load_grid(scenario.map)
    field, density_info = make_density(scenario, grid, source)
    at_start = field.at(grid, 0.0) if isinstance(field, MovingDensity) else field
    start = _make_start(scenario, grid, source, at_start)
    info = {"map": map_info, "density": density_info}
    plan = None
    if scenario.deploy is not None:
        d = scenario.deploy
        found, assignment = plan_deployment(grid, start, density=at_start, method=scenario.motion.method,
                                            starts=d.starts, budget_steps=d.budget_steps, objective=d.objective,
                                            seed=scenario.robots.seed, progress=progress)
        plan = (found.positions[assignment.goal_of_robot], assignment.paths)
        info["deploy"] = {"cost": found.cost, "found_from": found.start, "relocations": found.relocations,
                          "lloyd_steps_used": found.steps_used, "seconds": found.seconds,
                          "positions": found.positions.tolist(), "objective": d.objective,
                          "goal_of_robot": assignment.goal_of_robot.tolist(),
                          "travel_total_m": assignment.total, "travel_longest_m": assignment.longest,
                          "start_cost": float(geodesic_cost(grid, start, at_start, scenario.motion.method))}
    return Inputs(scenario, grid, field, start, info, plan, dropped)


def geodesic_cost(grid: GridMap, positions, density, method: str) -> float:
    """H of a team at ``positions`` (a fresh partition)."""
    return geodesic_voronoi(grid, positions, density=density, method=method).cost


__all__ = ["Inputs", "prepare", "geodesic_cost", "make_density"]
