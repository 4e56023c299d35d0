"""Distributed coverage on Dijkstra cells (named: the windows and their certificate are
Dijkstra's; tests/test_distributed_anyangle.py has the any-angle ones) against the centralized
controller, which is itself held against scipy's Dijkstra and exact geometry elsewhere
(test_golden, test_coverage)."""

import math

import numpy as np
import pytest

import gridcov
from gridcov import InputError, distributed, geodesic_voronoi
from gridcov.errors import GridcovWarning
from gridcov.distributed import agent as agent_module
from gridcov.distributed import messages as msg

from conftest import MAPS


def legal_move_neighbours(labels, free):
    """Pairs (i < j) of cells that touch across an edge or a legal diagonal (both cells
    beside it free): the robots that must hear each other. Plain numpy, no gridcov."""
    pairs = set()

    def add(a, b):
        ok = (a >= 0) & (b >= 0) & (a != b)
        for x, y in zip(a[ok], b[ok]):
            pairs.add((min(x, y), max(x, y)))

    add(labels[:, :-1], labels[:, 1:])
    add(labels[:-1, :], labels[1:, :])
    sides = free[:-1, 1:] & free[1:, :-1]
    add(labels[:-1, :-1][sides], labels[1:, 1:][sides])
    add(labels[:-1, 1:][sides], labels[1:, :-1][sides])
    return pairs


def neighbour_range(grid, run):
    """The shortest radio range under which every Voronoi neighbour hears the other at
    every step of a centralized run."""
    longest = 0.0
    for pos in run.positions:
        part = geodesic_voronoi(grid, pos, method="dijkstra")
        for i, j in legal_move_neighbours(part.labels, grid.free):
            longest = max(longest, float(np.hypot(*(pos[i] - pos[j]))))
    return longest


CASES = [("office.yaml", "projected", 0.5), ("u_passage.yaml", "projected", None),
         ("maze.yaml", "geodesic", 0.5), ("maze.yaml", "projected", None)]


@pytest.mark.parametrize("name,centroid,speed", CASES)
def test_equal_to_centralized_to_the_bit(name, centroid, speed):
    grid = gridcov.load_map(MAPS / name)
    phi = gridcov.density.gaussian_mixture(grid, [[3.0, 3.0]], sigma=2.0, baseline=0.1)
    start = gridcov.start_positions(grid, 9, "random", seed=3)
    # method named: neighbour_range takes the grid adjacency of Dijkstra cells
    kw = dict(density=phi, iterations=25, centroid=centroid, max_speed=speed, method="dijkstra")
    central = gridcov.lloyd(grid, start, **kw)
    reach = neighbour_range(grid, central) * (1 + 1e-9)
    dist = distributed.run(grid, start, comm_range=reach, record=True, **kw)
    np.testing.assert_array_equal(dist.positions, central.positions)
    np.testing.assert_array_equal(dist.costs, central.costs)
    np.testing.assert_array_equal(dist.goals, central.goals)
    assert dist.converged_step == central.converged_step
    # every robot's own cell and its distances are the centralized ones, every step
    for t, cells in enumerate(dist.cells):
        part = geodesic_voronoi(grid, central.positions[t], density=phi, method="dijkstra")
        for i, (region, distances) in enumerate(cells):
            truth = np.argwhere(part.labels == i)
            np.testing.assert_array_equal(region.cells(), truth)
            np.testing.assert_array_equal(distances, part.distance[part.labels == i])
    assert (dist.overlap_fraction == 0).all() and (dist.mismatch_fraction == 0).all()


def test_range_limit_was_binding_in_the_equivalence_case():
    """The neighbour range is short enough that some robots do not hear some others: the
    equality is not everyone talking to everyone."""
    grid = gridcov.load_map(MAPS / "office.yaml")
    start = gridcov.start_positions(grid, 9, "random", seed=3)
    central = gridcov.lloyd(grid, start, method="dijkstra", iterations=25, max_speed=0.5)
    reach = neighbour_range(grid, central) * (1 + 1e-9)
    pos = central.positions
    apart = np.hypot(*(pos[:, :, None, :] - pos[:, None, :, :]).transpose(3, 0, 1, 2))
    assert (apart > reach).any(axis=(1, 2)).all()          # out-of-range pairs at every step
    dist = distributed.run(grid, start, method="dijkstra", comm_range=reach, iterations=25, max_speed=0.5)
    np.testing.assert_array_equal(dist.positions, central.positions)


