"""Robots that differ: per-robot top speeds, weighted cells in the controller, and
weights balanced so that mass shares follow capacities."""

from __future__ import annotations

import numpy as np
import pytest

import gridcov
from gridcov import Coverage, InputError, lloyd

from conftest import MAPS, same_run
from naive import polyline_is_free


@pytest.fixture(scope="module")
def office():
    return gridcov.synthetic.office(resolution=0.1)


def test_each_robot_keeps_to_its_own_top_speed(office):
    start = gridcov.start_positions(office, 6, "corner")
    speeds = np.array([0.3, 0.6, 1.0, 1.5, 0.3, 2.0])
    run = lloyd(office, start, max_speed=speeds, dt=0.5, iterations=15, method="dijkstra")   # its figures
    assert (run.moved <= speeds * 0.5 + 1e-9).all()
    # the fast ones use their full budgets: each limit is its own, not the slowest's
    assert np.isclose(run.moved.max(axis=0)[[2, 3, 5]], speeds[[2, 3, 5]] * 0.5).all()


def test_one_speed_given_for_each_robot_alike_is_the_scalar_run(office):
    start = gridcov.start_positions(office, 5, seed=1)
    same_run(lloyd(office, start, max_speed=0.8, iterations=20),
             lloyd(office, start, max_speed=[0.8] * 5, iterations=20))


@pytest.mark.parametrize("kind", ["power", "multiplicative"])
def test_equal_weights_are_the_plain_run_bit_for_bit(office, kind):
    start = gridcov.start_positions(office, 6, seed=2)
    plain = lloyd(office, start, max_speed=1.0, iterations=25)
    same_run(plain, lloyd(office, start, max_speed=1.0, iterations=25, weights=[2.0] * 6, kind=kind))


@pytest.mark.parametrize("kind, weights", [("power", [0.0, 6.0, 0.0, -4.0, 10.0, 0.0]),
                                           ("multiplicative", [1.0, 1.6, 0.7, 1.0, 1.3, 0.8])])
def test_a_weighted_team_walks_free_paths_toward_goals_in_its_own_cells(office, kind, weights):
    start = gridcov.start_positions(office, 6, seed=3)
    team = Coverage(office, start, max_speed=0.7, weights=weights, kind=kind)
    for step in team.iter_steps(12):
        part = step.partition
        assert part.kind == kind and np.array_equal(part.weights, weights)
        own = part.labels[tuple(office.world_to_cell(step.goals).T)]
        has = part.mass > 0
        assert (own[has] == np.flatnonzero(has)).all()
        for i, path in enumerate(step.paths):
            assert polyline_is_free(office, path)
            assert np.hypot(*np.diff(path, axis=0).T).sum() <= 0.7 + 1e-9
    weighted_cells = team.partition.area
    plain_cells = gridcov.geodesic_voronoi(office, team.positions).area
    assert not np.allclose(weighted_cells, plain_cells)


def test_a_robot_reaches_a_goal_whose_path_crosses_another_cell():
    """Corridor: site 0 strong (power 400), site 1 at column 20 loses its own spot, and
    its cell lies beyond; it walks there through robot 0's cell."""
    grid = gridcov.GridMap(np.ones((3, 60), bool), 1.0)
    start = grid.cell_to_world([[1, 2], [1, 20]])
    team = Coverage(grid, start, max_speed=3.0, weights=[400.0, 0.0])
    step = team.step()
    assert step.partition.labels[1, 20] == 0
    goal = step.goals[1]
    assert step.partition.labels[tuple(grid.world_to_cell(goal[None])[0])] == 1
    assert step.moved[1] == pytest.approx(3.0)
    assert step.new_positions[1, 0] > start[1, 0]     # toward its cell, to the east


@pytest.mark.parametrize("kind", ["power", "multiplicative"])
def test_the_rule_balances_robots_that_stand_still(office, kind):
    from gridcov.balance import Balancer

    positions = lloyd(office, gridcov.start_positions(office, 8, seed=3), iterations=40).final_positions
    balancer = Balancer(np.array([1.0, 2.0, 1.5, 1.0, 3.0, 1.0, 1.0, 2.0]), kind, iterations=40)

    def partition_at(weights):
        return gridcov.geodesic_voronoi(office, positions, weights=weights, kind=kind)

    first = partition_at(balancer.weights)
    assert not balancer.balanced(first)
    part = balancer.solve(first, partition_at)
    assert balancer.balanced(part) and (balancer.errors(part) <= 0.005).all()
    assert np.array_equal(part.weights, balancer.weights)
    assert balancer.partitions < 25


