"""Guards against silently wrong results: a frame whose cells do not map back to
themselves, a stop tolerance that ignores the cell size, robots stacked in one cell, a
radio range that leaves robots alone."""

import warnings

import numpy as np
import pytest

import gridcov
from gridcov import distributed, synthetic
from gridcov.cli import main
from gridcov.errors import GridcovWarning, InputError
from gridcov.stepping import TOL_CELLS

from conftest import MAPS


def round_trip_failures(grid):
    rc = np.argwhere(np.ones(grid.shape, bool))
    return int((grid.world_to_cell(grid.cell_to_world(rc)) != rc).any(axis=1).sum())


# -- the frame ---------------------------------------------------------------------------------

def test_an_origin_where_cells_no_longer_map_back_is_refused_naming_the_limit():
    free = np.ones((200, 200), bool)
    with pytest.raises(InputError, match=r"origin: \(9\.99e\+14, 0\) m with cells of 0\.05 m: 24000 of the 40000 "
                                         r"cells do not map back to themselves in float64 \(coordinates must "
                                         r"stay within about 1\.13e\+14 m"):
        gridcov.GridMap(free, 0.05, (9.99e14, 0.0))


@pytest.mark.parametrize("resolution, origin", [(0.05, (1e14, -1e14)), (1e-6, (1e9, 0.0)), (1e-12, (0.0, 4e3)),
                                                (1e6, (0.0, 1e14))])
def test_every_accepted_frame_maps_each_cell_back_to_itself(resolution, origin):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", GridcovWarning)          # far from (0, 0): a precision warning
        grid = gridcov.GridMap(np.ones((60, 70), bool), resolution, origin)
    assert round_trip_failures(grid) == 0


def test_coordinates_that_keep_little_of_a_cell_warn():
    with pytest.warns(GridcovWarning, match=r"origin: coordinates near 1e\+09 m keep only 2\.4e-06 of a 0\.05 m cell"):
        gridcov.GridMap(np.ones((4, 4), bool), 0.05, (1e9, 0.0))
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        gridcov.GridMap(np.ones((4, 4), bool), 0.05, (5e6, 4e6))     # UTM coordinates are fine