def test_without_the_certificate_a_window_goes_wrong_on_a_maze(monkeypatch):
    """The window certificate is what makes the local cell exact: accept every first
    window instead and the maze run departs from the centralized one."""
    grid = gridcov.load_map(MAPS / "maze.yaml")
    start = gridcov.start_positions(grid, 9, "random", seed=3)
    central = gridcov.lloyd(grid, start, method="dijkstra", iterations=10)
    exact = distributed.run(grid, start, method="dijkstra", iterations=10, min_margin=1)
    np.testing.assert_array_equal(exact.positions, central.positions)
    assert (exact.attempts > 1).any()      # small windows were refused and grown

    original = agent_module.RobotAgent._certified_region

    def accept_anything(self, labels, dist, free, r0, c0, me, outside):
        region = original(self, labels, dist, free, r0, c0, me, outside)
        return self._region_of(labels, free.shape, r0, c0, me) if region is False else region

    monkeypatch.setattr(agent_module.RobotAgent, "_certified_region", accept_anything)
    naive = distributed.run(grid, start, method="dijkstra", iterations=10, min_margin=1)
    assert not np.array_equal(naive.positions, central.positions)


@pytest.mark.parametrize("name", ["office.yaml", "u_passage.yaml", "maze.yaml"])
def test_agent_cell_matches_partition_for_random_sites(name):
    """One phase-1 computation per robot, neighbours told through real message bytes."""
    grid = gridcov.load_map(MAPS / name)
    rng = np.random.default_rng(11)
    free = np.argwhere(grid.free)
    for trial in range(3):
        n = int(rng.integers(2, 14))
        sites = grid.cell_to_world(free[rng.choice(len(free), n, replace=False)])
        sites = sites + rng.uniform(-0.4, 0.4, sites.shape) * grid.resolution
        part = geodesic_voronoi(grid, sites, method="dijkstra")
        phi = gridcov.density.uniform(grid)
        for i in range(n):
            a = agent_module.RobotAgent(i, sites[i], grid, distributed.KnownDensity(phi),
                                        agent_module.AgentSettings(min_margin=1, method="dijkstra"))
            inbox = [(j, msg.position_message(j, 0, sites[j])) for j in range(n) if j != i]
            a.phase(0, 0, [])
            _, info = a.phase(1, 0, inbox)
            region = info["region"]
            truth = np.argwhere(part.labels == i)
            got = np.empty((0, 2), dtype=np.int64) if region is None else region.cells()
            np.testing.assert_array_equal(got, truth)


def test_short_range_robots_claim_the_same_cells_but_leave_none():
    """Robots that cannot hear each other claim cells twice; with no delay, no loss and a
    timeout of 0 (no stale neighbours), every cell is still claimed by its owner,
    since a robot's cell among the sites it knows contains its cell among all sites."""
    grid = gridcov.load_map(MAPS / "office.yaml")
    start = gridcov.start_positions(grid, 10, "random", seed=4)
    with pytest.warns(GridcovWarning, match="2 of the 10 robots hear no other robot at the start"):
        run = distributed.run(grid, start, method="dijkstra", comm_range=4.0, iterations=20, max_speed=0.5, timeout=0)
    assert run.overlap_fraction.max() > 0.01
    assert (run.gap_fraction == 0).all()


def test_short_range_costs_more():
    grid = gridcov.load_map(MAPS / "office.yaml")
    start = gridcov.start_positions(grid, 10, "random", seed=4)
    full = distributed.run(grid, start, method="dijkstra", iterations=60, max_speed=0.5)
    with pytest.warns(GridcovWarning, match="hear no other robot at the start"):
        short = distributed.run(grid, start, method="dijkstra", comm_range=3.0, iterations=60, max_speed=0.5)
    assert short.costs[-1] > 1.05 * full.costs[-1]      # measured: 1.67x at 4 m, 5x at 2 m


# -- messages and medium --------------------------------------------------------------------------
def test_region_round_trip_and_sizes():
    rng = np.random.default_rng(0)
    for _ in range(100):
        mask = rng.random((int(rng.integers(1, 30)), int(rng.integers(1, 30)))) < 0.7
        region = msg.trimmed(mask, 17, 4)
        back = msg.decode(msg.cell_message(2, 5, (1.0, 2.0), 0.5, 3, region)).region
        if region is None:
            assert back is None
            continue
        assert (back.row, back.col) == (region.row, region.col)
        np.testing.assert_array_equal(back.mask, region.mask)
        np.testing.assert_array_equal(back.cells(), np.argwhere(mask) + [17, 4])
    assert len(msg.position_message(1, 2, (0.5, 0.5))) == 29
    square = msg.Region(0, 0, np.ones((10, 10), bool))      # one run per row: 6 bytes each
    assert len(msg.cell_message(1, 2, (0.5, 0.5), 1.0, 100, square)) == 29 + 12 + 21 + 60


