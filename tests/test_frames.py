"""The fast renderer against pictures rebuilt another way: a cell-by-cell colour lookup, the
heat map's colour from matplotlib's colormap, obstacle cover counted cell by cell, markers
at the pixel their world position gives (and where matplotlib's own axes put that point),
the colouring checked on the label image itself."""

import matplotlib
import numpy as np
import pytest
from skimage.color import deltaE_ciede2000, rgb2lab

import gridcov
from gridcov import GridMap, frames, marks, palette, render

from conftest import cell_lookup


COLOURS = np.array([(200, 120, 90), (90, 200, 140), (120, 140, 230)], np.uint8)


def bare(grid, n, **kw):
    """A renderer whose picture is exactly the panel."""
    return frames.FrameRenderer(grid, n, axes=False, legend=False, titles=False, **kw)


def full_view(grid):
    return grid.extent


@pytest.mark.parametrize("scale", [1, 3])
def test_panel_is_the_cell_lookup(speck_world, scale):
    grid, part = speck_world
    r = bare(grid, 3, pixels_per_cell=scale, view=full_view(grid))
    pixels = r.draw(part.labels, colours=COLOURS)
    expected = np.repeat(np.repeat(cell_lookup(grid.free, part.labels, COLOURS), scale, 0), scale, 1)
    assert pixels.shape == expected.shape
    np.testing.assert_array_equal(pixels, expected)


def test_default_view_crops_to_the_free_cells_and_a_margin():
    free = np.zeros((40, 50), bool)
    free[10:20, 5:30] = True
    grid = GridMap(free, 0.5, (1.0, 2.0))
    r = bare(grid, 1, pixels_per_cell=1)
    assert r.box == (6, 24, 1, 34)
    assert r.view == (1.0 + 1 * 0.5, 1.0 + 34 * 0.5, 2.0 + (40 - 24) * 0.5, 2.0 + (40 - 6) * 0.5)
    assert r.view == render.free_view(grid)


def test_smaller_picture_shows_free_space_and_covers_walls_by_their_share(speck_world):
    """Two cells a pixel: a pixel over four free cells shows the cell under its centre;
    over four obstacle cells it is the obstacle colour; over a mix it lies between the
    obstacle colour and the colour of one of its free cells, at the obstacle share."""
    grid, part = speck_world
    free = grid.free[:22, :36]
    r = bare(grid, 3, pixels_per_cell=0.5, view=(-3.0, -3.0 + 36 * 0.25, 1.5 + 0.25, 1.5 + 23 * 0.25))
    pixels = r.draw(part.labels, colours=COLOURS).astype(float)
    assert pixels.shape == (11, 18, 3)
    cell = cell_lookup(grid.free, part.labels, COLOURS).astype(float)
    obstacle = np.array(render.OBSTACLE_RGB, float)
    for i in range(11):
        for j in range(18):
            block = free[2 * i:2 * i + 2, 2 * j:2 * j + 2]
            share = 1 - block.mean()
            if share == 0:
                np.testing.assert_array_equal(pixels[i, j], cell[2 * i + 1, 2 * j + 1])
            elif share == 1:
                np.testing.assert_array_equal(pixels[i, j], obstacle)
            else:
                candidates = [cell[2 * i + a, 2 * j + b] for a in (0, 1) for b in (0, 1) if block[a, b]]
                errors = [np.abs(obstacle * share + c * (1 - share) - pixels[i, j]).max() for c in candidates]
                assert min(errors) <= 1.0


def test_density_is_a_heat_map_under_translucent_cells(speck_world):
    grid, part = speck_world
    x, y = np.meshgrid(*grid.cell_centres())
    phi = np.exp(-((x - 2.0) ** 2 + (y - 4.0) ** 2) / 4.0)
    alpha = 0.6
    r = bare(grid, 3, pixels_per_cell=2, view=full_view(grid), density=phi, cell_alpha=alpha)
    assert r.show_density and r.density_range == (0.0, float(phi[grid.free].max()))
    pixels = r.draw(part.labels, colours=COLOURS)[::2, ::2].astype(float)
    cmap = matplotlib.colormaps[palette.DENSITY_CMAP]
    for (rr, cc) in [(2, 2), (20, 5), (12, 25), (8, 8), (22, 36)]:
        heat = np.array(cmap(phi[rr, cc] / phi[grid.free].max())[:3]) * 255
        expected = alpha * COLOURS[part.labels[rr, cc]] + (1 - alpha) * heat
        assert np.abs(pixels[rr, cc] - expected).max() <= 2.5, (rr, cc)
    unreachable = (part.labels < 0) & grid.free
    assert (pixels[unreachable] == render.UNREACHABLE_RGB).all()
    assert (pixels[~grid.free] == render.OBSTACLE_RGB).all()


