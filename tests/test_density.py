import numpy as np
import pytest
from PIL import Image

from gridcov import DensityError, GridMap, InputError
from gridcov import density as dens


@pytest.fixture
def grid():
    free = np.ones((40, 60), bool)
    free[10:20, 25:30] = False
    return GridMap(free, resolution=0.25, origin=(-2.0, 1.0))


def test_uniform(grid):
    phi = dens.uniform(grid)
    np.testing.assert_array_equal(phi, grid.free.astype(float))
    assert not phi.flags.writeable


def test_gaussian_integrates_to_weight_and_peaks_at_mean():
    big = GridMap(np.ones((200, 200), bool), resolution=0.1, origin=(0, 0))
    phi = dens.gaussian_mixture(big, [[10.05, 9.95]], sigma=1.0, weights=[3.0])
    assert phi.sum() * big.cell_area == pytest.approx(3.0, rel=1e-6)
    r, c = np.unravel_index(np.argmax(phi), phi.shape)
    np.testing.assert_allclose(big.cell_to_world([[r, c]])[0], [10.05, 9.95], atol=0.051)
    # analytic value at a cell centre
    x, y = big.cell_to_world([[100, 100]])[0]
    expected = 3.0 * np.exp(-0.5 * ((x - 10.05) ** 2 + (y - 9.95) ** 2)) / (2 * np.pi)
    assert phi[100, 100] == pytest.approx(expected, rel=1e-12)


def test_gaussian_full_covariance_matches_isotropic_and_is_zero_on_obstacles(grid):
    iso = dens.gaussian_mixture(grid, [[3.0, 5.0], [8.0, 6.0]], sigma=[1.0, 2.0], weights=[1, 2])
    full = dens.gaussian_mixture(grid, [[3.0, 5.0], [8.0, 6.0]], cov=[np.eye(2), 4 * np.eye(2)], weights=[1, 2])
    np.testing.assert_allclose(iso, full, rtol=1e-12)
    assert (iso[~grid.free] == 0).all() and (iso[grid.free] > 0).all()
    # an anisotropic covariance stretches along x: the value 2 m right beats 2 m up
    aniso = dens.gaussian_mixture(grid, [[5.0, 6.0]], cov=[[4.0, 0.0], [0.0, 0.25]])
    (r0, c0), = grid.world_to_cell([[5.0, 6.0]])
    assert aniso[r0, c0 + 8] > aniso[r0 - 8, c0]
    with_base = dens.gaussian_mixture(grid, [[3.0, 5.0]], sigma=1.0, baseline=0.5)
    assert with_base[grid.free].min() >= 0.5


@pytest.mark.parametrize("kwargs, message", [
    ({}, "give exactly one of sigma"),
    ({"sigma": 1.0, "cov": np.eye(2)}, "give exactly one of sigma"),
    ({"sigma": -1.0}, "sigma: expected a positive number"),
    ({"cov": [[1.0, 2.0], [2.0, 1.0]]}, "cov: expected positive definite"),
    ({"cov": [[1.0, 0.5], [0.0, 1.0]]}, "cov: expected symmetric"),
    ({"sigma": 1.0, "weights": [-1.0]}, "weights: expected 1 non-negative numbers"),
])
def test_gaussian_errors(grid, kwargs, message):
    with pytest.raises(InputError, match=message):
        dens.gaussian_mixture(grid, [[1.0, 2.0]], **kwargs)


def test_from_array_zeroes_obstacles_and_leaves_input(grid):
    values = np.full(grid.shape, 2.0)
    phi = dens.from_array(grid, values)
    assert (phi[~grid.free] == 0).all() and (phi[grid.free] == 2.0).all()
    assert (values == 2.0).all()


@pytest.mark.parametrize("values, message", [
    (np.ones((3, 3)), r"density \(shape \(3, 3\)\) must have the same shape as the map \(shape \(40, 60\)\)"),
    (np.full((40, 60), np.nan), "density: expected finite values, got nan at cell"),
    (np.full((40, 60), -1.0), "density: expected non-negative values, got -1 at cell"),
    (np.zeros((40, 60)), "density: has no mass on free space"),
    ("abc", "density: expected an array of numbers"),
])
def test_from_array_errors(grid, values, message):
    with pytest.raises(DensityError, match=message):
        dens.from_array(grid, values)


def test_density_only_on_obstacles_has_no_mass(grid):
    values = np.zeros(grid.shape)
    values[~grid.free] = 1.0
    with pytest.raises(DensityError, match="no mass on free space"):
        dens.from_array(grid, values)


def test_from_callable(grid):
    phi = dens.from_callable(grid, lambda x, y: x - grid.origin[0])
    x, _ = grid.cell_centres()
    np.testing.assert_allclose(phi[0], np.where(grid.free[0], x - grid.origin[0], 0))
    np.testing.assert_array_equal(dens.from_callable(grid, lambda x, y: 1.0), dens.uniform(grid))
    with pytest.raises(DensityError, match=r"f\(x, y\) returned shape \(3,\)"):
        dens.from_callable(grid, lambda x, y: np.ones(3))
    with pytest.raises(DensityError, match="calling f.x, y. on arrays of cell centres failed .ZeroDivisionError"):
        dens.from_callable(grid, lambda x, y: 1 / 0)


def test_from_image_rule(grid, tmp_path):
    h, w = grid.shape
    gray = np.tile(np.linspace(0, 255, w).astype(np.uint8), (h, 1))
    Image.fromarray(gray).save(tmp_path / "d.png")
    phi = dens.from_image(grid, tmp_path / "d.png")
    np.testing.assert_allclose(phi, np.where(grid.free, gray / 255.0, 0))
    inverted = dens.from_image(grid, tmp_path / "d.png", invert=True)
    np.testing.assert_allclose(inverted, np.where(grid.free, 1 - gray / 255.0, 0))
    # twice the size: resize=True averages each 2 x 2 block
    big = np.kron(gray.astype(float), np.ones((2, 2)))
    big[::2, ::2] += 10.0
    np.testing.assert_allclose(dens.from_image(grid, big, resize=True),
                               np.where(grid.free, gray + 2.5, 0), rtol=1e-9)
    with pytest.raises(DensityError, match=r"must match the map \(60 x 40 cells\); pass resize=True"):
        dens.from_image(grid, big)


def test_as_density(grid):
    np.testing.assert_array_equal(dens.as_density(grid, None), dens.uniform(grid))
    np.testing.assert_array_equal(dens.as_density(grid, np.ones(grid.shape)), dens.uniform(grid))
    np.testing.assert_array_equal(dens.as_density(grid, lambda x, y: np.ones_like(x)), dens.uniform(grid))
    phi = dens.uniform(grid)
    assert dens.as_density(grid, phi) is phi
