"""Balancing work across robots that differ: weights adapted so that each robot's share
of the density's mass follows its capacity.

Robot i's target mass is T_i = c_i / sum_j c_j times the mass of its free component,
the sum over the robots in that component (c: the capacities given, or the robots' top
speeds); its mass M_i is that of its weighted cell. Weights that give every cell its
target mass are those of a *capacity-constrained* power diagram, the dual potentials of
a semi-discrete optimal transport (de Goes et al., "Blue noise through optimal
transport", SIGGRAPH Asia 2012; Kitagawa, Merigot and Thibert, JEMS 2019), and Lloyd
moves that alternate with them are the capacity-constrained Lloyd iteration
(Balzer, Schloemer and Deussen, SIGGRAPH 2009). The rule, after every move:

1. At the new positions with the current weights, if every mass is within ``tol``
   (relative: |M_i / T_i - 1| <= tol, 1 % by default) of its target, keep the weights.
2. Else take a Newton step on the weights, L dw = T - M, with L = dM/dw the Laplacian
   of the boundary fluxes (:func:`gridcov.boundary.mass_sensitivity`): per m^2 of power
   weight, or per unit of log weight for multiplicative cells. A robot with no
   boundary (a massless cell) takes the area step (T_i - M_i) / rho instead.
3. Multiplicative steps are first scaled so that no weight changes by more than a
   factor e^2 (where mass must pass a door the linear model asks for far more). Then
   damp the step as Kitagawa, Merigot and Thibert do: halve the step until no cell's mass
   falls below half the smallest of the targets and the masses then, and the error
   sum |M - T| falls to at most (1 - a / 4) times what it was (a the step's fraction;
   they ask for 1 - a / 2 with the exact Hessian, L here is an estimate good to a
   factor of about 2); at most ``MAX_HALVINGS`` halvings, after which the weights stay.
4. Repeat from 1 up to ``iterations`` times per step.

For power cells the masses are the gradient of a concave function of the weights
(sum_i w_i T_i + integral of min_i (d_i^2 - w_i) phi), so the damped Newton iteration
converges at fixed positions; on a grid the masses move in whole cells, which is what
limits how close a share can come (a cell of the map in a share of n cells). The run is
not called settled before the team is balanced (every share within ``tol``).

Each trial costs one weighted partition; a balanced team costs none more than its own
partition (step 1 reuses it as the next step's).
"""

from __future__ import annotations

import numpy as np

from ._validate import positive_int, positive_number, readonly
from .errors import InputError, describe
from .weighted import KINDS, real_numbers

#: Share tolerance of a balanced team (relative to each target), Newton iterations per
#: step, and how many times a step may be halved before the weights are left as they are.
DEFAULT_TOL = 0.01
DEFAULT_ITERATIONS = 3
MAX_HALVINGS = 5
#: The trust region of a multiplicative Newton step, in log weight (see Balancer._trust).
TRUST = 2.0


def check_capacity(capacity, n: int, speeds) -> np.ndarray:
    """(N,) capacities > 0 from an array or ``"speed"`` (the robots' top speeds)."""
    if isinstance(capacity, str):
        if capacity != "speed":
            raise InputError(f"capacity: expected {n} numbers > 0 or \"speed\", got {describe(capacity)}")
        if speeds is None:
            raise InputError("capacity: \"speed\" needs the robots' top speeds (max_speed), "
                             "but they move without a limit")
        c = np.broadcast_to(np.asarray(speeds, np.float64), (n,)).copy()
        if not np.isfinite(c).all():
            raise InputError("capacity: \"speed\" needs every robot's top speed, but some move without a limit")
        return c
    c = real_numbers(capacity)
    if c is None or c.shape != (n,):
        raise InputError(f"capacity: expected {n} numbers > 0 (one per robot), got {describe(capacity)}")
    bad = np.flatnonzero(~(np.isfinite(c) & (c > 0)))
    if len(bad):
        raise InputError(f"capacity: expected numbers > 0, got {c[bad[0]]} at index {bad[0]}")
    return c


def check_speeds(max_speed, n: int):
    """None, one top speed > 0 for all, or (N,) speeds > 0 (read-only; inf: that robot
    jumps to its goal), as given."""
    if max_speed is None:
        return None
    if isinstance(max_speed, (str, bytes)) or not hasattr(max_speed, "__len__"):
        return positive_number(max_speed, "max_speed")
    v = real_numbers(max_speed)
    if v is None or v.shape != (n,) or not (v > 0).all():
        raise InputError(f"max_speed: expected a number > 0, None, or {n} numbers > 0 (one per robot), "
                         f"got {describe(max_speed)}")
    return readonly(v)


