"""Reading and writing maps: images, ROS map_server YAML, MovingAI ``.map``, ``.npy``.

Images are read the way ROS map_server reads them. The mean of the channels
(0..255; 16-bit channels scaled to that range) gives ``occ = (255 - mean) / 255``,
with the mean replaced by ``255 - mean`` when ``negate`` is set. A cell is free when
``occ < free_thresh``, occupied when ``occ > occupied_thresh`` and unknown in between.

Modes (the YAML ``mode`` key):

* ``trinary`` (default): alpha, when present, is averaged in with the colours, as both
  ROS 1 map_server and Nav2 map_io do.
* ``scale``: alpha is left out of the mean and any pixel that is not fully opaque is
  unknown (Nav2; ROS 1 marks only fully transparent pixels). Cells between the
  thresholds carry a probability in ROS; gridcov needs free or not, so they are unknown.
* ``raw``: the pixel value itself is the occupancy in per cent, 0..100, thresholded
  like the rest; values above 100 are unknown. ``negate`` is ignored, as in Nav2
  (ROS 1 applies it first).

Where ROS 1 and Nav2 differ, gridcov follows Nav2, the maintained implementation.
Unknown cells are obstacles unless ``unknown="free"``. Every file is checked against the
cell limit before its pixels are decoded, and loading keeps to a few bytes per cell
(README, "Memory and limits").
"""

from __future__ import annotations

import json
import numbers
import os
import warnings
from pathlib import Path

import numpy as np

from . import config
from ._atomic import atomic_path, refuse_existing
from ._validate import finite_real, flag, fraction
from .errors import GridcovWarning, InputError, MapFileError, MapFormatError, OutputExistsError, describe
from .grid import GridMap, check_cell_limit, check_extent, check_resolution
from .images import IMAGE_FORMATS, check_regular_file, classify, occupancy_classes, read_image_channels, read_image_pixels

MODES = ("trinary", "scale", "raw")
YAML_SUFFIXES = (".yaml", ".yml")
_MAX_TEXT_BYTES = 1 << 20  # a map YAML is a few lines; refuse anything larger
_OVERRIDES = ("resolution", "origin", "negate", "free_thresh", "occupied_thresh", "mode",
              "unknown", "max_cells")
# Lookup from a map character's byte to 0 passable, 1 blocked, 2 not a terrain.
_MOVINGAI_TERRAIN = np.full(256, 2, dtype=np.uint8)
_MOVINGAI_TERRAIN[np.frombuffer(b".GS", np.uint8)] = 0
_MOVINGAI_TERRAIN[np.frombuffer(b"@OTW", np.uint8)] = 1

# Values written by save_map, as ROS map_saver writes them.
PGM_FREE, PGM_OCCUPIED, PGM_UNKNOWN = 254, 0, 205


def load_map(path, **overrides) -> GridMap:
    """Load a map from a file.

    Parameters
    ----------
    path : str or Path
        A ROS map_server YAML (``.yaml``/``.yml``), a MovingAI ``.map``, a numpy
        ``.npy``, an image (PNG, PGM/PPM, BMP, JPEG, TIFF, GIF) or a ROS bag.
    resolution : float, optional
        Metres per cell. Overrides the YAML; default ``config.DEFAULT_RESOLUTION``
        (0.05 m) for formats that carry none.
    origin : (x, y) or (x, y, yaw), optional
        World position of the lower-left corner of the lower-left cell. A non-zero
        yaw is refused: rotated maps are not supported.
    negate : bool, optional
        Swap black and white before thresholding (images).
    free_thresh, occupied_thresh : float, optional
        Occupancy thresholds (images, occupancy-grid ``.npy``); ROS defaults 0.196, 0.65.
    mode : {"trinary", "scale", "raw"}, optional
        How pixel values are read (images).
    unknown : {"obstacle", "free"}, optional
        What unknown cells become; obstacles by default.
    max_cells : int, optional
        Refuse maps with more cells (default ``config.MAX_CELLS``), before decoding.

    Returns
    -------
    GridMap

    A ROS 1 ``.bag`` or a ROS 2 bag (its folder, ``.db3`` or ``.mcap``) gives the
    nav_msgs/OccupancyGrid on ``topic`` (default ``/map``), the newest or the one in
    effect ``at`` seconds after the bag's start; see :func:`gridcov.ros.read_bag_map`.
    """
    from .ros.bags import is_bag, load_bag_map

    if is_bag(path):
        return load_bag_map(path, **overrides)
    unknown_keys = sorted(set(overrides) - set(_OVERRIDES))
    if unknown_keys:
        raise InputError(f"load_map: unknown option(s) {', '.join(unknown_keys)}; "
                         f"expected some of {', '.join(_OVERRIDES)}")
    if not isinstance(path, (str, os.PathLike)):
        raise InputError(f"path: expected a file path, got {describe(path)}")
    path = Path(path)
    check_regular_file(path, f"{path}: no such map file", "a map file")
    suffix = path.suffix.lower()
    if suffix in YAML_SUFFIXES:
        return _load_ros_yaml(path, overrides)
    if suffix == ".map":
        return _load_movingai(path, overrides)
    if suffix == ".npy":
        return _load_npy(path, overrides)
    return _load_image_map(path, overrides)