@pytest.mark.parametrize("method", ["dijkstra", "anyangle"])
def test_balancing_brings_every_share_within_one_percent(office, method):
    start = gridcov.start_positions(office, 9, seed=3)
    speeds = np.array([1.0, 2.0, 1.5] * 3)
    # on any-angle cells this run once rose from H 4084 to 9941 and never settled: robot 5
    # stopped a hair inside a wall's edge and its flood reached no cell
    run = lloyd(office, start, max_speed=speeds, capacity="speed", iterations=150, method=method)
    assert run.converged and run.balanced_step is not None
    assert run.balanced_step <= run.converged_step + 3   # settled means balanced too
    np.testing.assert_allclose(run.targets, speeds / speeds.sum())
    assert (np.abs(run.shares[-1] / run.targets - 1) <= 0.01).all()
    assert run.weights.shape == (run.steps + 1, 9) and not np.allclose(run.weights[-1], run.weights[-1][0])


def test_capacity_given_as_numbers(office):
    start = gridcov.start_positions(office, 4, seed=5)
    run = lloyd(office, start, max_speed=1.0, capacity=[1.0, 1.0, 1.0, 3.0], iterations=150)
    assert run.converged
    assert run.shares[-1] == pytest.approx([1 / 6, 1 / 6, 1 / 6, 1 / 2], rel=0.01)


def test_a_team_still_balancing_is_not_settled(office):
    start = gridcov.start_positions(office, 6, seed=3)
    team = Coverage(office, start, max_speed=1.0, capacity=[1, 1, 1, 1, 1, 3])
    steps = list(team.iter_steps(200))
    adapting = np.array([s.adapting for s in steps])
    assert adapting[0] and not adapting[-1]
    rule = team.last_record.rule
    # settled counts only steps after the last one still adapting
    assert rule.settled and rule.converged_step > np.flatnonzero(adapting)[-1]


def test_balanced_shares_on_a_building_map():
    grid = gridcov.load_map(MAPS / "office.yaml")
    start = gridcov.start_positions(grid, 6, seed=3)
    run = lloyd(grid, start, max_speed=[1.0, 2.0, 1.5, 1.0, 2.0, 1.5], capacity="speed", iterations=120)
    assert run.converged and (np.abs(run.shares[-1] / run.targets - 1) <= 0.01).all()


@pytest.mark.parametrize("kwargs, message", [
    (dict(max_speed=[1.0, 2.0]), r"^max_speed: expected a number > 0, None, or 3 numbers > 0 \(one per robot\)"),
    (dict(max_speed=[1.0, -2.0, 1.0]), r"^max_speed: expected a number > 0, None, or 3 numbers"),
    (dict(max_speed=[1.0, np.nan, 1.0]), r"^max_speed: expected"),
    (dict(weights=[1.0, np.nan, 1.0]), r"^weights: expected finite numbers, got nan at index 1$"),
    (dict(weights=[1.0, 2.0]), r"^weights: expected 3 numbers \(one per site\)"),
    (dict(weights=[1.0, -2.0, 1.0], kind="multiplicative"), r"^weights: expected numbers > 0"),
    (dict(capacity=[1.0, 0.0, 1.0]), r"^capacity: expected numbers > 0, got 0.0 at index 1$"),
    (dict(capacity=[1.0, 1.0]), r"^capacity: expected 3 numbers > 0 \(one per robot\)"),
    (dict(capacity="speed"), r"^capacity: \"speed\" needs the robots' top speeds"),
    (dict(capacity="fast", max_speed=1.0), r"^capacity: expected 3 numbers > 0 or \"speed\""),
    (dict(kind="additive"), r"^kind: expected one of"),
    (dict(capacity=[1, 1, 1], balance_tol=0), r"^balance_tol: expected"),
    (dict(capacity=[1, 1, 1], balance_iterations=0), r"^balance_iterations: expected"),
])
def test_bad_team_settings_are_answered_in_one_line(office, kwargs, message):
    start = gridcov.start_positions(office, 3, seed=1)
    with pytest.raises(InputError, match=message) as info:
        Coverage(office, start, **kwargs)
    assert "\n" not in str(info.value)