def test_uniform_density_is_not_drawn(speck_world):
    grid, _ = speck_world
    assert not bare(grid, 3, density=np.full(grid.shape, 0.7)).show_density
    assert bare(grid, 3, density=np.full(grid.shape, 0.7), show_density=True).show_density


def changed_centre(a, b):
    changed = np.argwhere((a != b).any(axis=2))
    return changed.mean(axis=0) + 0.5, np.ptp(changed, axis=0)


def expected_pixel(grid, xy, scale, box=None):
    r0, _, c0, _ = (0, 0, 0, 0) if box is None else box
    h = grid.shape[0]
    col = ((xy[0] - grid.origin[0]) / grid.resolution - c0) * scale
    row = ((h - (xy[1] - grid.origin[1]) / grid.resolution) - r0) * scale
    return np.array([row, col])


@pytest.mark.parametrize("what", ["positions", "goals", "starts"])
def test_markers_land_where_their_world_position_says(speck_world, what):
    """Row 0 is the top of the map; x grows to the right, y upward."""
    grid, part = speck_world
    scale = 8
    r = bare(grid, 3, pixels_per_cell=scale, view=full_view(grid), numbers=False)
    background = r.draw(part.labels, colours=COLOURS)
    for xy in ([-2.3, 6.4], [5.6, 2.1]):
        pixels = r.draw(part.labels, colours=COLOURS, **{what: [xy]})
        centre, spread = changed_centre(pixels, background)
        assert np.hypot(*(centre - expected_pixel(grid, xy, scale))) < 0.75
        assert spread.max() < 3 * scale                 # one mark, not scattered ones