# -- shared option handling --------------------------------------------------------------
def _options(overrides: dict, base: dict, source: str) -> dict:
    """Merge file values with user overrides and check each, naming where a bad one came from.

    A bad value from the file is a :class:`MapFormatError` prefixed with the file; a bad
    value the caller passed is an :class:`InputError` naming the option.
    """
    given = {k: v for k, v in overrides.items() if v is not None}
    merged = {**base, **given}

    def check(key, default, validate):
        value = merged.get(key, default)
        try:
            return validate(value, key)
        except InputError as exc:
            if key in given or key not in base:
                raise
            raise MapFormatError(f"{source}: {exc}") from None

    def negate_flag(value, name):
        if isinstance(value, (bool, np.bool_)) or (isinstance(value, numbers.Integral) and value in (0, 1)):
            return bool(value)
        raise InputError(f"{name}: expected 0, 1, true or false, got {describe(value)}")

    def one_of(options):
        def validate(value, name):
            if not isinstance(value, str) or value not in options:
                listed = ", ".join(repr(o) for o in options)
                raise InputError(f"{name}: expected one of {listed}, got {describe(value)}")
            return value
        return validate

    def cell_limit(value, name):
        if value is not None and (not isinstance(value, numbers.Integral) or isinstance(value, bool)
                                  or value <= 0):
            raise InputError(f"{name}: expected a positive integer, got {describe(value)}")
        return value

    opts = {
        "resolution": check("resolution", config.DEFAULT_RESOLUTION, check_resolution),
        "origin": check("origin", (0.0, 0.0), _parse_origin),
        "negate": check("negate", False, negate_flag),
        "free_thresh": check("free_thresh", config.DEFAULT_FREE_THRESH, fraction),
        "occupied_thresh": check("occupied_thresh", config.DEFAULT_OCCUPIED_THRESH, fraction),
        "mode": check("mode", "trinary", one_of(MODES)),
        "unknown": check("unknown", "obstacle", one_of(("obstacle", "free"))),
        "max_cells": check("max_cells", None, cell_limit),
        "source": source,
        "frame_given": "resolution" in given or "origin" in given,
        "resolution_assumed": "resolution" not in merged,
    }
    if opts["free_thresh"] > opts["occupied_thresh"]:
        msg = (f"free_thresh ({opts['free_thresh']}) must not exceed occupied_thresh "
               f"({opts['occupied_thresh']})")
        if "free_thresh" in given or "occupied_thresh" in given:
            raise InputError(msg)
        raise MapFormatError(f"{source}: {msg}")
    return opts


def _is_flat_sequence(value) -> bool:
    """A list, tuple or 1-D array (a 0-d array has no len()). Never converts a list to an
    array: a YAML alias bomb nests exponentially many items."""
    if isinstance(value, np.ndarray):
        return value.ndim == 1
    return isinstance(value, (list, tuple))


def _parse_origin(value, name: str) -> tuple[float, float]:
    if not _is_flat_sequence(value) or len(value) not in (2, 3):
        raise InputError(f"{name}: expected [x, y] or [x, y, yaw] in metres and radians, got {describe(value)}")
    if not all(finite_real(v) for v in value):
        raise InputError(f"{name}: expected finite numbers [x, y, yaw], got {describe(value)}")
    if len(value) == 3 and value[2] != 0:
        raise InputError(f"{name}: yaw {value[2]} is not supported; gridcov maps are axis-aligned "
                         f"(rotate the image instead, or set yaw to 0)")
    return float(value[0]), float(value[1])