def test_region_intersection_matches_sets():
    rng = np.random.default_rng(1)
    for _ in range(50):
        a = msg.trimmed(rng.random((8, 9)) < 0.5, int(rng.integers(0, 5)), int(rng.integers(0, 5)))
        b = msg.trimmed(rng.random((7, 6)) < 0.5, int(rng.integers(0, 5)), int(rng.integers(0, 5)))
        if a is None or b is None:
            continue
        both = a.intersect(b)
        want = {tuple(c) for c in a.cells()} & {tuple(c) for c in b.cells()}
        got = set() if both is None else {tuple(c) for c in both.cells()}
        assert got == want


def test_loss_and_delay_are_as_configured():
    grid = gridcov.synthetic.empty_square(6.0, 0.1)
    start = gridcov.start_positions(grid, 8, "random", seed=2)
    run = distributed.run(grid, start, method="dijkstra", iterations=12, loss=0.3, delay=(1, 2), seed=5, record=True, tol=0.0)
    m = run.messages
    copies = m["received_messages"].sum() + m["lost"].sum()
    # binomial: 30 % of the copies lost, within 5 standard deviations
    rate = m["lost"].sum() / copies
    assert abs(rate - 0.3) < 5 * math.sqrt(0.3 * 0.7 / copies)
    waits = [d.delivered[0] - d.sent[0] for d in run.deliveries.values()]
    assert set(waits) == {1, 2}
    assert all(d.delivered[1] == d.sent[1] + 1 for d in run.deliveries.values())
    assert m["received_bytes"].sum() == sum(len(d.payload) for d in run.deliveries.values())


def test_line_of_sight_blocks_through_walls():
    # two robots either side of the U's inner wall: close, but no line of sight
    grid = gridcov.load_map(MAPS / "u_passage.yaml")
    start = [[3.0, 2.0], [7.0, 2.0]]
    assert not gridcov.distributed.Medium(grid, 2, link="line_of_sight").hears(
        0, np.array(start), np.ones(2, bool)).size
    with pytest.warns(GridcovWarning, match=r"\(line_of_sight\), 2 of the 2 robots hear no other robot"):
        run = distributed.run(grid, start, method="dijkstra", iterations=1, link="line_of_sight")
    assert run.messages["received_messages"].sum() == 0
    assert (run.overlap_fraction > 0.9).all()       # each claims the whole U, not hearing the other
    open_air = distributed.run(grid, start, method="dijkstra", iterations=1)
    assert open_air.messages["received_messages"].sum() > 0
    assert (open_air.overlap_fraction == 0).all()


def test_robots_only_used_what_was_delivered_to_them():
    grid = gridcov.load_map(MAPS / "office.yaml")
    start = gridcov.start_positions(grid, 8, "random", seed=6)
    run = distributed.run(grid, start, method="dijkstra", iterations=15, max_speed=0.5, loss=0.2, delay=(0, 1), comm_range=6.0,
                          knowledge="sensed", sensing_radius=1.0, record=True, seed=3)
    used = sum(len(v) for v in run.provenance.values())
    kinds = {rec[2] for v in run.provenance.values() for rec in v}
    assert used > 500 and kinds == {"position", "cell", "handover"}
    assert distributed.verify_provenance(run) == []
    # nothing was delivered to a robot out of range of its sender at sending time
    for d in run.deliveries.values():
        pos = run.positions[d.sent[0]]
        assert np.hypot(*(pos[d.sender] - pos[d.recipient])) <= 6.0
    # and the check does catch a robot using what was meant for another
    robot, records = next((r, v) for r, v in run.provenance.items() if v)
    foreign = next(d for d in run.deliveries.values() if d.recipient != robot)
    step, phase, datum, sender, _, value = records[0]
    run.provenance[robot][0] = (step, phase, datum, sender, foreign.delivery, value)
    assert any(f"delivered to robot {foreign.recipient}" in v for v in distributed.verify_provenance(run))


