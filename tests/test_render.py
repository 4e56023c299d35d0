"""The renderer against pictures rebuilt from the labels another way: a cell-by-cell colour
lookup, and the geometry of where a robot at (x, y) must land in the image."""

import os
import signal

import numpy as np
import pytest
from PIL import Image

import gridcov
from gridcov import GridMap, encode, render
from gridcov._signals import Terminated, sigterm_as_interrupt

from conftest import cell_lookup


def test_cell_colors_are_distinct_and_stable():
    colors = render.cell_colors(120)
    assert colors.shape == (120, 3) and colors.dtype == np.uint8
    assert len(np.unique(colors, axis=0)) == 120
    np.testing.assert_array_equal(render.cell_colors(5), colors[:5])   # a team's colours do not depend on its size
    dark = [render.OBSTACLE_RGB, render.UNREACHABLE_RGB]
    assert not any((colors == d).all(axis=1).any() for d in dark)


def test_label_image_is_the_cell_lookup(speck_world):
    grid, part = speck_world
    assert part.unreachable_cells == 6
    expected = cell_lookup(grid.free, part.labels, render.cell_colors(3))
    np.testing.assert_array_equal(render.label_image(grid.free, part.labels), expected)


def test_free_view_crops_to_the_free_cells():
    free = np.zeros((40, 50), bool)
    free[10:20, 5:30] = True
    grid = GridMap(free, 0.5, (1.0, 2.0))
    xmin, xmax, ymin, ymax = render.free_view(grid, margin_cells=2)
    assert (xmin, xmax) == (1.0 + 3 * 0.5, 1.0 + 32 * 0.5)
    assert (ymin, ymax) == (2.0 + (40 - 22) * 0.5, 2.0 + (40 - 8) * 0.5)


def key_colors(n_cells: int) -> np.ndarray:
    """Colours a partition picture is made of: the map's shades and cell colours."""
    return np.vstack([np.array([render.OBSTACLE_RGB, render.UNREACHABLE_RGB, (0, 0, 0), (255, 255, 255)], np.uint8),
                      render.cell_colors(n_cells)])


def frames_of(n, shape=(40, 60)):
    colors = key_colors(3)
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


# -- the streamed GIF ------------------------------------------------------------------------------
def moving_frames(n, shape=(50, 80)):
    """A still background of key colours and a block that moves, with one repeated frame."""
    colors = key_colors(3)
    rng = np.random.default_rng(1)
    base = colors[rng.integers(0, len(colors), shape)]
    out = []
    for k in range(n):
        f = base.copy()
        f[10 + 2 * k:20 + 2 * k, 30:44] = colors[k % len(colors)]
        out.append(f)
    out.insert(2, out[1].copy())
    return out


def gif_blocks(data: bytes) -> list:
    """Per image in a GIF file, its box (left, top, right, bottom) and transparent index,
    read from the file's blocks as the GIF89a specification lays them out."""
    assert data[:6] == b"GIF89a"
    flags = data[10]
    pos = 13 + (3 * 2 ** ((flags & 7) + 1) if flags & 0x80 else 0)
    images, transparent = [], None

    def skip_sub_blocks(pos):
        while data[pos]:
            pos += data[pos] + 1
        return pos + 1

    while data[pos] != 0x3B:
        if data[pos] == 0x21:                         # an extension
            if data[pos + 1] == 0xF9:                 # graphic control: flags, delay, transparent index
                transparent = data[pos + 6] if data[pos + 3] & 1 else None
            pos = skip_sub_blocks(pos + 2)
        else:
            assert data[pos] == 0x2C                  # an image descriptor
            left, top, w, h = (int.from_bytes(data[pos + 1 + 2 * k:pos + 3 + 2 * k], "little") for k in range(4))
            images.append({"box": (left, top, left + w, top + h), "transparent": transparent})
            local = data[pos + 9]
            pos += 10 + (3 * 2 ** ((local & 7) + 1) if local & 0x80 else 0)
            pos = skip_sub_blocks(pos + 1)            # LZW minimum code size, then the data
            transparent = None
    return images


def decoded_gif(path):
    with Image.open(path) as im:
        frames, durations, boxes = [], [], []
        for k in range(im.n_frames):
            im.seek(k)
            boxes.append(tuple(im.tile[0][1]))          # the frame's box in the file, before decoding
            frames.append(np.asarray(im.convert("RGB")))
            durations.append(im.info["duration"])
    return frames, durations, boxes