def _warn_if_assumed(opts: dict) -> None:
    """A map whose file carries no resolution (an image, .map or .npy without a YAML)
    and none was given: say what was assumed, once it has loaded."""
    if opts["resolution_assumed"]:
        # stacklevel 5: the caller of load_map (load_map -> loader -> _make_grid -> here)
        warnings.warn(f"{opts['source']}: no resolution given and none in the file; assumed "
                      f"{opts['resolution']:g} m per cell (pass resolution=M, metres per cell)",
                      GridcovWarning, stacklevel=5)


def _make_grid(occupancy_class: np.ndarray, opts: dict, name: str) -> GridMap:
    """Build a GridMap from per-cell classes 0 free, 1 occupied, 2 unknown."""
    try:
        check_extent(occupancy_class.shape, opts["resolution"], opts["origin"])
    except InputError as exc:
        if opts["frame_given"]:
            raise
        raise MapFormatError(f"{opts['source']}: {exc}") from None
    unknown = occupancy_class == 2
    free = occupancy_class == 0
    if opts["unknown"] == "free":
        free = free | unknown
    grid = GridMap(free, opts["resolution"], opts["origin"], unknown=unknown, name=name)
    _warn_if_assumed(opts)
    return grid


# -- images ------------------------------------------------------------------------------
def _load_image_map(path: Path, overrides: dict) -> GridMap:
    opts = _options(overrides, {}, str(path))
    cls = occupancy_classes(*read_image_pixels(path, opts["max_cells"]), opts)
    return _make_grid(cls, opts, str(path))


# -- ROS map_server YAML -----------------------------------------------------------------
def read_text(path: Path, what: str) -> str:
    """A small UTF-8 text file, or a clear error."""
    try:
        size = path.stat().st_size
        if size > _MAX_TEXT_BYTES:
            raise MapFormatError(f"{path}: expected a {what} of at most {_MAX_TEXT_BYTES} bytes, "
                                 f"got {size} bytes")
        data = path.read_bytes()
    except OSError as exc:
        raise MapFileError(f"{path}: cannot read the file ({exc.strerror or exc})") from None
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise MapFormatError(f"{path}: expected UTF-8 text for a {what}, got a byte 0x{data[exc.start]:02x} "
                             f"at offset {exc.start} that is not UTF-8") from None


def _load_ros_yaml(path: Path, overrides: dict) -> GridMap:
    import yaml

    text = read_text(path, "ROS map YAML")
    try:
        doc = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        line = getattr(getattr(exc, "problem_mark", None), "line", None)
        where = f" at line {line + 1}" if line is not None else ""
        raise MapFormatError(f"{path}: not valid YAML{where}") from None
    except RecursionError:
        raise MapFormatError(f"{path}: not a ROS map YAML (nested too deeply)") from None
    except (ValueError, TypeError, OverflowError) as exc:  # e.g. a date like 2024-13-45
        raise MapFormatError(f"{path}: YAML holds a value that cannot be read ({exc})") from None
    if not isinstance(doc, dict):
        raise MapFormatError(f"{path}: expected a YAML mapping with keys image, resolution, origin, "
                             f"got {describe(doc)}")
    for key in ("image", "resolution", "origin"):
        if key not in doc:
            raise MapFormatError(f"{path}: missing required key '{key}' (a ROS map YAML needs "
                                 f"image, resolution and origin)")
    image = doc["image"]
    if not isinstance(image, str) or not image.strip():
        raise MapFormatError(f"{path}: key 'image' must be a file name, got {describe(image)}")
    image_path = Path(image)
    if not image_path.is_absolute():
        image_path = path.parent / image_path
    check_regular_file(image_path, f"{path}: its image {image!r} was not found (looked for {image_path})",
                        f"an image file for the map's 'image' key {image!r}")
    base = {k: doc[k] for k in ("resolution", "origin", "negate", "occupied_thresh", "free_thresh", "mode")
            if k in doc}
    opts = _options(overrides, base, source=str(path))
    cls = occupancy_classes(*read_image_pixels(image_path, opts["max_cells"]), opts)
    return _make_grid(cls, opts, str(path))


