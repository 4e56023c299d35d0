"""The detection objective: its gradient against finite differences of the detection value
and against exact geometry, the step rule's monotone ascent on convex and non-convex maps,
never ending below plain Lloyd, the speed limit, and the distributed form to the bit."""

import math
import re

import numpy as np
import pytest

import gridcov
from gridcov import InputError, Sensing, detection, distributed, geodesic_voronoi, synthetic, windows
from gridcov._kernels import detection as kernel

from conftest import MAPS, interrupt_at


def ascent(grid, sensing, positions, me, phi):
    """The kernel's gradient of J for robot ``me`` (window sums times the cell area)."""
    cells, rc = grid.world_to_cell(positions), grid.world_to_grid(positions)
    win = windows.around(grid, cells, me, detection.window_reach(sensing, grid.resolution, None))
    labels, dist, first = windows.grow(grid, win, cells, rc, detection.cell_radius(sensing, grid.resolution), True)
    out = np.zeros(3)
    window_phi = np.ascontiguousarray(phi[win.row0:win.row1, win.col0:win.col1])
    kernel.ascent_sums(labels, dist, window_phi, first, rc[win.seeds], window_phi.shape[1] + 2, win.me,
                       detection.FALLOFF_CODES[sensing.falloff], sensing.scale or 1.0, sensing.radius,
                       detection.SHELL_CELLS * grid.resolution, out)
    return out[:2] * grid.cell_area


def value(grid, sensing, positions, phi):
    return sensing.detection(geodesic_voronoi(grid, positions, density=phi, method="dijkstra"))


@pytest.mark.parametrize("a", [0.2, 0.35, 0.5, 0.65])
def test_step_falloff_gradient_is_the_balls_chord_at_a_wall(a):
    """Step falloff, uniform density, a robot a metres from a wall: J is the area of its
    (octile, the grid's metric) ball inside the map, whose derivative is the ball's chord
    along the wall, 2 (R - (sqrt 2 - 1) a) for a <= R / sqrt 2: only the boundary term
    (measured within 8 %: the kernel takes the unit first-step direction for the gradient
    of d, as for Euclidean distances, where the octile metric's gradient is not unit)."""
    grid = synthetic.empty_square(8.0, 0.02)
    sensing = Sensing(1.0, "none")
    at = np.array([[a + 0.01, 4.01]])
    got = ascent(grid, sensing, at, 0, np.ones(grid.shape))
    chord = 2 * (1.0 - (math.sqrt(2) - 1) * a)
    assert got[0] == pytest.approx(chord, rel=0.1)
    assert abs(got[1]) < 1e-9


@pytest.mark.parametrize("falloff", ["exponential", "linear", "none"])
def test_gradient_matches_finite_differences_of_the_detection_value(falloff):
    """Against centred differences of J (the partition's detection value), with a wall,
    a neighbour and a hotspot around the robot."""
    grid = synthetic.empty_square(8.0, 0.02)
    phi = gridcov.density.gaussian_mixture(grid, [[1.2, 5.0]], sigma=0.8, baseline=0.2)
    sensing = Sensing(1.0, falloff)
    robots = np.array([[0.61, 4.21], [1.93, 4.57], [5.0, 5.0]])
    got = ascent(grid, sensing, robots, 0, phi)
    h = 0.1
    fd = []
    for axis in (0, 1):
        step = np.zeros_like(robots)
        step[0, axis] = h
        fd.append((value(grid, sensing, robots + step, phi) - value(grid, sensing, robots - step, phi)) / (2 * h))
    fd = np.array(fd)
    # the differences of a detection value on a grid are themselves noisy (10 % between
    # steps of 0.04 and 0.2 m here): direction within 10 degrees, length within 20 %
    cos = got @ fd / (np.linalg.norm(got) * np.linalg.norm(fd))
    assert cos > math.cos(math.radians(10))
    assert np.linalg.norm(got) == pytest.approx(np.linalg.norm(fd), rel=0.2)