@pytest.mark.parametrize("scale", [dict(pixels_per_cell=10), dict(long_side_px=611), dict(long_side_px=75)])
def test_markers_agree_with_the_axes_matplotlib_draws(speck_world, scale):
    """On a sheet with axes, a robot at (x, y) lands where matplotlib's own transform of
    the chrome's axes puts (x, y), at whole and fractional pixels per cell: the ticks read true."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    grid, part = speck_world
    r = frames.FrameRenderer(grid, 3, numbers=False, view=full_view(grid), **scale)
    height, width = r.size
    p = r.panels[0]
    fig = Figure(figsize=(width / r.dpi, height / r.dpi), dpi=r.dpi)
    FigureCanvasAgg(fig)
    ax = fig.add_axes((p.left / width, (height - p.top - p.height) / height, p.width / width, p.height / height))
    ax.set_xlim(p.view[0], p.view[1])
    ax.set_ylim(p.view[2], p.view[3])
    background = r.draw(part.labels, colours=COLOURS)
    for xy in ([-2.3, 6.4], [5.6, 2.1], [0.0, 3.0]):
        centre, _ = changed_centre(r.draw(part.labels, colours=COLOURS, positions=[xy]), background)
        x_disp, y_disp = ax.transData.transform(xy)
        assert np.hypot(centre[0] - (height - y_disp), centre[1] - x_disp) < 0.75


def test_robot_numbers_are_drawn_beside_each_robot(speck_world):
    grid, part = speck_world
    scale = 10
    positions = grid.cell_to_world([[3, 4], [19, 8], [11, 27]])
    off = bare(grid, 3, pixels_per_cell=scale, view=full_view(grid), numbers=False)
    on = bare(grid, 3, pixels_per_cell=scale, view=full_view(grid), numbers=True)
    dots = off.draw(part.labels, colours=COLOURS, positions=positions)
    numbered = on.draw(part.labels, colours=COLOURS, positions=positions)
    diff = (dots != numbered).any(axis=2)
    for xy in positions:
        row, col = expected_pixel(grid, xy, scale)
        up_right = diff[max(0, int(row) - 30):int(row), int(col):int(col) + 30]
        assert up_right.sum() > 10                      # glyphs of its number there
    assert frames.FrameRenderer(grid, frames.NUMBERS_UP_TO).numbers
    assert not frames.FrameRenderer(grid, frames.NUMBERS_UP_TO + 1).numbers


def test_trails_contrast_with_the_ground_below(speck_world):
    """A trail across a dark and a light cell is light on the dark one, dark on the light one."""
    grid, part = speck_world
    scale = 6
    colours = np.array([(30, 30, 60), (245, 240, 200), (120, 140, 230)], np.uint8)
    r = bare(grid, 3, pixels_per_cell=scale, view=full_view(grid))
    ground = r.draw(part.labels, colours=colours).astype(int)
    a, b = grid.cell_to_world([[2, 1]])[0], grid.cell_to_world([[21, 1]])[0]   # cell 0 down to cell 1
    pixels = r.draw(part.labels, colours=colours, trails=[np.stack([a, b])]).astype(int)
    changed = (pixels != ground).any(axis=2)
    up = np.repeat(np.repeat(part.labels, scale, 0), scale, 1)
    on_dark, on_light = changed & (up == 0), changed & (up == 1)
    assert on_dark.sum() > 20 and on_light.sum() > 20
    assert (pixels[on_dark].sum(axis=1) > ground[on_dark].sum(axis=1)).all()
    assert (pixels[on_light].sum(axis=1) < ground[on_light].sum(axis=1)).all()


def test_trails_stay_on_their_segment(speck_world):
    grid, part = speck_world
    scale = 6
    r = bare(grid, 3, pixels_per_cell=scale, view=full_view(grid))
    background = r.draw(part.labels, colours=COLOURS)
    a, b = np.array([-2.5, 3.0]), np.array([5.5, 6.5])
    pixels = r.draw(part.labels, colours=COLOURS, trails=[np.stack([a, b]), np.empty((0, 2)), np.empty((0, 2))])
    changed = np.argwhere((pixels != background).any(axis=2)) + 0.5
    pa, pb = expected_pixel(grid, a, scale), expected_pixel(grid, b, scale)
    d = pb - pa
    s = np.clip(((changed - pa) @ d) / (d @ d), 0, 1)
    dist = np.hypot(*(changed - (pa + s[:, None] * d)).T)
    assert len(changed) > np.hypot(*d)          # the line is drawn along its length
    assert dist.max() < 3.0                     # and nowhere else


def test_old_trail_fades_to_its_floor(speck_world):
    grid, part = speck_world
    scale = 6
    fade = 10
    r = bare(grid, 3, pixels_per_cell=scale, view=full_view(grid), trail_fade_steps=fade)
    light = np.full((3, 3), 235, np.uint8)
    ground = r.draw(part.labels, colours=light).astype(float)
    start = grid.cell_to_world([[20, 2], [20, 5], [10, 30]])
    trails = marks.Trails(start)
    old = grid.cell_to_world([[20, 16]])[0]
    trails.add([np.stack([start[0], old]), start[1:2], start[2:3]])      # step 1: robot 0 goes right
    for _ in range(fade + 4):
        trails.add([old[None], start[1:2], start[2:3]])                  # then stands still
    new = grid.cell_to_world([[12, 16]])[0]
    trails.add([np.stack([old, new]), start[1:2], start[2:3]])           # the last step: up
    pixels = r.draw(part.labels, colours=light, trails=trails).astype(float)
    darkening = (ground - pixels).sum(axis=2)
    rows_old = slice(20 * scale + 1, 21 * scale - 1)
    old_line = darkening[rows_old, 4 * scale:15 * scale].max(axis=0)
    new_line = darkening[13 * scale:19 * scale, 16 * scale:17 * scale].max(axis=1)
    ratio = np.median(old_line) / np.median(new_line)
    assert abs(ratio - marks.trail_alpha(fade + 5, fade)) < 0.05
    assert marks.trail_alpha(0, fade) == 1.0 and marks.trail_alpha(10 * fade, fade) == pytest.approx(0.15)


def test_trails_record_every_point_with_its_step():
    start = np.array([[0.0, 0.0], [5.0, 5.0]])
    trails = marks.Trails(start)
    trails.add([np.array([[0, 0], [1, 0], [1, 1]]), np.array([[5, 5]])])
    trails.add(positions=[[2.0, 1.0], [5.0, 6.0]])
    pts, reached, robot = trails.joined()
    np.testing.assert_array_equal(pts, [[0, 0], [1, 0], [1, 1], [2, 1], [5, 5], [5, 6]])
    np.testing.assert_array_equal(reached, [0, 1, 1, 2, 0, 2])
    np.testing.assert_array_equal(robot, [0, 0, 0, 0, 1, 1])
    for _ in range(100):                          # the buffers grow
        trails.add(positions=[[3.0, 1.0], [5.0, 7.0]])
    assert len(trails.arrays()[0][0]) == 104


# -- colouring ----------------------------------------------------------------------------------
def test_palette_colours_are_unlike_each_other_and_the_map():
    lab = rgb2lab(palette.CELL_PALETTE[None].astype(float) / 255)[0]
    k = len(lab)
    d = np.array([[deltaE_ciede2000(lab[i], lab[j]) for j in range(k)] for i in range(k)])
    assert d[~np.eye(k, dtype=bool)].min() > 16.5
    others = rgb2lab(np.array([[render.OBSTACLE_RGB, render.UNREACHABLE_RGB, render.DROPPED_RGB]], float) / 255)[0]
    assert min(deltaE_ciede2000(a, b) for a in lab for b in others) > 15


def test_colouring_gives_touching_cells_different_colours_and_keeps_them():
    """Over a Lloyd run of 60 robots on the office map: on the label image itself, any two
    cells that touch differ in colour, in every frame; a robot's colour changes only when
    a neighbour of lower index took it."""
    grid = gridcov.synthetic.office()
    team = gridcov.Coverage(grid, gridcov.start_positions(grid, 60, seed=3), max_speed=1.0)
    colouring = palette.CellColouring()
    previous = None
    changes = 0
    for _ in range(12):
        part = team.step().partition
        colours = colouring.update(60, part.neighbors)
        labels = part.labels
        for a, b in ((labels[:, :-1], labels[:, 1:]), (labels[:-1], labels[1:])):
            touching = (a != b) & (a >= 0) & (b >= 0)
            assert touching.any()
            assert (colours[a[touching]] != colours[b[touching]]).all()
        if previous is not None:
            pairs = {tuple(p) for p in part.neighbors.tolist()}
            for i in np.flatnonzero(colours != previous):
                assert any((j, i) in pairs and colours[j] == previous[i] for j in range(i)), i
                changes += 1
        previous = colours.copy()
    assert changes == colouring.changes
    assert changes < 60                     # most robots keep their colour for the whole run


def test_colouring_grows_the_palette_for_a_clique():
    n = len(palette.CELL_PALETTE) + 3
    pairs = np.array([(i, j) for i in range(n) for j in range(i + 1, n)])
    colours = palette.CellColouring().update(n, pairs)
    assert len(set(colours.tolist())) == n


def test_neighbors_of_a_label_image_are_the_partitions(speck_world):
    grid, part = speck_world
    np.testing.assert_array_equal(palette.neighbors_of(part.labels, 3), part.neighbors)


# -- the sheet ----------------------------------------------------------------------------------
def test_sheet_keeps_the_chrome_outside_its_panels(speck_world):
    grid, part = speck_world
    r = frames.FrameRenderer(grid, 3, panels=2, columns=2, pixels_per_cell=4, density=None)
    sheet = r.blank()
    chrome = r.chrome().copy()
    r.paint(sheet, part.labels, colours=COLOURS, panel=1, title="second")
    p = r.panels[1]
    inside = np.zeros(sheet.shape[:2], bool)
    inside[p.top - 1:p.top + p.height + 1, p.left - 1:p.left + p.width + 1] = True     # panel and frame
    inside[p.title_top:p.top, p.left:p.left + p.width] = True                            # its title
    assert (sheet[~inside] == chrome[~inside]).all()
    np.testing.assert_array_equal(sheet[p.top:p.top + p.height, p.left:p.left + p.width],
                                  bare(grid, 3, pixels_per_cell=4).draw(part.labels, colours=COLOURS))
    q = r.panels[0]
    assert (sheet[q.top:q.top + q.height, q.left:q.left + q.width] ==
            chrome[q.top:q.top + q.height, q.left:q.left + q.width]).all()         # panel 0 not drawn


def test_legend_and_colour_bar_are_in_the_side_strip(speck_world):
    grid, part = speck_world
    x, _ = np.meshgrid(*grid.cell_centres())
    with_bar = frames.FrameRenderer(grid, 3, density=x - x.min() + 1)
    without = frames.FrameRenderer(grid, 3)
    for r in (with_bar, without):
        side = r.chrome()[:, r.side_left:]
        assert (side < 250).any()                         # something is drawn there
    ink = lambda r: (r.chrome()[:, r.side_left:] < 128).sum()
    assert ink(with_bar) > ink(without)                   # the colour bar
    dropped = np.zeros(grid.shape, bool)
    dropped[0:4, 30:37] = True
    with_dropped = frames.FrameRenderer(grid, 3, dropped=dropped)
    assert [h.get_label() for h in with_dropped.legend_handles()] == [
        "robot (number)", "goal (centroid)", "start", "trail", "unreachable", "obstacle", "dropped component"]
    assert [h.get_label() for h in frames.FrameRenderer(grid, 3, marks=("robot", "goal")).legend_handles()] == [
        "robot (number)", "goal (centroid)", "unreachable", "obstacle"]


def test_dropped_components_get_their_own_shade(speck_world):
    grid, part = speck_world
    dropped = np.zeros(grid.shape, bool)
    dropped[5:18, 12:15] = True           # the wall, as if it had been free and was cut off
    r = bare(grid, 3, pixels_per_cell=1, view=full_view(grid), dropped=dropped)
    pixels = r.draw(part.labels, colours=COLOURS)
    assert (pixels[dropped] == render.DROPPED_RGB).all()
    assert (pixels[~grid.free & ~dropped] == render.OBSTACLE_RGB).all()


def test_long_titles_are_cut_to_fit(speck_world):
    grid, part = speck_world
    r = frames.FrameRenderer(grid, 3, pixels_per_cell=2, panels=2)
    sheet = r.blank()
    p, q = r.panels
    r.paint(sheet, part.labels, colours=COLOURS, title="x" * 400, panel=0)
    strip = (slice(p.title_top, p.top - 1), slice(p.left + p.width + 1, q.left))    # above the frame, beside
    assert (sheet[strip] == r.chrome()[strip]).all()
    assert (sheet[p.title_top:p.top - 1, p.left:p.left + p.width] != 255).any()     # and a title is there


def test_robot_scale_sizes_each_dot(speck_world):
    grid, part = speck_world
    positions = grid.cell_to_world([[3, 4], [19, 8]])
    r = bare(grid, 2, pixels_per_cell=8, view=full_view(grid), numbers=False, robot_scale=[1.0, 2.0])
    ground = r.draw(part.labels, colours=COLOURS)
    areas = [((r.draw(part.labels, colours=COLOURS, positions=positions[k:k + 1] if k == 0 else
                       np.vstack([[np.nan, np.nan], positions[1]])) != ground).any(axis=2)).sum() for k in (0, 1)]
    assert 3.2 < areas[1] / areas[0] < 4.8                  # twice the radius, about four times the area
    with pytest.raises(gridcov.InputError, match="robot_scale: expected 2 positive numbers"):
        bare(grid, 2, robot_scale=[1.0, -1.0])


def test_set_density_redraws_the_heat_on_the_same_scale(speck_world):
    grid, part = speck_world
    x, y = np.meshgrid(*grid.cell_centres())
    first = np.exp(-((x + 2) ** 2 + (y - 3) ** 2))
    r = bare(grid, 3, pixels_per_cell=1, view=full_view(grid), density=first)
    before = r.draw(part.labels, colours=COLOURS)
    moved = np.exp(-((x - 4) ** 2 + (y - 6) ** 2))
    r.set_density(moved)
    after = r.draw(part.labels, colours=COLOURS)
    expected = bare(grid, 3, pixels_per_cell=1, view=full_view(grid), density=moved,
                    density_range=r.density_range).draw(part.labels, colours=COLOURS)
    np.testing.assert_array_equal(after, expected)
    assert (after != before).any()