# -- MovingAI ----------------------------------------------------------------------------
def _load_movingai(path: Path, overrides: dict) -> GridMap:
    opts = _options(overrides, {}, str(path))
    try:
        with open(path, "rb") as fh:
            head = fh.read(4096)
            header, body_offset = _movingai_header(head, path, at_eof=len(head) < 4096)
            height, width = header
            check_cell_limit((height, width), str(path), opts["max_cells"])
            fh.seek(body_offset)
            # Rows plus line ends: read no more than the declared size can need.
            body = fh.read(height * (width + 2) + 2)
    except OSError as exc:
        raise MapFileError(f"{path}: cannot read the file ({exc.strerror or exc})") from None
    raw = np.frombuffer(body, dtype=np.uint8)
    if raw.size and raw.max() >= 0x80:
        offset = int(np.argmax(raw >= 0x80))
        raise MapFormatError(f"{path}: expected ASCII map rows, got byte 0x{body[offset]:02x}")
    # bytes, never str: a str copy of each row would cost several bytes per cell
    rows = body.split(b"\n")
    rows = [r[:-1] if r.endswith(b"\r") else r for r in rows]
    while rows and rows[-1] == b"":
        rows.pop()
    if len(rows) != height:
        raise MapFormatError(f"{path}: header says height {height}, got {len(rows)} map rows")
    for r, row in enumerate(rows):
        if len(row) != width:
            raise MapFormatError(f"{path}: header says width {width}, row {r} has {len(row)} characters")
    codes = np.frombuffer(b"".join(rows), dtype=np.uint8).reshape(height, width)
    del rows, raw, body
    terrain = _MOVINGAI_TERRAIN[codes]
    if terrain.max() == 2:
        r, c = map(int, np.argwhere(terrain == 2)[0])
        raise MapFormatError(f"{path}: row {r}, column {c}: unknown terrain {chr(codes[r, c])!r}; "
                             f"expected one of . G S (passable) or @ O T W (blocked)")
    return _make_grid(terrain, opts, str(path))  # 0 passable, 1 blocked


def _movingai_header(head: bytes, path: Path, at_eof: bool):
    try:
        text = head.decode("ascii", errors="strict")
    except UnicodeDecodeError:
        # Non-ASCII bytes may follow the header; decode up to the first of them.
        text = head.decode("ascii", errors="ignore")
    lines = text.split("\n")
    values: dict[str, int] = {}
    offset = 0
    for i, line in enumerate(lines):
        stripped = line.strip()
        if i == len(lines) - 1 and not at_eof:
            break  # a partial line at the end of the read-ahead
        offset += len(line) + 1
        if stripped == "":
            continue
        parts = stripped.split()
        key = parts[0].lower()
        if key == "map" and len(parts) == 1:
            if "height" not in values or "width" not in values:
                raise MapFormatError(f"{path}: expected 'height N' and 'width N' before 'map'")
            return (values["height"], values["width"]), offset
        if key == "type":
            continue
        if key in ("height", "width"):
            if len(parts) != 2 or not parts[1].isdigit() or int(parts[1]) <= 0:
                raise MapFormatError(f"{path}: expected '{key} N' with a positive integer N, got {stripped!r}")
            values[key] = int(parts[1])
            continue
        raise MapFormatError(f"{path}: expected a MovingAI header (type, height, width, map), "
                             f"got {stripped[:40]!r} on line {i + 1}")
    raise MapFormatError(f"{path}: expected a MovingAI header ending in a 'map' line")


# -- numpy -------------------------------------------------------------------------------
def _load_npy(path: Path, overrides: dict) -> GridMap:
    opts = _options(overrides, {}, str(path))
    try:
        with open(path, "rb") as fh:
            shape, fortran_order, dtype = _npy_header(fh, path)
            if dtype.hasobject:
                raise MapFormatError(f"{path}: expected a bool or integer array, got dtype {dtype} "
                                     f"(object arrays are never loaded)")
            if len(shape) != 2:
                raise MapFormatError(f"{path}: expected a 2-D array, got shape {shape}")
            if 0 in shape:
                raise MapFormatError(f"{path}: expected a map of at least one cell, got shape {shape}")
            if dtype.kind not in "biu":
                raise MapFormatError(f"{path}: expected a bool array (True = free) or an occupancy-grid "
                                     f"integer array (0 free, 100 occupied, -1 unknown), got dtype {dtype}")
            check_cell_limit(shape, str(path), opts["max_cells"])
            # the data follows the header; read it as numpy would, never through pickle
            count = shape[0] * shape[1]
            arr = np.fromfile(fh, dtype=dtype, count=count)
    except OSError as exc:
        raise MapFileError(f"{path}: cannot read the file ({exc.strerror or exc})") from None
    if arr.size != count:
        raise MapFormatError(f"{path}: cannot read the array (the header says {shape[0]} x {shape[1]} "
                             f"values, the file holds {arr.size})")
    arr = arr.reshape(shape[::-1]).T if fortran_order else arr.reshape(shape)
    if arr.dtype == np.bool_:
        # 0 free, 1 occupied; bytes compared, since a file may hold bool bytes other than 0, 1
        cls = (arr.view(np.uint8) == 0).view(np.uint8)
    elif np.issubdtype(arr.dtype, np.integer):
        if arr.size and (arr.min() < -1 or arr.max() > 100):
            bad = (arr < -1) | (arr > 100)
            r, c = map(int, np.argwhere(bad)[0])
            raise MapFormatError(f"{path}: expected occupancy values -1 (unknown) or 0..100, got "
                                 f"{arr[r, c]} at row {r}, column {c}")
        # the class of each possible value -1..100, looked up (a byte per cell, not eight)
        table = classify(np.arange(-1, 101) / 100.0, opts["free_thresh"], opts["occupied_thresh"])
        table[0] = 2
        cls = table[arr + 1]  # values checked to -1..100: no overflow in any integer dtype
    return _make_grid(cls, opts, str(path))