def test_a_robot_alone_in_open_space_proposes_to_stay():
    """Its ball lies in free space of uniform density: no move raises J."""
    from gridcov._kernels.common import padded_state

    grid = synthetic.empty_square(8.0, 0.05)
    pos = np.array([[4.025, 4.025], [0.6, 0.6]])
    for falloff in ("exponential", "linear", "none"):
        p = detection.propose(grid, padded_state(grid.free), Sensing(1.0, falloff), pos, 0,
                              lambda a, b, c, d: np.ones((b - a, d - c)), 1.0)
        assert p.gain == 0 and p.moved == 0
        np.testing.assert_array_equal(p.position, pos[0])


CASES = [("paper_square.yaml", None, 1.0), ("paper_square.yaml", "hotspots", 1.5), ("paper_square.yaml", None, 2.0),
         ("office.yaml", "hotspots", 1.5), ("maze.yaml", None, 1.0)]


def hotspots(grid):
    (x0, x1, y0, y1) = grid.extent
    w, h = x1 - x0, y1 - y0
    return gridcov.density.gaussian_mixture(grid, [[x0 + 0.25 * w, y0 + 0.3 * h], [x0 + 0.75 * w, y0 + 0.7 * h]],
                                            sigma=0.12 * min(w, h), baseline=0.05)


@pytest.mark.parametrize("name,density,radius", CASES)
@pytest.mark.parametrize("falloff", ["exponential", "linear", "none"])
def test_the_ascent_never_falls_and_never_ends_below_plain_lloyd(name, density, radius, falloff):
    """Stage one is plain Lloyd to the bit; from there the detection value never falls
    (on convex and non-convex maps), the speed limit holds, and it ends at least as high."""
    grid = gridcov.load_map(MAPS / name)
    phi = hotspots(grid) if density else None
    sensing = Sensing(radius, falloff)
    start = gridcov.start_positions(grid, 12, "random", seed=1)
    kw = dict(density=phi, sensing=sensing, max_speed=1.0, iterations=120, method="dijkstra")
    plain = gridcov.lloyd(grid, start, **kw)
    ascent_run = gridcov.lloyd(grid, start, objective="detection", **kw)
    (switch,) = ascent_run.stage_steps
    assert switch == plain.steps
    np.testing.assert_array_equal(ascent_run.positions[:switch + 1], plain.positions)
    assert (np.diff(ascent_run.detection[switch:]) >= 0).all()
    assert ascent_run.detection[-1] >= plain.detection[-1]
    np.testing.assert_array_equal(ascent_run.costs, -ascent_run.detection)
    assert ascent_run.moved.max() <= 1.0 + 1e-9
    assert ascent_run.settings["objective"] == "detection"


def test_detection_in_jumps_and_on_a_maze():
    """Without a speed limit, from a random start on a maze: still never falls."""
    grid = gridcov.load_map(MAPS / "maze.yaml")
    sensing = Sensing(1.0, "exponential")
    run = gridcov.lloyd(grid, "random", robots=10, seed=4, sensing=sensing, objective="detection", iterations=80,
                       method="dijkstra")
    switch = run.stage_steps[0]
    assert (np.diff(run.detection[switch:]) >= 0).all()
    assert run.detection[-1] > run.detection[switch]      # it did gain something


def test_distributed_detection_is_centralized_to_the_bit():
    grid = gridcov.load_map(MAPS / "office.yaml")
    phi = hotspots(grid)
    sensing = Sensing(1.5, "exponential")
    start = gridcov.start_positions(grid, 10, "random", seed=2)
    kw = dict(density=phi, sensing=sensing, max_speed=1.0, objective="detection", iterations=60,
              method="dijkstra")
    central = gridcov.lloyd(grid, start, **kw)
    team = distributed.run(grid, start, record=True, **kw)
    np.testing.assert_array_equal(team.positions, central.positions)
    np.testing.assert_array_equal(team.detection, central.detection)
    assert team.stage_steps == central.stage_steps
    assert distributed.verify_provenance(team) == []
    assert team.messages["sent_bytes"][central.stage_steps[0]:].sum() > 0


