"""Frames into files while the run goes on: a GIF written frame by frame, an MP4 through
OpenCV, and a worker thread that draws and encodes while the caller computes the next step.

Nothing is held but the frame being written and the one before it. Files are written under
a temporary name beside their target and renamed into place by ``close``; ``abort`` leaves
nothing behind.
"""

from __future__ import annotations

import os
import queue
import shutil
import tempfile
import threading
from pathlib import Path

import numpy as np

from ._atomic import atomic_path, refuse_existing, temporary_beside
from ._signals import interrupts_held


TRANSPARENT = 255          # GIF palette index that frames use for "unchanged since the last one"
_BITS = 6                  # bits per channel of the RGB -> palette lookup table


class GifPalette:
    """255 colours and a table from every RGB colour (6 bits a channel) to the nearest
    of them; ``key`` colours map to themselves exactly."""

    def __init__(self, key_colors, sample: np.ndarray):
        from PIL import Image
        from scipy.spatial import cKDTree

        key = np.unique(np.asarray(key_colors, np.uint8).reshape(-1, 3), axis=0)[:200]
        key_list = [tuple(c) for c in key.tolist()]
        spare = 255 - len(key_list)
        pixels = np.ascontiguousarray(np.asarray(sample, np.uint8).reshape(1, -1, 3))
        quant = Image.fromarray(pixels).quantize(colors=spare, method=Image.Quantize.MEDIANCUT)
        extra = np.array(quant.getpalette()[: 3 * spare], np.uint8).reshape(-1, 3)
        colours = np.vstack([key, extra]) if len(key) else extra
        # identical entries add nothing; pad with black so the table has 255 real entries
        _, first = np.unique(colours, axis=0, return_index=True)
        colours = colours[np.sort(first)]
        self.colours = np.vstack([colours, np.zeros((255 - len(colours), 3), np.uint8)])[:255]
        levels = (np.arange(1 << _BITS) << (8 - _BITS)) + (1 << (7 - _BITS))
        grid = np.stack(np.meshgrid(levels, levels, levels, indexing="ij"), axis=-1).reshape(-1, 3)
        _, nearest = cKDTree(colours.astype(np.float64)).query(grid.astype(np.float64))
        self.table = nearest.astype(np.uint8)
        for k, c in enumerate(key_list):
            self.table[self.code(np.array([c], np.uint8))[0]] = k

    @staticmethod
    def code(rgb: np.ndarray) -> np.ndarray:
        shift = 8 - _BITS
        r = (rgb[..., 0] >> shift).astype(np.intp)
        g = (rgb[..., 1] >> shift).astype(np.intp)
        b = (rgb[..., 2] >> shift).astype(np.intp)
        return (r << (2 * _BITS)) | (g << _BITS) | b

    def indices(self, rgb: np.ndarray) -> np.ndarray:
        """(H, W) uint8 palette indices of an (H, W, 3) uint8 picture."""
        return self.table.take(self.code(rgb))

    def bytes(self) -> bytes:
        return np.vstack([self.colours, np.zeros((1, 3), np.uint8)]).tobytes()


