"""The renderer against pictures rebuilt from the labels another way: a cell-by-cell colour
lookup, and the geometry of where a robot at (x, y) must land in the image."""

import numpy as np
import pytest
from PIL import Image

import gridcov
from gridcov import GridMap, render


@pytest.fixture(scope="module")
def world():
    """A 23 x 37 map with an obstacle, a free speck no site can reach, an odd origin and
    resolution, and a partition of it by three sites."""
    free = np.ones((23, 37), bool)
    free[5:18, 12:15] = False
    free[0:4, 30:37] = False
    free[1:3, 32:35] = True           # a speck inside the obstacle: unreachable
    grid = GridMap(free, 0.25, (-3.0, 1.5))
    sites = grid.cell_to_world([[2, 2], [20, 5], [10, 30]])
    return grid, gridcov.geodesic_voronoi(grid, sites)


def lookup(free, labels, colors):
    """The expected picture, one cell at a time."""
    h, w = labels.shape
    out = np.zeros((h, w, 3), np.uint8)
    for r in range(h):
        for c in range(w):
            if not free[r, c]:
                out[r, c] = render.OBSTACLE_RGB
            elif labels[r, c] < 0:
                out[r, c] = render.UNREACHABLE_RGB
            else:
                out[r, c] = colors[labels[r, c]]
    return out


def test_cell_colors_are_distinct_and_stable():
    colors = render.cell_colors(120)
    assert colors.shape == (120, 3) and colors.dtype == np.uint8
    assert len(np.unique(colors, axis=0)) == 120
    np.testing.assert_array_equal(render.cell_colors(5), colors[:5])   # a team's colours do not depend on its size
    dark = [render.OBSTACLE_RGB, render.UNREACHABLE_RGB]
    assert not any((colors == d).all(axis=1).any() for d in dark)


def test_label_image_is_the_cell_lookup(world):
    grid, part = world
    assert part.unreachable_cells == 6
    expected = lookup(grid.free, part.labels, render.cell_colors(3))
    np.testing.assert_array_equal(render.label_image(grid.free, part.labels), expected)


@pytest.mark.parametrize("scale", [1, 3])
def test_frameless_render_is_the_lookup_pixel_for_pixel(world, scale):
    grid, part = world
    fig, artist = render.frameless_figure(grid, part.n_sites, pixels_per_cell=scale)
    artist.update(part.labels)
    pixels = render.figure_pixels(fig)
    expected = lookup(grid.free, part.labels, render.cell_colors(3))
    expected = np.repeat(np.repeat(expected, scale, axis=0), scale, axis=1)
    assert pixels.shape == expected.shape
    np.testing.assert_array_equal(pixels, expected)


def test_robot_dots_land_where_their_world_position_says(world):
    """Row 0 is the top of the map; x grows to the right, y upward."""
    grid, part = world
    scale = 8
    fig, artist = render.frameless_figure(grid, part.n_sites, pixels_per_cell=scale)
    base_fig, base = render.frameless_figure(grid, part.n_sites, pixels_per_cell=scale)
    base.update(part.labels)
    background = render.figure_pixels(base_fig)
    h = grid.shape[0]
    for xy in ([-2.3, 6.4], [5.6, 2.1]):
        artist.update(part.labels, positions=[xy])
        pixels = render.figure_pixels(fig)
        changed = np.argwhere((pixels != background).any(axis=2))
        centre = changed.mean(axis=0)
        expected_col = (xy[0] - grid.origin[0]) / grid.resolution * scale
        expected_row = (h - (xy[1] - grid.origin[1]) / grid.resolution) * scale
        assert np.hypot(centre[0] - expected_row, centre[1] - expected_col) < 1.0
        assert np.ptp(changed, axis=0).max() < 4 * scale       # one dot, not scattered marks