def test_at_the_required_range_each_robot_proposes_and_decides_as_the_centralized_one():
    """Each robot hears only the robots within required_range (through message bytes):
    its proposal and its decision are the centralized ones, to the bit."""
    from gridcov.distributed import agent as agent_module
    from gridcov.distributed import messages as msg

    grid = gridcov.load_map(MAPS / "office.yaml")
    phi = hotspots(grid)
    sensing = Sensing(1.0, "none")
    pos = gridcov.lloyd(grid, "random", robots=14, seed=6, density=phi, max_speed=1.0, iterations=60).final_positions
    reach = detection.required_range(grid, sensing, 1.0)
    from gridcov._kernels.common import padded_state

    state = padded_state(grid.free)
    proposals = [detection.propose(grid, state, sensing, pos, i, lambda a, b, c, d: phi[a:b, c:d], 1.0)
                 for i in range(len(pos))]
    movers = detection.schedule(pos, proposals, sensing, grid.resolution)
    assert movers.any() and not movers.all()
    settings = agent_module.AgentSettings(max_speed=1.0, objective="detection", sensing=sensing, method="dijkstra")
    for i in range(len(pos)):
        a = agent_module.RobotAgent(i, pos[i], grid, distributed.KnownDensity(phi), settings)
        a.stage = "ascend"
        near = [j for j in range(len(pos)) if j != i and np.hypot(*(pos[j] - pos[i])) <= reach]
        a.phase(0, 0, [])
        out, _ = a.phase(1, 0, [(j, msg.position_message(j, 0, pos[j])) for j in near])
        mine = msg.decode(out[-1][1])
        assert mine.gain == proposals[i].gain and mine.mass == proposals[i].moved
        told = [(100 + j, msg.proposal_message(j, 0, pos[j], proposals[j].gain, proposals[j].moved)) for j in near]
        a.phase(2, 0, told)
        _, info = a.phase(3, 0, [])
        np.testing.assert_array_equal(info["position"], proposals[i].position if movers[i] else pos[i])


def test_short_range_warns_for_the_ascent():
    grid = synthetic.empty_square(6.0, 0.1)
    with pytest.warns(gridcov.GridcovWarning, match="the ascent is no longer exact"), \
            pytest.warns(gridcov.GridcovWarning, match="hear no other robot at the start"):   # issue 18's guard
        distributed.run(grid, "random", robots=4, sensing=Sensing(1.0), objective="detection", comm_range=2.0, method="dijkstra",
                        iterations=2, max_speed=1.0)


@pytest.mark.parametrize("kwargs,text", [
    (dict(objective="coverage"), "objective: expected one of 'locational', 'detection', got 'coverage'"),
    (dict(objective="detection"), 'sensing: objective="detection" needs a sensing model, gridcov.Sensing(radius, '
                                  'falloff); got None'),
    (dict(objective="detection", sensing=Sensing(1.0), method="fmm"),
     'method: objective="detection" runs on Dijkstra cells; pass method="dijkstra" or leave method out, '
     'got \'fmm\''),
    (dict(objective="detection", sensing=Sensing(1.0), radius=2.0, method="dijkstra"),
     'radius: objective="detection" limits cells to the sensing radius itself; leave radius out, got 2.0'),
])
def test_bad_objective_arguments(kwargs, text):
    grid = synthetic.empty_square(4.0, 0.1)
    with pytest.raises(InputError, match=re.escape(text)):
        gridcov.lloyd(grid, [[1.0, 1.0], [3.0, 3.0]], **kwargs)
    if kwargs.get("method") is None:
        with pytest.raises(InputError, match=re.escape(text)):
            distributed.run(grid, [[1.0, 1.0], [3.0, 3.0]], **kwargs)