def test_gif_frames_are_differences_that_decode_to_the_frames(tmp_path):
    """Pillow and OpenCV (two decoders) read back every frame; the file holds after the
    first only the box where a frame differs from the one before; a repeated frame
    lengthens the one before instead of being stored."""
    cv2 = pytest.importorskip("cv2")
    frames = moving_frames(5)
    gif = render.GifStream(tmp_path / "m.gif", fps=10, hold_last_s=0.3, key_colors=key_colors(3))
    for f in frames:
        gif.add(f)
    assert gif.close() == tmp_path / "m.gif"
    unique = frames[:2] + frames[3:]
    got, durations, boxes = decoded_gif(tmp_path / "m.gif")
    assert len(got) == 5 and gif.written == 5 and gif.frames == 6
    for a, b in zip(got, unique):
        np.testing.assert_array_equal(a, b)
    assert durations == [100, 200, 100, 100, 300]
    assert boxes[0] == (0, 0, 80, 50)
    blocks = gif_blocks((tmp_path / "m.gif").read_bytes())
    assert [b["transparent"] for b in blocks] == [None] + [encode.TRANSPARENT] * 4   # unchanged pixels
    assert [b["box"] for b in blocks] == boxes
    for k in range(1, 5):
        changed = np.argwhere((unique[k] != unique[k - 1]).any(axis=2))
        (r0, c0), (r1, c1) = changed.min(axis=0), changed.max(axis=0) + 1
        assert boxes[k] == (c0, r0, c1, r1)
    ok, cv_frames = cv2.imreadmulti(str(tmp_path / "m.gif"))
    assert ok and len(cv_frames) == 5
    for a, b in zip(cv_frames, unique):
        np.testing.assert_array_equal(a[:, :, 2::-1], b)
    assert list(tmp_path.iterdir()) == [tmp_path / "m.gif"]