def balanced_from(shares, targets, tol: float) -> int | None:
    """The first state from which every share of ``shares`` (T + 1, N) stays within
    ``tol`` of ``targets`` (relative), or None if the last one is not balanced."""
    if shares is None or targets is None:
        return None
    within = (np.abs(shares / targets - 1.0) <= tol).all(axis=1)
    if not within[-1]:
        return None
    outside = np.flatnonzero(~within)
    return int(outside[-1] + 1) if len(outside) else 0


class Balancer:
    """The weights of a team whose mass shares follow capacities (see the module)."""

    def __init__(self, capacity: np.ndarray, kind: str, weights: np.ndarray | None = None, *,
                 tol: float = DEFAULT_TOL, iterations: int = DEFAULT_ITERATIONS):
        if kind not in KINDS:
            raise InputError(f"kind: expected one of {', '.join(KINDS)}, got {describe(kind)}")
        self.kind = kind
        self.capacity = np.array(capacity, np.float64)
        self.tol = positive_number(tol, "balance_tol")
        self.iterations = positive_int(iterations, "balance_iterations")
        n = len(capacity)
        self.weights = (np.zeros(n) if kind == "power" else np.ones(n)) if weights is None \
            else np.array(weights, np.float64)
        self.partitions = 0     # trial partitions computed, in all

    @property
    def targets(self) -> np.ndarray:
        """(N,) target shares of the whole team's mass, all robots in one component."""
        return self.capacity / self.capacity.sum()

    def target_mass(self, part) -> np.ndarray:
        """(N,) target masses: each component's mass shared by capacity among its robots."""
        comp, _ = part.grid.components()
        robot_comp = comp[part.site_cells[:, 0], part.site_cells[:, 1]]
        out = np.empty(part.n_sites)
        for c in np.unique(robot_comp):
            mine = robot_comp == c
            out[mine] = part.mass[mine].sum() * self.capacity[mine] / self.capacity[mine].sum()
        return out

    def errors(self, part) -> np.ndarray:
        """(N,) |M_i / T_i - 1|."""
        target = self.target_mass(part)
        return np.abs(part.mass / np.where(target > 0, target, 1.0) - 1.0)

    def balanced(self, part) -> bool:
        """Is every mass within ``tol`` of its target (relative)?"""
        return bool((self.errors(part) <= self.tol).all())

    def _newton_step(self, part, target: np.ndarray) -> np.ndarray:
        from .boundary import mass_sensitivity

        mass = part.mass
        missing = target - mass
        laplacian = mass_sensitivity(part, self.weights, self.kind)
        step = np.linalg.lstsq(laplacian, missing, rcond=1e-10)[0]
        lonely = np.diag(laplacian) <= 0
        if lonely.any():
            mean_density = mass.sum() / max(part.area.sum(), 1e-300)
            if self.kind == "power":
                step[lonely] = missing[lonely] / mean_density
            else:
                ratio = np.where(mass > 0, target / np.where(mass > 0, mass, 1.0), 2.0)
                step[lonely] = 0.5 * np.log(ratio[lonely])
        return step

    def _trust(self, part) -> float:
        """The largest weight change tried: ``TRUST`` units of log weight (multiplicative;
        power steps are not limited, the halvings find their length)."""
        return TRUST if self.kind == "multiplicative" else np.inf

    def _apply(self, step: np.ndarray) -> np.ndarray:
        if self.kind == "power":
            w = self.weights + step
            return w - w.mean()
        w = self.weights * np.exp(step)
        return w / np.exp(np.log(w).mean())

    def solve(self, part, partition_at):
        """Adapt the weights at ``part``'s positions (``part`` made with the current
        weights); ``partition_at(weights)`` makes the partition there with other weights.
        Returns the partition of the final weights (``self.weights``)."""
        for _ in range(self.iterations):
            target = self.target_mass(part)
            if (np.abs(part.mass / np.where(target > 0, target, 1.0) - 1.0) <= self.tol / 2).all():
                break
            step = self._newton_step(part, target)
            largest = np.abs(step).max()
            if largest > self._trust(part):     # a linear model holds so far only
                step = step * (self._trust(part) / largest)
            error = np.abs(part.mass - target).sum()
            floor = 0.5 * min(target.min(), part.mass.min())
            fraction = 1.0
            accepted = None
            for _ in range(MAX_HALVINGS + 1):
                weights = self._apply(fraction * step)
                trial = partition_at(weights)
                self.partitions += 1
                if trial.mass.min() >= floor and \
                        np.abs(trial.mass - self.target_mass(trial)).sum() <= (1 - fraction / 4) * error:
                    accepted = (weights, trial)
                    break
                fraction /= 2
            if accepted is None:
                break
            self.weights, part = accepted
        return part


__all__ = ["Balancer", "balanced_from", "check_capacity", "check_speeds", "DEFAULT_TOL", "DEFAULT_ITERATIONS", "MAX_HALVINGS"]