@pytest.mark.parametrize("falloff", ["exponential", "linear", "none"])
def test_each_robot_senses_to_its_own_radius(office, falloff):
    """Per-robot radii against sums written here from the partition's labels and distances."""
    start = gridcov.start_positions(office, 4, seed=6)
    x, y = np.meshgrid(*office.cell_centres())
    part = gridcov.geodesic_voronoi(office, start, density=np.exp(-((x - 8) ** 2 + (y - 6) ** 2) / 20) + 0.05)
    radii = np.array([1.0, 2.5, 4.0, 0.5])
    model = gridcov.Sensing(radii, falloff)
    own = part.labels >= 0
    d, r = part.distance[own], radii[part.labels[own]]
    phi = part.density[own]
    f = {"exponential": np.where(d <= r, np.exp(-d / (r / 2)), 0.0), "linear": np.clip(1 - d / r, 0, None),
         "none": (d <= r).astype(float)}[falloff]
    assert model.detection(part) == pytest.approx((phi * f).sum() * office.cell_area, rel=1e-12)
    assert model.covered_fraction(part) == pytest.approx((phi * (d <= r)).sum() / part.density.sum(), rel=1e-12)
    alike = gridcov.Sensing(2.5, falloff)
    assert gridcov.Sensing([2.5] * 4, falloff).detection(part) == alike.detection(part)   # bit for bit
    assert model.detection(part) != alike.detection(part)


def test_a_run_reports_detection_with_per_robot_radii(office):
    start = gridcov.start_positions(office, 3, seed=2)
    radii = (0.8, 1.6, 3.0)
    run = lloyd(office, start, max_speed=1.0, iterations=4, sensing=gridcov.Sensing(radii, "none"))
    part = gridcov.geodesic_voronoi(office, run.positions[-1])
    assert run.covered_fraction[-1] == gridcov.Sensing(radii, "none").covered_fraction(part)
    assert run.settings["sensing"]["radius"] == radii


@pytest.mark.parametrize("make, message", [
    (lambda: gridcov.Sensing([1.0, -2.0]), r"^sensing radius: expected radii > 0 in metres, got -2\.0$"),
    (lambda: gridcov.Sensing([1.0, np.nan]), r"^sensing radius: expected radii > 0 in metres, got nan$"),
    (lambda: gridcov.Sensing([]), r"^sensing radius: expected a finite number > 0 or one per robot, got "),
    (lambda: gridcov.Sensing([1.0, np.inf]), r"^sensing radius: expected finite radii per robot"),
    (lambda: gridcov.Sensing([[1.0, 2.0]]), r"^sensing radius: expected a number > 0 in metres or one per robot"),
    (lambda: gridcov.Sensing([1.0, 2.0], scale=[1.0]), r"^sensing scale: expected 2 numbers \(one per radius\)"),
])
def test_bad_per_robot_radii_are_answered_in_one_line(make, message):
    with pytest.raises(InputError, match=message) as info:
        make()
    assert "\n" not in str(info.value)


def test_radii_for_another_team_size_are_refused_before_the_run(office):
    with pytest.raises(InputError, match=r"^sensing radius: expected 3 numbers \(one per robot\), got 2$"):
        Coverage(office, gridcov.start_positions(office, 3, seed=1), sensing=gridcov.Sensing([1.0, 2.0]))


def test_the_detection_objective_refuses_per_robot_radii(office):
    with pytest.raises(InputError, match=r'^sensing: objective="detection" takes one sensing radius for the '
                                         r'whole team, got one per robot') as info:
        Coverage(office, gridcov.start_positions(office, 2, seed=1), objective="detection", method="dijkstra",
                 sensing=gridcov.Sensing([1.0, 2.0]))
    assert "\n" not in str(info.value)