def test_a_map_file_with_such_an_origin_is_one_line(tmp_path, capsys):
    (tmp_path / "far.pgm").write_bytes((MAPS / "u_passage.pgm").read_bytes())
    (tmp_path / "far.yaml").write_text("image: far.pgm\nresolution: 0.05\norigin: [9.0e+14, 0.0, 0.0]\n"
                                       "negate: 0\noccupied_thresh: 0.65\nfree_thresh: 0.196\n")
    assert main(["run", str(tmp_path / "far.yaml"), "--out", str(tmp_path / "out"), "-q"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "do not map back to themselves in float64" in err
    assert not (tmp_path / "out").exists()


# -- the stop tolerance ------------------------------------------------------------------------

def scaled_runs(resolution, **kw):
    """The same team on the same 40 x 40 square, drawn at two scales."""
    grid = gridcov.GridMap(np.ones((40, 40), bool), resolution)
    start = grid.cell_to_world([[39, 0], [38, 1], [39, 2], [37, 0]])
    return grid, gridcov.lloyd(grid, start, iterations=200, max_speed=0.5 * resolution / 0.05, **kw)


def test_the_default_tolerance_is_a_fraction_of_a_cell_so_the_run_does_not_depend_on_the_unit():
    """The issue's reproduction: at 1e-6 m per cell an absolute 1 cm settled after 0 steps."""
    coarse_grid, coarse = scaled_runs(0.05)
    fine_grid, fine = scaled_runs(1e-6)
    assert coarse.settings["tol"] == pytest.approx(TOL_CELLS * 0.05)
    assert fine.settings["tol"] == pytest.approx(TOL_CELLS * 1e-6)
    assert coarse.converged and coarse.converged_step > 5
    assert fine.converged_step == coarse.converged_step
    np.testing.assert_array_equal(fine_grid.world_to_cell(fine.final_positions),
                                  coarse_grid.world_to_cell(coarse.final_positions))


def test_a_tolerance_given_in_metres_stays_metres():
    _, fine = scaled_runs(1e-6, tol=0.01)
    assert fine.settings["tol"] == 0.01 and fine.converged_step == 0          # what the user asked for
    scenario = gridcov.scenario.Scenario.for_map(MAPS / "u_passage.yaml", motion={"tol": 0.003})
    assert scenario.motion.tol == 0.003


# -- robots that share a cell ------------------------------------------------------------------

def test_robots_started_in_one_cell_are_spread_with_a_warning():
    """The issue's reproduction: ten robots in one cell stayed stacked and 'settled'."""
    grid = synthetic.empty_square(10.0, resolution=0.05)
    start = [[5.0, 5.0]] * 10
    stacked = gridcov.Coverage(grid, start, max_speed=1.0).run(300)        # what it was: all in one cell
    assert len(np.unique(grid.world_to_cell(stacked.final_positions), axis=0)) == 1 and stacked.converged
    with pytest.warns(GridcovWarning, match=r"start: 9 robot\(s\) shared a cell with another \(they would stay "
                                            r"stacked\); moved them to the nearest free cells: 1 -> \(5\.025, "
                                            r"5\.075\), 2 -> \(4\.975, 5\.025\), .* and 4 more"):
        run = gridcov.lloyd(grid, start, iterations=300, max_speed=1.0)
    np.testing.assert_array_equal(run.positions[0, 0], [5.0, 5.0])         # the first stays
    assert len(np.unique(grid.world_to_cell(run.positions[0]), axis=0)) == 10
    assert len(np.unique(grid.world_to_cell(run.final_positions), axis=0)) == 10
    assert run.converged and len(run.partition.empty_sites) == 0
    assert run.final_cost < 0.5 * stacked.final_cost


def test_spreading_stays_in_the_robots_own_component_and_refuses_when_full():
    free = np.zeros((3, 6), bool)
    free[:, :2] = True                       # a 3 x 2 room...
    free[1, 4] = True                        # ...and a cell of its own
    grid = gridcov.GridMap(free, 1.0)
    six = [[0.5, 1.5]] * 6
    with pytest.warns(GridcovWarning):
        spread = gridcov.starts.resolve_start(grid, six)
    assert sorted(map(tuple, grid.world_to_cell(spread).tolist())) == [(r, c) for r in range(3) for c in range(2)]
    with pytest.raises(InputError, match=r"start\[6\]: its free component has no cell left"):
        gridcov.starts.resolve_start(grid, six + [[0.5, 1.5]])


def test_a_scenario_start_list_in_one_cell_warns_in_one_line(tmp_path, capsys):
    scenario = tmp_path / "stacked.toml"
    scenario.write_text(f'[map]\npath = "{MAPS / "u_passage.yaml"}"\n[robots]\nstart = [[1.0, 1.0], [1.01, 1.01]]\n'
                        f'[motion]\niterations = 3\n[output]\nanimation = false\n')
    assert main(["run", str(scenario), "--out", str(tmp_path / "out"), "-q"]) == 0
    err = capsys.readouterr().err
    assert err.startswith("gridcov run: warning: start: 1 robot(s) shared a cell") and err.count("\n") == 1


# -- a radio that leaves robots alone ----------------------------------------------------------

def test_a_range_that_leaves_robots_alone_warns():
    grid = gridcov.load_map(MAPS / "u_passage.yaml")
    with pytest.warns(GridcovWarning, match=r"comm_range: with 0\.1 m \(euclidean\), 4 of the 4 robots hear no "
                                            r"other robot at the start \(robots 0, 1, 2, 3\); each will cover "
                                            r"the whole map alone"):
        distributed.run(grid, "random", robots=4, comm_range=0.1, iterations=3, max_speed=1.0)
    with pytest.warns(GridcovWarning, match=r"the range at which every robot hears all that compete .*; "
                                            r"comm_range: .* hear no other robot at the start .*; each will cover "
                                            r"only its own ball \(radius\)") as caught:   # one warning says both
        distributed.run(grid, "random", robots=4, comm_range=0.1, iterations=3, max_speed=1.0, radius=0.5,
                        method="dijkstra")     # range-limited distributed cells are Dijkstra's
    assert len(caught) == 1
    with warnings.catch_warnings():
        warnings.simplefilter("error", GridcovWarning)
        distributed.run(grid, "random", robots=4, comm_range=100.0, iterations=3, max_speed=1.0)
