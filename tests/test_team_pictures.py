"""Pictures of robots that differ and densities that move: the density as it is at each
drawn state (gridcov run and its redraw), robot markers by kind, and each robot's mass
share against its target (shares.png)."""

from __future__ import annotations

import numpy as np
import pytest

import gridcov
from gridcov import InputError, frames, render, run_pictures
from gridcov.runner import render_run, run_scenario
from gridcov.runner.inputs import prepare
from gridcov.scenario import Scenario

from conftest import MAPS, picture


def hotspot_scenario(**output):
    return Scenario.from_dict({
        "map": {"path": str(MAPS / "office.yaml")},
        "density": {"kind": "moving_gaussian", "paths": [[[2.0, 2.0], [18.0, 2.0]]], "sigma": 1.5, "speed": 2.0,
                    "baseline": 0.01},
        "robots": {"count": 3, "seed": 2}, "motion": {"iterations": 6, "max_speed": 1.0},
        "output": {"animation": False, "snapshots": [0, 5], "dpi": 50, **output}}, source="hotspot.toml")


def test_a_moving_density_is_drawn_as_it_is_at_each_snapshot(tmp_path, monkeypatch):
    """gridcov run and gridcov render draw each snapshot over the density of its own time."""
    heats = []
    original = run_pictures.RunPictures._snapshot

    def spy(self, time_s, *args):
        heats.append((time_s, self.still, self.still._heat.copy()))
        return original(self, time_s, *args)

    monkeypatch.setattr(run_pictures.RunPictures, "_snapshot", spy)
    scenario = hotspot_scenario()
    run_scenario(scenario, tmp_path / "run")
    render_run(tmp_path / "run", tmp_path / "again")
    inputs = prepare(scenario)
    assert [t for t, _, _ in heats] == [0.0, 5.0] * 2
    for time_s, still, heat in heats:
        want = frames.FrameRenderer(inputs.grid, 3, density=inputs.field_at(time_s), show_density=True,
                                    pixels_per_cell=still.pixels_per_cell, dpi=50,
                                    density_range=still.density_range)
        np.testing.assert_array_equal(heat, want._heat)
    assert not np.array_equal(heats[0][2], heats[1][2])        # the hotspot moved


def test_a_density_uniform_at_first_is_still_drawn_when_it_moves(tmp_path):
    grid = gridcov.synthetic.office(resolution=0.1)
    flat = np.where(grid.free, 1.0, 0.0)
    pics = run_pictures.RunPictures(tmp_path, grid, gridcov.start_positions(grid, 2, seed=1), name="m",
                                    density=flat, show_density=True, threaded=False, animation=False)
    assert pics.still.show_density
    plain = run_pictures.RunPictures(tmp_path, grid, gridcov.start_positions(grid, 2, seed=1), name="m",
                                     density=flat, threaded=False, animation=False)
    assert not plain.still.show_density


def test_robots_of_unlike_kinds_get_unlike_markers():
    grid = gridcov.synthetic.office(resolution=0.1)
    at = np.array([[3.0, 3.0], [10.0, 8.0], [16.0, 3.0]])
    labels = gridcov.geodesic_voronoi(grid, at).labels
    options = dict(long_side_px=300, dpi=60, numbers=False)
    alike = frames.FrameRenderer(grid, 3, **options).draw(labels, positions=at)
    unlike = frames.FrameRenderer(grid, 3, kinds=["scout", "cart", "scout"], **options)
    drawn = unlike.draw(labels, positions=at)
    p = unlike.panels[0]
    panel = (slice(p.top, p.top + p.height), slice(p.left, p.left + p.width))   # not the legend
    changed = np.argwhere((drawn[panel] != alike[panel]).any(axis=2))
    assert len(changed) > 0
    where = p.to_pixels(at)          # (col, row) of each robot's centre on the panel
    near = [np.hypot(*(changed[:, ::-1] - where[i]).T).min() for i in range(3)]
    assert near[1] < 2 * unlike.dot_r and min(near[0], near[2]) > 10 * unlike.dot_r
    labels = [h.get_label() for h in unlike.legend_handles()]
    assert labels[:2] == ["robot: scout", "robot: cart"]
    assert [h.get_marker() for h in unlike.legend_handles()[:2]] == ["o", "s"]
    assert frames.FrameRenderer(grid, 3, kinds=["a", "a", "a"], **options).kind_names is None


@pytest.mark.parametrize("kinds", [["a"], "abc", [1, 2, 3]])
def test_bad_kinds_are_answered_in_one_line(kinds):
    grid = gridcov.synthetic.office(resolution=0.1)
    with pytest.raises(InputError, match=r"^kinds: expected 3 names \(one per robot\), got ") as info:
        frames.FrameRenderer(grid, 3, kinds=kinds)
    assert "\n" not in str(info.value)


def test_the_shares_plot_shows_each_share_against_its_target():
    shares = np.array([[0.5, 0.3, 0.2], [0.45, 0.3, 0.25], [0.4, 0.4, 0.2], [0.401, 0.399, 0.2]])
    targets = np.array([0.4, 0.4, 0.2])
    fig = render.shares_figure(np.arange(4) * 0.5, shares, targets, names=["big", "big", "small"], balanced_step=3)
    errors, bars = fig.axes
    lines = [line for line in errors.get_lines() if len(line.get_xdata()) == 4]
    assert len(lines) == 3
    for i, line in enumerate(lines):
        np.testing.assert_allclose(line.get_xdata(), [0, 0.5, 1.0, 1.5])
        np.testing.assert_allclose(line.get_ydata(), 100 * (shares[:, i] / targets[i] - 1))
    np.testing.assert_allclose([p.get_height() for p in bars.patches], 100 * shares[-1])
    colours = [p.get_facecolor() for p in bars.patches]
    assert colours[0] == colours[1] != colours[2]
    ticks = next(line for line in bars.get_lines() if line.get_marker() == "_")
    np.testing.assert_allclose(ticks.get_ydata(), 100 * targets)


def test_a_balanced_run_draws_its_shares_and_kinds(tmp_path):
    scenario = Scenario.from_dict({
        "map": {"path": str(MAPS / "office.yaml")},
        "robots": {"start": "random", "seed": 1, "cells": "power", "balance": True,
                   "team": [{"name": "scout", "count": 2, "max_speed": 2.0}, {"name": "cart", "count": 2}]},
        "motion": {"iterations": 8, "max_speed": 1.0},
        "output": {"animation": False, "snapshots": [], "dpi": 50}}, source="team.toml")
    result = run_scenario(scenario, tmp_path / "run")
    assert "shares.png" in result.summary["files"] and "shares.csv" in result.summary["files"]
    assert picture(tmp_path / "run" / "shares.png").shape[2] == 3
    pics = run_pictures.RunPictures(tmp_path / "p", prepare(scenario).grid, result.coverage.positions[0],
                                    name="t", kinds=scenario.team_arrays()["names"], threaded=False,
                                    animation=False)
    assert pics.still.kind_names == ["scout", "cart"]
    plain = run_scenario(hotspot_scenario(snapshots=[]), tmp_path / "plain")
    assert "shares.png" not in plain.summary["files"]
