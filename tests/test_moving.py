"""Densities that move: the three kinds, the controller taking each step's field, the
TVD-D1 feed-forward, and a density that does not move giving the static run's bits."""

from __future__ import annotations

import numpy as np
import pytest

import gridcov
from gridcov import Coverage, DensityError, InputError, lloyd
from gridcov.moving import DensityFrames, DensityFunction, MovingGaussians

from conftest import same_run


@pytest.fixture(scope="module")
def office():
    return gridcov.synthetic.office(resolution=0.1)


def gaussian(office, means, sigma=2.0):
    return gridcov.density.gaussian_mixture(office, means, sigma=sigma, baseline=0.01)


@pytest.mark.parametrize("max_speed", [None, 1.0])
def test_a_density_that_does_not_move_gives_the_static_run_bit_for_bit(office, max_speed):
    start = gridcov.start_positions(office, 5, seed=1)
    mean = [[5.0, 6.0]]
    static = lloyd(office, start, density=gaussian(office, mean), max_speed=max_speed, iterations=40)
    still = MovingGaussians([[5.0, 6.0], [15.0, 6.0]], sigma=2.0, baseline=0.01, speed=0.0)
    same_run(static, lloyd(office, start, density=still, max_speed=max_speed, iterations=40))
    frames = DensityFrames([gaussian(office, mean)] * 3, [0.0, 10.0, 20.0])
    same_run(static, lloyd(office, start, density=frames, max_speed=max_speed, iterations=40))
    x0, y0 = 5.0, 6.0

    def f(x, y):
        return np.exp(-((x - x0) ** 2 + (y - y0) ** 2) / 8.0) + 0.01

    same_run(lloyd(office, start, density=f, max_speed=max_speed, iterations=40),
             lloyd(office, start, density=lambda x, y, t: f(x, y), max_speed=max_speed, iterations=40))


def test_the_team_follows_a_moving_hotspot(office):
    start = gridcov.start_positions(office, 4, seed=2)
    moving = MovingGaussians([[3.0, 6.0], [17.0, 6.0]], sigma=1.5, baseline=0.001, speed=0.25)
    team = Coverage(office, start, density=moving, max_speed=1.0)
    centre = []
    for step in team.iter_steps(56):
        centre.append(step.partition.centroids[np.argmax(step.partition.mass)][0])
        np.testing.assert_array_equal(step.partition.density, moving.at(office, step.index * 1.0))
    assert centre[-1] > centre[5] + 8.0            # the heaviest cell went east with the hotspot
    x = team.positions[:, 0]
    assert x.max() > 12.0
    assert team.last_record.rule.cycle is None    # positions seen before, but not the density


def test_moving_gaussians_travel_along_their_paths():
    g = MovingGaussians([[[0.0, 0.0], [3.0, 0.0], [3.0, 4.0]]], sigma=1.0, speed=1.0)
    np.testing.assert_allclose(g.means(0.0), [[0.0, 0.0]])
    np.testing.assert_allclose(g.means(2.0), [[2.0, 0.0]])
    np.testing.assert_allclose(g.means(5.0), [[3.0, 2.0]])
    np.testing.assert_allclose(g.means(100.0), [[3.0, 4.0]])       # "stop"
    loop = MovingGaussians([[[0.0, 0.0], [4.0, 0.0]]], sigma=1.0, speed=1.0, mode="loop")
    np.testing.assert_allclose(loop.means(5.0), [[1.0, 0.0]])
    bounce = MovingGaussians([[[0.0, 0.0], [4.0, 0.0]]], sigma=1.0, speed=1.0, mode="bounce")
    np.testing.assert_allclose(bounce.means(5.0), [[3.0, 0.0]])
    np.testing.assert_allclose(bounce.means(-3.0), [[0.0, 0.0]])


def test_frames_are_interpolated_between_their_times(office):
    a = gaussian(office, [[4.0, 6.0]])
    b = gaussian(office, [[16.0, 6.0]])
    frames = DensityFrames(np.stack([a, b]), [10.0, 20.0])
    assert frames.at(office, 0.0) is frames.at(office, 10.0)        # held before the first
    np.testing.assert_array_equal(frames.at(office, 25.0), b)       # and after the last
    np.testing.assert_allclose(frames.at(office, 12.5), 0.75 * a + 0.25 * b)


def test_a_callable_of_x_y_t_is_taken_at_each_time(office):
    f = DensityFunction(lambda x, y, t: np.exp(-((x - t) ** 2 + (y - 6.0) ** 2)) + 0.001)
    early, late = f.at(office, 4.0), f.at(office, 14.0)
    x, _ = np.meshgrid(*office.cell_centres())
    assert abs(x[np.unravel_index(np.argmax(early), early.shape)] - 4.0) < 0.2
    assert abs(x[np.unravel_index(np.argmax(late), late.shape)] - 14.0) < 0.2