class GifStream:
    """A looping GIF written one frame at a time.

    Every frame is cropped to the box where it differs from the picture shown before it,
    and inside the box the pixels that did not change are transparent (so the encoder
    sees long runs of one index); a frame equal to the one before only lengthens that
    one's display. The palette is made from ``key_colors`` (kept exactly) and the first
    frame plus ``sample`` (colours later frames will show).
    """

    def __init__(self, path, *, fps: float = 10.0, hold_last_s: float = 1.5, key_colors=(), sample=None,
                 overwrite: bool = True):
        self.path = Path(path)
        refuse_existing(self.path, overwrite)
        self.frame_ms = int(round(1000 / float(fps)))
        self.hold = max(1, int(round(hold_last_s * float(fps))))
        self.key_colors = np.asarray(key_colors, np.uint8).reshape(-1, 3)
        self.sample = None if sample is None else np.asarray(sample, np.uint8).reshape(-1, 3)
        self.palette = None
        self.frames = 0              # frames added
        self.written = 0             # frames in the file (repeats merged)
        self._file = None
        self._tmp = None
        self._shown = None           # indices of the picture on screen after the frames written
        self._pending = None         # indices of the last frame added, not yet written
        self._pending_ms = 0
        self._size = None

    def add(self, rgb: np.ndarray) -> None:
        rgb = np.ascontiguousarray(rgb, np.uint8)
        if self._size is None:
            self._open(rgb)
        elif rgb.shape[:2] != self._size:
            raise ValueError(f"animation frames must all have one size: {rgb.shape[:2]} != {self._size}")
        index = self.palette.indices(rgb)
        self.frames += 1
        if self._pending is not None and np.array_equal(index, self._pending):
            self._pending_ms += self.frame_ms
            return
        if self._pending is not None:
            self._write(self._pending, self._pending_ms)
        self._pending, self._pending_ms = index, self.frame_ms

    def _open(self, rgb) -> None:
        h, w = rgb.shape[:2]
        if not (0 < h < 65536 and 0 < w < 65536):
            raise ValueError(f"GIF frames must be 1 to 65535 pixels a side, got {w} x {h}")
        self._size = (h, w)
        sample = rgb.reshape(-1, 3)[:: max(1, h * w // 200_000)]
        if self.sample is not None:
            sample = np.vstack([sample, np.repeat(self.sample, 16, axis=0)])
        self.palette = GifPalette(self.key_colors, sample)
        self._tmp = temporary_beside(self.path)
        self._file = open(self._tmp, "wb")
        header = b"GIF89a" + w.to_bytes(2, "little") + h.to_bytes(2, "little") + bytes([0xF7, 0, 0])
        loop = b"!\xff\x0bNETSCAPE2.0\x03\x01\x00\x00\x00"
        self._file.write(header + self.palette.bytes() + loop)

    def _write(self, index: np.ndarray, ms: int) -> None:
        from PIL import GifImagePlugin, Image

        if self._shown is None:
            top, left, crop = 0, 0, index
            params = {"duration": ms, "disposal": 1}
        else:
            changed = index != self._shown
            rows = np.flatnonzero(changed.any(axis=1))
            cols = np.flatnonzero(changed.any(axis=0))
            top, bottom, left, right = rows[0], rows[-1] + 1, cols[0], cols[-1] + 1
            crop = np.where(changed[top:bottom, left:right], index[top:bottom, left:right], TRANSPARENT)
            params = {"duration": ms, "disposal": 1, "transparency": TRANSPARENT}
        image = Image.fromarray(np.ascontiguousarray(crop, np.uint8), mode="L")
        for chunk in GifImagePlugin.getdata(image, offset=(int(left), int(top)), **params):
            self._file.write(chunk)
        self._shown = index
        self.written += 1

    def close(self) -> Path | None:
        """Write the last frame (shown ``hold_last_s``) and the file; the path, or None
        when no frame was added."""
        if self._size is None:
            return None
        try:
            self._write(self._pending, self._pending_ms + self.frame_ms * (self.hold - 1))
            self._file.write(b";")
            self._file.close()
            os.replace(self._tmp, self.path)
        finally:
            self.abort()
        return self.path

    def abort(self) -> None:
        if self._file is not None and not self._file.closed:
            self._file.close()
        if self._tmp is not None and self._tmp.exists():
            self._tmp.unlink()
        self._file = None
        self._pending = self._shown = None


def _even(n: int) -> int:
    return n - (n % 2)


class AnimationWriter:
    """Streams RGB frames into a GIF (:class:`GifStream`) and, where OpenCV can encode
    MPEG-4, an MP4. Files appear only when :meth:`close` succeeds."""

    def __init__(self, gif_path, mp4_path=None, *, fps: float = 10.0, hold_last_s: float = 1.5,
                 key_colors=(), palette_sample=None):
        self.gif = None if not gif_path else GifStream(gif_path, fps=fps, hold_last_s=hold_last_s,
                                                      key_colors=key_colors, sample=palette_sample)
        self.gif_path = None if self.gif is None else self.gif.path
        self.mp4_path = Path(mp4_path) if mp4_path else None
        self.fps = float(fps)
        self.hold_last_s = hold_last_s
        self.mp4_note = None
        self.frames = 0
        self._video = None
        self._video_tmp = None
        self._video_dir = None       # a private folder, when the target's name is not UTF-8
        self._size = None
        self._last = None

    def add(self, rgb: np.ndarray) -> None:
        rgb = np.ascontiguousarray(rgb[: _even(rgb.shape[0]), : _even(rgb.shape[1])])
        if self._size is None:
            self._size = rgb.shape[:2]
            self._open_video()
        elif rgb.shape[:2] != self._size:
            raise ValueError(f"animation frames must all have one size: {rgb.shape[:2]} != {self._size}")
        if self.gif is not None:
            self.gif.add(rgb)
        if self._video is not None:
            self._video.write(rgb[:, :, ::-1])
        self._last = rgb
        self.frames += 1

    def _open_video(self) -> None:
        if self.mp4_path is None:
            return
        import cv2

        h, w = self._size
        # OpenCV picks the container from the name, so the temporary name ends in .mp4
        try:
            os.fsencode(self.mp4_path).decode("utf-8")
            self._video_tmp = temporary_beside(self.mp4_path, ".tmp.mp4")
        except UnicodeDecodeError:   # OpenCV crashes on a path that is not UTF-8: encode elsewhere
            self._video_dir = Path(tempfile.mkdtemp(prefix="gridcov-video-"))
            self._video_tmp = self._video_dir / "animation.tmp.mp4"
        writer = cv2.VideoWriter(str(self._video_tmp), cv2.VideoWriter_fourcc(*"mp4v"), self.fps, (w, h))
        if not writer.isOpened():
            writer.release()
            self._discard_video()
            self.mp4_note = "skipped: this OpenCV build cannot encode MPEG-4 (mp4v)"
            return
        self._video = writer

    def _discard_video(self) -> None:
        if self._video_tmp is not None and self._video_tmp.exists():
            self._video_tmp.unlink()
        if self._video_dir is not None:          # only the private folder made for this video
            shutil.rmtree(self._video_dir, ignore_errors=True)
            self._video_dir = None
        self._video_tmp = None

    def close(self) -> dict:
        """Write the files; returns {"gif": path or None, "mp4": path or None, "mp4_note": ...}."""
        out = {"gif": None, "mp4": None, "mp4_note": self.mp4_note}
        if self._size is None:
            self.abort()
            return out
        try:
            if self._video is not None:
                hold = max(1, int(round(self.hold_last_s * self.fps)))
                for _ in range(hold - 1):
                    self._video.write(self._last[:, :, ::-1])
                self._video.release()
                self._video = None
                if self._video_tmp.stat().st_size == 0:
                    raise OSError("the encoder wrote nothing")
                if self._video_dir is None:
                    os.replace(self._video_tmp, self.mp4_path)
                else:
                    with atomic_path(self.mp4_path, overwrite=True) as tmp:
                        shutil.copyfile(self._video_tmp, tmp)
                out["mp4"] = self.mp4_path
            if self.gif is not None:
                out["gif"] = self.gif.close()
        finally:
            self.abort()
        return out

    def abort(self) -> None:
        """Drop everything (an error or interruption while rendering)."""
        if self._video is not None:
            self._video.release()
            self._video = None
        self._discard_video()
        if self.gif is not None:
            self.gif.abort()
        self._last = None


class FramePipe:
    """Calls ``work(item)`` for every item :meth:`put`, in order, on one worker thread,
    so that drawing and encoding overlap the caller's next step. At most ``depth`` items
    wait; :meth:`put` blocks beyond that. An error in ``work`` is raised again by the next
    :meth:`put` or by :meth:`close`. ``threaded=False`` does the work in :meth:`put`."""

    _STOP = object()

    def __init__(self, work, *, depth: int = 3, threaded: bool = True):
        self.work = work
        self.threaded = threaded
        self.error: BaseException | None = None
        self.busy_s = 0.0            # time spent in work, on whichever thread
        self._queue = queue.Queue(maxsize=max(1, depth))
        self._thread = None
        if threaded:
            self._thread = threading.Thread(target=self._run, name="gridcov-frames", daemon=True)
            self._thread.start()

    def _timed(self, item) -> None:
        import time

        t0 = time.perf_counter()
        try:
            self.work(item)
        finally:
            self.busy_s += time.perf_counter() - t0

    def _run(self) -> None:
        while True:
            item = self._queue.get()
            if item is self._STOP:
                return
            if self.error is None:
                try:
                    self._timed(item)
                except BaseException as exc:     # handed to the caller's thread
                    self.error = exc

    def _raise(self) -> None:
        if self.error is not None:
            error, self.error = self.error, None
            raise error

    def put(self, item) -> None:
        self._raise()
        if not self.threaded:
            self._timed(item)
            return
        with interrupts_held():
            self._queue.put(item)

    def close(self) -> None:
        """Wait until every item is done; raise the worker's error, if any."""
        if self._thread is not None:
            with interrupts_held():
                self._queue.put(self._STOP)
            self._thread.join()
            self._thread = None
        self._raise()

    def abort(self) -> None:
        """Stop without doing the items still waiting."""
        if self._thread is not None:
            self.error = self.error or _Aborted()
            with interrupts_held():
                while True:
                    try:
                        self._queue.get_nowait()
                    except queue.Empty:
                        break
                self._queue.put(self._STOP)
            self._thread.join()
            self._thread = None
        self.error = None


class _Aborted(Exception):
    pass


__all__ = ["GifPalette", "GifStream", "AnimationWriter", "FramePipe", "TRANSPARENT"]