def _npy_header(fh, path: Path):
    """(shape, fortran_order, dtype) from a .npy header, or MapFormatError."""
    try:
        with warnings.catch_warnings():
            # numpy's fallback for Python 2 headers warns; any header it cannot read raises
            warnings.simplefilter("ignore", UserWarning)
            version = np.lib.format.read_magic(fh)
            if version == (1, 0):
                return np.lib.format.read_array_header_1_0(fh, max_header_size=10000)
            if version == (2, 0):
                return np.lib.format.read_array_header_2_0(fh, max_header_size=10000)
            raise ValueError(f"format version {version} is not supported")
    except OSError:
        raise
    except Exception as exc:  # ValueError, SyntaxError, tokenize.TokenError, ...
        raise MapFormatError(f"{path}: not a valid .npy file ({type(exc).__name__}: {exc})") from None


# -- writing -----------------------------------------------------------------------------
def save_map(grid: GridMap, path, *, overwrite: bool = False) -> Path:
    """Write ``grid`` as a ROS map_server pair: ``name.yaml`` and ``name.pgm``.

    Free cells are written 254, occupied 0 and unknown (non-free cells the map marks
    unknown) 205, as ROS map_saver does, so :func:`load_map` reads the same map back.
    Both files are written to temporary names and renamed into place, the YAML last.
    Returns the YAML path.
    """
    if not isinstance(grid, GridMap):
        raise InputError(f"grid: expected a GridMap, got {describe(grid)}")
    if not isinstance(path, (str, os.PathLike)) or "\0" in str(path):
        raise InputError(f"path: expected a file path, got {describe(path)}")
    path = Path(path)
    if path.suffix.lower() not in YAML_SUFFIXES:
        raise InputError(f"path: expected a file name ending in .yaml, got {str(path)!r}")
    overwrite = flag(overwrite, "overwrite")
    image_path = path.with_suffix(".pgm")
    refuse_existing(path, overwrite)
    refuse_existing(image_path, overwrite)
    pixels = np.full(grid.shape, PGM_OCCUPIED, dtype=np.uint8)
    if grid.unknown is not None:
        pixels[grid.unknown] = PGM_UNKNOWN
    pixels[grid.free] = PGM_FREE
    h, w = grid.shape
    pgm = f"P5\n# gridcov\n{w} {h}\n255\n".encode("ascii") + pixels.tobytes()
    ox, oy = grid.origin
    # double-quoted (JSON is valid YAML): a name with '#', ': ' or a leading '&' stays a name
    yaml_text = (f"image: {json.dumps(image_path.name)}\n"
                 f"resolution: {grid.resolution!r}\n"
                 f"origin: [{ox!r}, {oy!r}, 0.0]\n"
                 f"negate: 0\n"
                 f"occupied_thresh: {config.DEFAULT_OCCUPIED_THRESH}\n"
                 f"free_thresh: {config.DEFAULT_FREE_THRESH}\n"
                 f"mode: trinary\n")
    try:
        with atomic_path(image_path, overwrite=overwrite) as tmp:
            tmp.write_bytes(pgm)
        with atomic_path(path, overwrite=overwrite) as tmp:
            tmp.write_text(yaml_text, encoding="utf-8")
    except OutputExistsError:
        raise
    except OSError as exc:
        raise MapFileError(f"{exc.filename or path}: cannot write the map ({exc.strerror or exc})") from None
    return path


__all__ = ["load_map", "save_map", "read_image_pixels", "read_image_channels", "occupancy_classes", "IMAGE_FORMATS"]