def test_trails_stay_on_their_segment(world):
    grid, part = world
    scale = 6
    fig, artist = render.frameless_figure(grid, part.n_sites, pixels_per_cell=scale)
    artist.update(part.labels)
    background = render.figure_pixels(fig)
    a, b = np.array([-2.5, 3.0]), np.array([5.5, 6.5])
    artist.update(part.labels, trails=[np.stack([a, b]), np.empty((0, 2)), np.empty((0, 2))])
    changed = np.argwhere((render.figure_pixels(fig) != background).any(axis=2)) + 0.5
    h = grid.shape[0]
    to_px = lambda p: np.array([(h - (p[1] - grid.origin[1]) / grid.resolution) * scale,
                                (p[0] - grid.origin[0]) / grid.resolution * scale])
    pa, pb = to_px(a), to_px(b)
    d = pb - pa
    s = np.clip(((changed - pa) @ d) / (d @ d), 0, 1)
    dist = np.hypot(*(changed - (pa + s[:, None] * d)).T)
    assert len(changed) > np.hypot(*d)          # the line is drawn along its length
    assert dist.max() < 3.0                     # and nowhere else


def test_free_view_crops_to_the_free_cells():
    free = np.zeros((40, 50), bool)
    free[10:20, 5:30] = True
    grid = GridMap(free, 0.5, (1.0, 2.0))
    xmin, xmax, ymin, ymax = render.free_view(grid, margin_cells=2)
    assert (xmin, xmax) == (1.0 + 3 * 0.5, 1.0 + 32 * 0.5)
    assert (ymin, ymax) == (2.0 + (40 - 22) * 0.5, 2.0 + (40 - 8) * 0.5)


def frames_of(n, shape=(40, 60)):
    colors = render.key_colors(3)
    rng = np.random.default_rng(0)
    return [colors[rng.integers(0, len(colors), shape)] for _ in range(n)]


def test_gif_keeps_every_key_colour_exactly(tmp_path):
    frames = frames_of(4)
    writer = render.AnimationWriter(tmp_path / "a.gif", None, fps=5, hold_last_s=1.0)
    for f in frames:
        writer.add(f)
    out = writer.close()
    assert out["gif"] == tmp_path / "a.gif" and out["mp4"] is None
    with Image.open(tmp_path / "a.gif") as im:
        assert im.n_frames == 4
        durations = []
        for k in range(4):
            im.seek(k)
            durations.append(im.info["duration"])
            np.testing.assert_array_equal(np.asarray(im.convert("RGB")), frames[k])
    assert durations == [200, 200, 200, 1000]
    assert list(tmp_path.iterdir()) == [tmp_path / "a.gif"]     # no temporary files left


def test_mp4_has_every_frame_and_the_held_last_one(tmp_path):
    cv2 = pytest.importorskip("cv2")
    writer = render.AnimationWriter(None, tmp_path / "a.mp4", fps=10, hold_last_s=0.5)
    for f in frames_of(6, (41, 61)):           # odd sizes are cropped to even ones
        writer.add(f)
    out = writer.close()
    if out["mp4"] is None:
        pytest.skip(out["mp4_note"])
    video = cv2.VideoCapture(str(tmp_path / "a.mp4"))
    assert int(video.get(cv2.CAP_PROP_FRAME_COUNT)) == 6 + 5 - 1
    assert (video.get(cv2.CAP_PROP_FRAME_WIDTH), video.get(cv2.CAP_PROP_FRAME_HEIGHT)) == (60, 40)
    video.release()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.mp4"]


def test_no_mp4_encoder_is_a_note_not_an_error(tmp_path, no_mp4_encoder):
    writer = render.AnimationWriter(tmp_path / "a.gif", tmp_path / "a.mp4", fps=10)
    for f in frames_of(2):
        writer.add(f)
    out = writer.close()
    assert out["mp4"] is None and "cannot encode MPEG-4" in out["mp4_note"]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.gif"]


def test_abort_leaves_nothing(tmp_path):
    writer = render.AnimationWriter(tmp_path / "a.gif", tmp_path / "a.mp4", fps=10)
    for f in frames_of(2):
        writer.add(f)
    writer.abort()
    assert list(tmp_path.iterdir()) == []