# -- knowledge ------------------------------------------------------------------------------------
def test_sensed_knowledge_spreads_and_coverage_improves():
    grid = gridcov.load_map(MAPS / "office.yaml")
    phi = gridcov.density.gaussian_mixture(grid, [[5.0, 5.0], [15.0, 8.0]], sigma=2.0, baseline=0.05)
    start = gridcov.start_positions(grid, 10, "random", seed=4)
    kw = dict(density=phi, iterations=150, max_speed=0.5, method="dijkstra")
    clairvoyant = distributed.run(grid, start, **kw)
    sensed = distributed.run(grid, start, knowledge="sensed", sensing_radius=1.0, **kw)
    known = sensed.known_fraction.mean(axis=1)
    assert (np.diff(known) >= 0).all() and known[-1] > 2 * known[0]
    assert sensed.costs[-1] < 0.5 * sensed.costs[0]
    assert sensed.costs[-1] < 1.03 * clairvoyant.costs[-1]            # measured 1.0067


def test_each_robot_senses_to_its_own_radius():
    """Per-robot radii: after the first step each robot knows the disc of its own radius
    around its start (the sensor's cells, counted apart), and wrong counts are refused."""
    grid = gridcov.load_map(MAPS / "office.yaml")
    start = gridcov.start_positions(grid, 3, "random", seed=2)
    radii = [0.5, 2.0, 1.0]
    run = distributed.run(grid, start, method="dijkstra", knowledge="sensed", sensing_radius=radii, iterations=1, max_speed=0.5)
    for i, radius in enumerate(radii):
        disc = distributed.Sensor(grid, gridcov.density.uniform(grid), radius).read(start[i])[0]
        assert run.known_fraction[0, i] == len(disc) / grid.free_count
    same = distributed.run(grid, start, method="dijkstra", knowledge="sensed", sensing_radius=[1.0] * 3, iterations=3, max_speed=0.5)
    alike = distributed.run(grid, start, method="dijkstra", knowledge="sensed", sensing_radius=1.0, iterations=3, max_speed=0.5)
    assert same.positions.tobytes() == alike.positions.tobytes()
    with pytest.raises(InputError, match=r"^sensing_radius: expected one radius per robot \(3\), got 2$"):
        distributed.run(grid, start, method="dijkstra", knowledge="sensed", sensing_radius=[1.0, 2.0])
    with pytest.raises(InputError, match=r"^sensing_radius: expected radii > 0 in metres, got -1"):
        distributed.run(grid, start, method="dijkstra", knowledge="sensed", sensing_radius=[1.0, -1.0, 2.0])


def test_handover_carries_knowledge():
    """Knowledge a robot never sensed itself arrives only with handovers: at the end some
    robots know phi on more cells than their own sensing gave them (discs of the radius
    around every position they sensed from), never fewer, and never more than their own
    plus what they were handed."""
    grid = gridcov.load_map(MAPS / "office.yaml")
    start = gridcov.start_positions(grid, 6, "random", seed=2)
    radius = 1.5      # 0.5 m: the robots never sense where a neighbour's cell will be, nothing to hand
    run = distributed.run(grid, start, method="dijkstra", knowledge="sensed", sensing_radius=radius, iterations=30,
                          max_speed=0.5, record=True)
    sensor = distributed.Sensor(grid, gridcov.density.uniform(grid), radius)
    gained = []
    for i in range(len(start)):
        own = set()
        for t in range(run.steps):            # a robot senses where it stands as a step begins
            rows, cols, _ = sensor.read(run.positions[t, i])
            own.update(zip(rows.tolist(), cols.tolist()))
        known = int(round(run.known_fraction[-1, i] * grid.free_count))
        handed = sum(rec[5] for rec in run.provenance[i] if rec[2] == "handover")
        assert len(own) <= known <= len(own) + handed
        gained.append(known - len(own))
    assert max(gained) > 0, gained       # measured: 326 and 75 cells for two of the six


# -- input errors ---------------------------------------------------------------------------------
@pytest.mark.parametrize("kwargs,text", [
    (dict(comm_range=-1.0), "comm_range"),
    (dict(link="radio"), "link"),
    (dict(loss=1.0), "loss"),
    (dict(knowledge="sensed"), "sensing_radius"),
    (dict(knowledge="psychic"), "knowledge"),
    (dict(faults={7: 3}), "faults"),
    (dict(faults={0: 1, 1: 1}), "survive"),
    (dict(delay=2, timeout=1), "timeout"),
    (dict(delay=(3, 1)), "delay"),
])
def test_bad_input_is_named(kwargs, text):
    grid = gridcov.synthetic.empty_square(2.0, 0.1)
    with pytest.raises(InputError, match=text):
        distributed.run(grid, [[0.5, 0.5], [1.5, 1.5]], iterations=2, **kwargs)