@pytest.mark.parametrize("extra,given", [
    (dict(weights=[0.0, 1.0]), "weights"),
    (dict(capacity=[1.0, 2.0]), "capacity"),
    (dict(weights=[1.0, 1.2], kind="multiplicative", capacity=[1.0, 2.0]), "weights, capacity"),
    ("moving", "a moving density"),
])
def test_detection_refuses_weighted_cells_and_moving_densities(extra, given):
    """The ascent works on plain cells of one density: anything else is one line naming it."""
    grid = synthetic.empty_square(4.0, 0.1)
    if extra == "moving":
        extra = dict(density=gridcov.moving.MovingGaussians([[0.5, 0.5], [3.5, 3.5]], sigma=0.5))
    with pytest.raises(InputError) as caught:
        gridcov.Coverage(grid, [[1.0, 1.0], [3.0, 3.0]], sensing=Sensing(1.0), objective="detection",
                         method="dijkstra", **extra)
    assert str(caught.value) == f'objective: "detection" runs on plain cells of a fixed density, got {given}'
    gridcov.Coverage(grid, [[1.0, 1.0], [3.0, 3.0]], sensing=Sensing(1.0), **extra)   # fine for Lloyd


def test_scenario_and_cli_objective(tmp_path, capsys):
    from gridcov.cli import main
    from gridcov.scenario import Scenario, ScenarioError

    s = Scenario.for_map(MAPS / "u_passage.yaml", robots={"count": 4}, motion={"objective": "detection",
                         "iterations": 30, "method": "dijkstra"}, sensing={"radius": 1.0, "falloff": "none"}, output={"animation": False})
    assert Scenario.from_dict(s.to_dict()) == s
    with pytest.raises(ScenarioError, match=re.escape('[motion] objective: "detection" needs [sensing]')):
        Scenario.for_map(MAPS / "u_passage.yaml", motion={"objective": "detection"})
    path = tmp_path / "s.toml"
    path.write_text(f'[map]\npath = "{MAPS / "u_passage.yaml"}"\n[robots]\ncount = 4\n[sensing]\nradius = 1.0\n'
                    f'falloff = "none"\n[motion]\niterations = 30\nmethod = "dijkstra"\n[output]\nanimation = false\n')
    assert main(["run", str(path), "--objective", "detection", "--out", str(tmp_path / "run")]) == 0
    out = capsys.readouterr().out
    assert "detection" in out
    import json
    summary = json.loads((tmp_path / "run" / "summary.json").read_text())
    assert summary["scenario"]["motion"]["objective"] == "detection"
    assert summary["final_cost"] == -summary["final_detection"]
    assert main(["run", str(MAPS / "u_passage.yaml"), "--objective", "nope", "--out", str(tmp_path / "x")]) == 2


def test_a_detection_run_interrupted_in_its_ascent_resumes_exactly(tmp_path):
    """gridcov run's record keeps the stage: interrupted after the ascent began, the run
    resumes into the ascent and ends as the uninterrupted one, equal to gridcov.lloyd."""
    from gridcov.runner import RunInterrupted, resume_run, run_scenario
    from gridcov.scenario import Scenario

    s = Scenario.for_map(MAPS / "office.yaml", robots={"count": 8, "seed": 2},
                         motion={"objective": "detection", "iterations": 80, "method": "dijkstra"}, sensing={"radius": 1.5, "falloff": "none"},
                         output={"animation": False})
    full = run_scenario(s, tmp_path / "full")
    switch = full.coverage.stage_steps[0]
    assert full.coverage.steps > switch + 2

    with pytest.raises(RunInterrupted):
        run_scenario(s, tmp_path / "cut", progress=interrupt_at(switch + 2))
    resumed = resume_run(tmp_path / "cut")
    np.testing.assert_array_equal(resumed.coverage.positions, full.coverage.positions)
    np.testing.assert_array_equal(resumed.coverage.detection, full.coverage.detection)
    assert resumed.coverage.stage_steps == full.coverage.stage_steps
    grid = gridcov.load_map(MAPS / "office.yaml")
    direct = gridcov.lloyd(grid, full.coverage.positions[0], sensing=Sensing(1.5, "none"), objective="detection",
                           method="dijkstra", iterations=80, max_speed=1.0)
    np.testing.assert_array_equal(direct.positions, full.coverage.positions)