@pytest.mark.parametrize("make, message", [
    (lambda g: DensityFrames(np.ones((2, 3, 3)), [0.0, 1.0]).check(g), r"^frames: each frame must have the map's shape"),
    (lambda g: DensityFrames(np.ones((2,) + g.shape), [0.0]), r"^times: expected 2 times \(one per frame\)"),
    (lambda g: DensityFrames(np.ones((2,) + g.shape), [1.0, 1.0]), r"^times: expected strictly increasing"),
    (lambda g: DensityFrames(np.ones((2,) + g.shape), [0.0, np.nan]), r"^times: expected strictly increasing"),
    (lambda g: DensityFrames(np.ones(g.shape), [0.0]), r"^frames: expected a \(K, H, W\) array"),
    (lambda g: DensityFrames([[["a"]]], [0.0]), r"^frames: expected a \(K, H, W\) array of numbers"),
    (lambda g: DensityFrames(np.stack([np.ones(g.shape), np.full(g.shape, np.nan)]), [0, 1]).check(g),
     r"^frames\[1\]: expected finite values, got nan at cell"),
    (lambda g: DensityFrames(np.stack([np.ones(g.shape), -np.ones(g.shape)]), [0, 1]).check(g),
     r"^frames\[1\]: expected non-negative values"),
    (lambda g: DensityFrames(np.zeros((1,) + g.shape), [0]).check(g), r"^frames\[0\]: has no mass on free space"),
    (lambda g: MovingGaussians([[0.0, 0.0]], sigma=1.0, speed=-1.0), r"^speed: expected a number >= 0"),
    (lambda g: MovingGaussians([[[0.0, np.nan]]], sigma=1.0), r"^paths\[0\]: expected finite"),
    (lambda g: MovingGaussians([[0.0, 0.0]], sigma=1.0, mode="wrap"), r"^mode: expected one of stop, loop, bounce"),
    (lambda g: DensityFunction(3.0), r"^density: expected a callable f\(x, y, t\)"),
    (lambda g: DensityFunction(lambda x, y, t: x * np.nan).at(g, 0.0), r"^density f\(x, y\): expected finite"),
    (lambda g: DensityFunction(lambda x, y, t: x).at(g, np.inf), r"^t: expected a finite time"),
])
def test_bad_moving_densities_are_answered_in_one_line(office, make, message):
    with pytest.raises(InputError, match=message) as info:
        make(office)
    assert "\n" not in str(info.value)


def test_a_bad_frame_is_refused_before_the_run(office):
    frames = DensityFrames(np.stack([np.ones(office.shape), np.full(office.shape, -1.0)]), [0.0, 5.0])
    with pytest.raises(DensityError, match=r"^frames\[1\]"):
        Coverage(office, gridcov.start_positions(office, 3, seed=1), density=frames)


def test_the_centroid_jacobian_is_the_bisectors_on_an_empty_square():
    """Two robots on an empty square, their bisector a vertical line: dc_0/dp_1 from the
    boundary fluxes against the exact Euclidean one, int over the bisector of
    (q - c_0)(q - p_1)^T / (M_0 |p_1 - p_0|) (with the sign that moves mass to robot 0
    as robot 1 moves away)."""
    from gridcov.boundary import centroid_jacobian

    grid = gridcov.synthetic.empty_square(4.0, 0.02)
    sites = np.array([[1.0, 2.0], [3.0, 2.0]])
    part = gridcov.geodesic_voronoi(grid, sites, first_waypoints=True, method="fmm")
    jac = centroid_jacobian(part)
    c0, m0 = part.centroids[0], part.mass[0]
    y = np.linspace(0.0, 4.0, 4001)
    q = np.stack([np.full_like(y, 2.0), y], axis=1)
    integrand = np.einsum("ek,el->ekl", q - c0, q - sites[1]) / (m0 * 2.0)
    exact = -np.trapezoid(integrand, y, axis=0)
    np.testing.assert_allclose(jac[0, :, 1, :], exact, atol=0.03)
    # and robot 0's own: the same over the same line with p_0 and the opposite sign
    own = np.trapezoid(np.einsum("ek,el->ekl", q - c0, q - sites[0]) / (m0 * 2.0), y, axis=0)
    np.testing.assert_allclose(jac[0, :, 0, :], own, atol=0.03)


def test_the_jacobian_against_moved_robots(office):
    """dc/dp against centroids of partitions with one robot moved (central differences)."""
    from gridcov.boundary import centroid_jacobian

    grid = gridcov.synthetic.empty_square(6.0, 0.02)
    sites = gridcov.start_positions(grid, 5, seed=4)
    part = gridcov.geodesic_voronoi(grid, sites, first_waypoints=True, method="fmm")
    jac = centroid_jacobian(part)
    h = 0.1
    for j, k in ((0, 0), (2, 1), (4, 0)):
        moved = [sites.copy(), sites.copy()]
        moved[0][j, k] += h
        moved[1][j, k] -= h
        a, b = (gridcov.geodesic_voronoi(grid, m, method="fmm").centroids for m in moved)
        fd = (a - b) / (2 * h)
        np.testing.assert_allclose(jac[:, :, j, k], fd, atol=0.06)


def test_feedforward_leads_the_hotspot(office):
    start = gridcov.start_positions(office, 4, seed=2)
    moving = MovingGaussians([[3.0, 6.0], [17.0, 6.0]], sigma=1.5, baseline=0.001, speed=0.3)
    plain = Coverage(office, start, density=moving, max_speed=1.0)
    ahead = Coverage(office, start, density=moving, max_speed=1.0, feedforward="tvd-d1")
    for a, b in zip(plain.iter_steps(30), ahead.iter_steps(30)):
        pass
    heavy = np.argmax(b.partition.mass)
    # the robot of the hotspot's cell aims farther east with the feed-forward
    assert b.goals[heavy, 0] >= a.goals[np.argmax(a.partition.mass), 0] - 0.05
    assert not np.array_equal(a.goals, b.goals)
    drift = Coverage(office, start, density=moving, max_speed=1.0, feedforward="dcdt")
    for c in drift.iter_steps(30):
        pass
    assert not np.array_equal(c.goals, b.goals) and not np.array_equal(c.goals, a.goals)
    with pytest.raises(InputError, match="^feedforward: expected one of"):
        Coverage(office, start, density=moving, feedforward="tvd-c")