def test_gif_colours_off_the_palette_come_close(tmp_path):
    """A smooth gradient (many more colours than a GIF has) is kept within a few levels."""
    y, x = np.mgrid[0:64, 0:96]
    frame = np.stack([x * 255 // 95, y * 255 // 63, (x + y) * 255 // 158], axis=-1).astype(np.uint8)
    gif = render.GifStream(tmp_path / "g.gif", fps=5)
    gif.add(frame)
    gif.close()
    got, _, _ = decoded_gif(tmp_path / "g.gif")
    error = np.abs(got[0].astype(int) - frame).max(axis=2)
    assert np.percentile(error, 99) <= 24 and error.mean() < 8


def test_gif_of_no_frames_writes_nothing(tmp_path):
    gif = render.GifStream(tmp_path / "e.gif")
    assert gif.close() is None
    assert list(tmp_path.iterdir()) == []


def test_gif_refuses_frames_of_another_size(tmp_path):
    gif = render.GifStream(tmp_path / "s.gif")
    gif.add(np.zeros((10, 12, 3), np.uint8))
    with pytest.raises(ValueError, match="one size"):
        gif.add(np.zeros((10, 14, 3), np.uint8))
    gif.abort()
    assert list(tmp_path.iterdir()) == []


# -- the worker thread ---------------------------------------------------------------------------------
@pytest.mark.parametrize("threaded", [True, False])
def test_frame_pipe_does_the_work_in_order(threaded):
    import threading

    done, threads = [], set()

    def work(item):
        done.append(item)
        threads.add(threading.current_thread().name)

    pipe = render.FramePipe(work, depth=2, threaded=threaded)
    for k in range(50):
        pipe.put(k)
    pipe.close()
    assert done == list(range(50))
    assert threads == ({"gridcov-frames"} if threaded else {threading.current_thread().name})


def test_frame_pipe_hands_the_workers_error_to_the_caller():
    def work(item):
        if item == 3:
            raise OSError("disk full")

    pipe = render.FramePipe(work)
    with pytest.raises(OSError, match="disk full"):
        for k in range(100):
            pipe.put(k)
        pipe.close()
    pipe.abort()


def test_frame_pipe_abort_drops_what_waits():
    import threading

    gate = threading.Event()
    done = []

    def work(item):
        gate.wait(5)
        done.append(item)

    pipe = render.FramePipe(work, depth=10)
    for k in range(5):
        pipe.put(k)
    gate.set()
    pipe.abort()
    assert len(done) < 5


def test_sigterm_during_a_frame_hand_off_is_raised_after_the_hand_off(monkeypatch):
    """An interrupt raised inside queue.Queue's critical section can leave its mutex held,
    and the run's abort then waits on it forever (seen: `gridcov run` hung after SIGTERM).
    The hand-off holds SIGTERM back until it is done: the frame goes in whole, then the
    run is interrupted, and closing the pipe still works."""
    done = []
    pipe = render.FramePipe(done.append, depth=10)
    real_put = pipe._queue.put

    def put_with_sigterm(item, *args, **kwargs):
        os.kill(os.getpid(), signal.SIGTERM)      # its handler runs before the next line
        real_put(item, *args, **kwargs)

    monkeypatch.setattr(pipe._queue, "put", put_with_sigterm)
    with sigterm_as_interrupt(True), pytest.raises(Terminated):
        pipe.put("frame")
    monkeypatch.undo()
    pipe.close()
    assert done == ["frame"]


# -- words and plots -----------------------------------------------------------------------------------
def test_stop_words():
    assert render.stop_words("settled", 40, converged_step=37) == "settled at step 37"
    assert render.stop_words("cycle", 52, cycle=(48, 2)) == "in a cycle of period 2 from step 48"
    assert render.stop_words("steps", 300, limit=300) == "stopped at the step limit 300"
    assert render.stop_words("steps", 12, limit=300) == "stopped after 12 steps"


@pytest.mark.parametrize("stop, mark", [
    ({"reason": "settled", "converged_step": 30}, "settled at step 30"),
    ({"reason": "cycle", "cycle": (25, 2)}, "in a cycle of period 2 from step 25"),
    ({"reason": "steps", "limit": 40}, "stopped at the step limit 40")])
def test_cost_plot_has_log_axes_units_and_the_stop_marked(stop, mark):
    cost = 100 * np.exp(-np.arange(41) / 5.0) + 20
    fig = render.cost_figure(np.arange(41) * 0.5, cost, stop=stop)
    top, tail = fig.axes[:2]
    assert top.get_yscale() == "log" and tail.get_yscale() == "log"
    assert "m²" in top.get_ylabel() and "mass" in top.get_ylabel()
    assert tail.get_xlabel() == "step (1 step = 0.5 s)"
    labels = [t.get_text() for t in top.get_legend().get_texts()]
    assert mark in labels and any("lowest H = 20" in t for t in labels)
    x_marks = [line.get_xdata()[0] for line in top.get_lines() if line.get_linestyle() in ("--", ":")]
    spans = [p.get_x() for p in top.patches]
    where = {"settled": 30, "cycle": 25, "steps": 40}[stop["reason"]]
    assert where in (spans if stop["reason"] == "cycle" else x_marks)
    shown = tail.get_lines()[0].get_ydata()
    np.testing.assert_allclose(shown, (cost - cost.min())[cost > cost.min()])


def test_gif_stores_unchanged_pixels_in_a_box_as_transparent(tmp_path):
    """Two changed pixels in opposite corners make a box of the whole frame; what did not
    change inside it is one transparent index, which costs almost nothing."""
    rng = np.random.default_rng(2)
    colors = key_colors(20)
    first = colors[rng.integers(0, len(colors), (120, 160))]
    second = first.copy()
    second[0, 0], second[-1, -1] = colors[0] if (first[0, 0] != colors[0]).any() else colors[1], colors[2]
    sizes = []
    for frames in ([first], [first, second]):
        path = tmp_path / f"{len(frames)}.gif"
        gif = render.GifStream(path, key_colors=colors)
        for f in frames:
            gif.add(f)
        gif.close()
        sizes.append(path.stat().st_size)
    assert sizes[1] < 1.05 * sizes[0]


def test_partition_figure_has_axes_in_metres_a_legend_and_the_cells(speck_world):
    from matplotlib.figure import Figure

    grid, part = speck_world
    fig = render.partition_figure(part)
    assert isinstance(fig, Figure)
    ax = fig.axes[0]
    (image,) = ax.get_images()
    assert tuple(image.get_extent()) == render.free_view(grid)
    assert (ax.get_xlim(), ax.get_ylim()) == (render.free_view(grid)[:2], render.free_view(grid)[2:])
    labels = [t.get_text() for t in fig.legends[0].get_texts()]
    assert labels[:2] == ["robot (number)", "goal (centroid)"] and "obstacle" in labels
    assert len(fig.axes) == 1                               # a uniform density has no colour bar
    x, y = np.meshgrid(*grid.cell_centres())
    dense = gridcov.geodesic_voronoi(grid, part.sites, density=np.exp(-x ** 2))
    assert len(render.partition_figure(dense).axes) == 2    # the colour bar
    assert render.partition_png(part)[:8] == b"\x89PNG\r\n\x1a\n"


def test_run_figure_shows_how_the_run_ended():
    grid = gridcov.synthetic.office(resolution=0.1)
    run = gridcov.lloyd(grid, "random", robots=5, seed=1, max_speed=1.0, iterations=60)
    fig = render.run_figure(run)
    title = fig.axes[0].get_title()
    assert run.stop_reason == "settled" and f"(settled at step {run.converged_step})" in title
    assert title.startswith(f"t = {run.steps * run.dt:g} s, 5 robots")


def test_cost_plot_with_sensing_has_detection_and_coverage():
    cost = 50 * np.exp(-np.arange(21) / 4.0) + 10
    detection = 1 - np.exp(-np.arange(21) / 5.0)
    covered = np.linspace(0.3, 0.9, 21)
    fig = render.cost_figure(np.arange(21.0), cost, detection=detection, covered=covered,
                             stop={"reason": "settled", "converged_step": 18})
    sensing = fig.axes[2]
    np.testing.assert_allclose(sensing.get_lines()[0].get_ydata(), detection)
    twin = [a for a in fig.axes[3:] if a.get_ylabel() == "covered (%)"][0]
    np.testing.assert_allclose(twin.get_lines()[0].get_ydata(), 100 * covered)
    assert any(line.get_xdata()[0] == 18 for line in sensing.get_lines()[1:])     # settled marked there too
