"""Safe by construction: no shell, no pickles, YAML loaded safely, an image named by a
YAML resolved beside it and read only as an image, decompression bombs refused by the
cell limit before anything large is allocated.

The first group reads gridcov's source (its syntax tree, not its text) so that a later
change cannot bring a shell or an unpickler back unnoticed.
"""

from __future__ import annotations

import ast
import os
import pickle
import struct
import zlib
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

import gridcov
from gridcov import CellLimitError, MapFileError, MapFormatError, load_map

from conftest import MAPS, ROOT

PACKAGE = ROOT / "gridcov"
SOURCES = sorted(PACKAGE.rglob("*.py"))

FORBIDDEN_MODULES = {"subprocess", "pickle", "cPickle", "_pickle", "marshal", "shelve", "dill",
                     "cloudpickle", "pty", "commands"}
FORBIDDEN_CALLS = {"eval", "exec", "__import__", "os.system", "os.popen", "os.execv", "os.execve",
                   "os.execl", "os.execlp", "os.execvp", "os.spawnl", "os.spawnv", "os.posix_spawn",
                   "yaml.load", "yaml.load_all", "yaml.full_load", "yaml.full_load_all",
                   "yaml.unsafe_load", "yaml.unsafe_load_all", "tempfile.mktemp",
                   "numpy.lib.format.read_array", "np.lib.format.read_array"}
NUMPY_LOADS = {"np.load", "numpy.load"}   # allowed only with allow_pickle=False written out
FORBIDDEN_NAMES = {"Loader", "FullLoader", "UnsafeLoader", "UnsafeConstructor"}


def dotted(node) -> str:
    if isinstance(node, ast.Name):
        return node.id
    if isinstance(node, ast.Attribute):
        return f"{dotted(node.value)}.{node.attr}"
    return ""


def findings(source: Path) -> list[str]:
    tree = ast.parse(source.read_text(), filename=str(source))
    label = source.relative_to(ROOT) if source.is_relative_to(ROOT) else source
    found = []
    for node in ast.walk(tree):
        where = f"{label}:{getattr(node, 'lineno', '?')}"
        if isinstance(node, ast.Import):
            found += [f"{where} imports {a.name}" for a in node.names if a.name.split(".")[0] in FORBIDDEN_MODULES]
        elif isinstance(node, ast.ImportFrom) and (node.module or "").split(".")[0] in FORBIDDEN_MODULES:
            found.append(f"{where} imports from {node.module}")
        elif isinstance(node, ast.Call):
            name = dotted(node.func)
            if name in FORBIDDEN_CALLS or name.split(".")[-1] in ("system", "popen", "unsafe_load"):
                found.append(f"{where} calls {name}")
            if name in NUMPY_LOADS and not any(
                    kw.arg == "allow_pickle" and isinstance(kw.value, ast.Constant) and kw.value.value is False
                    for kw in node.keywords):
                found.append(f"{where} calls {name} without allow_pickle=False")
            for kw in node.keywords:
                if kw.arg == "shell" and not (isinstance(kw.value, ast.Constant) and kw.value.value is False):
                    found.append(f"{where} passes shell=")
                if kw.arg == "allow_pickle" and not (isinstance(kw.value, ast.Constant) and kw.value.value is False):
                    found.append(f"{where} passes allow_pickle other than False")
                if kw.arg == "Loader":
                    found.append(f"{where} passes a YAML Loader")
        elif isinstance(node, ast.Attribute) and node.attr in FORBIDDEN_NAMES and dotted(node.value) == "yaml":
            found.append(f"{where} uses yaml.{node.attr}")
    return found


def test_sources_found():
    names = {p.name for p in SOURCES}
    assert {"maps.py", "grid.py", "partition.py", "coverage.py", "dijkstra.py"} <= names


@pytest.mark.parametrize("source", SOURCES, ids=lambda p: str(p.relative_to(PACKAGE)))
def test_no_shell_no_pickle_no_unsafe_yaml(source):
    assert findings(source) == []


def test_the_scan_catches_what_it_forbids(tmp_path):
    bad = tmp_path / "bad.py"
    bad.write_text("import subprocess, yaml\nimport numpy as np\nfrom pickle import loads\n"
                   "subprocess.run('ls', shell=True)\nos.system('ls')\nyaml.load(text, Loader=yaml.Loader)\n"
                   "yaml.unsafe_load(text)\nnp.load(path)\nnp.load(path, allow_pickle=True)\neval('1')\n")
    text = "\n".join(findings(bad))
    for expected in ("imports subprocess", "imports from pickle", "passes shell=", "calls os.system",
                     "calls yaml.load", "passes a YAML Loader", "uses yaml.Loader", "calls yaml.unsafe_load",
                     "calls np.load", "allow_pickle other than False", "calls eval"):
        assert expected in text, expected


def test_the_only_yaml_parser_is_safe_load():
    calls = [dotted(n.func) for p in SOURCES for n in ast.walk(ast.parse(p.read_text()))
             if isinstance(n, ast.Call) and dotted(n.func).startswith("yaml.")]
    assert calls and set(calls) == {"yaml.safe_load"}


# -- YAML: safe, and its image beside it, read only as an image ----------------------------
def _pgm(path: Path, values) -> Path:
    arr = np.asarray(values, np.uint8)
    path.write_bytes(b"P5\n%d %d\n255\n" % (arr.shape[1], arr.shape[0]) + arr.tobytes())
    return path


@pytest.mark.parametrize("payload", [
    "!!python/object/apply:os.system ['touch {marker}']",
    "!!python/object/apply:builtins.open ['{marker}', 'w']",
    "!!python/object/new:builtins.open ['{marker}', 'w']",
    "!!python/name:os.system",
])
def test_yaml_python_tags_are_never_constructed(tmp_path, payload):
    marker = tmp_path / "marker"
    _pgm(tmp_path / "a.pgm", [[254]])
    for text in (payload.format(marker=marker) + "\n",
                 f"image: a.pgm\nresolution: {payload.format(marker=marker)}\norigin: [0, 0, 0]\n"):
        (tmp_path / "m.yaml").write_text(text)
        with pytest.raises(MapFormatError, match="not valid YAML"):
            load_map(tmp_path / "m.yaml")
    assert not marker.exists()


def test_image_resolves_beside_the_yaml_not_the_working_folder(tmp_path, monkeypatch):
    (tmp_path / "maps" / "site").mkdir(parents=True)
    _pgm(tmp_path / "maps" / "floor.pgm", [[254, 0]])          # the one the YAML means
    _pgm(tmp_path / "floor.pgm", [[0, 254]])                    # a decoy in the working folder
    (tmp_path / "maps" / "site" / "m.yaml").write_text("image: ../floor.pgm\nresolution: 1\norigin: [0, 0, 0]\n")
    monkeypatch.chdir(tmp_path / "maps" / "site")
    (tmp_path / "maps" / "site" / "floor.pgm").write_bytes(b"not an image")  # and one beside the cwd
    monkeypatch.chdir(tmp_path)
    grid = load_map(Path("maps/site/m.yaml"))
    assert grid.free.tolist() == [[True, False]]


@pytest.mark.parametrize("target, error, message", [
    ("/etc/passwd", MapFormatError, "Pillow cannot identify"),
    ("m.yaml", MapFormatError, "Pillow cannot identify"),             # itself: no recursion
    ("room.map", MapFormatError, "Pillow cannot identify"),           # a map, but not an image
    ("grid.npy", MapFormatError, "Pillow cannot identify"),
    ("/dev/urandom", MapFileError, "got a special file"),
    ("/proc", MapFileError, "got a folder"),
])
def test_yaml_image_is_read_only_as_an_image(tmp_path, target, error, message):
    (tmp_path / "room.map").write_text("type octile\nheight 1\nwidth 2\nmap\n..\n")
    np.save(tmp_path / "grid.npy", np.ones((2, 2), bool))
    (tmp_path / "m.yaml").write_text(f"image: {target}\nresolution: 1\norigin: [0, 0, 0]\n")
    with pytest.raises(error, match=message) as info:
        load_map(tmp_path / "m.yaml")
    assert "root:" not in str(info.value)  # nothing of the file's content is echoed


def test_loading_writes_nothing(tmp_path):
    for name in ("paper_square.yaml", "paper_square.pgm"):
        (tmp_path / name).write_bytes((MAPS / name).read_bytes())
    before = sorted(os.listdir(tmp_path))
    load_map(tmp_path / "paper_square.yaml")
    assert sorted(os.listdir(tmp_path)) == before


# -- .npy: never a pickle ----------------------------------------------------------------
class _CreatesMarker:
    def __init__(self, marker):
        self.marker = str(marker)

    def __reduce__(self):
        return (open, (self.marker, "w"))


def test_pickled_npy_is_never_unpickled(tmp_path):
    marker = tmp_path / "marker"
    np.save(tmp_path / "obj.npy", np.array([[_CreatesMarker(marker)]], dtype=object), allow_pickle=True)
    (tmp_path / "raw.npy").write_bytes(pickle.dumps(_CreatesMarker(marker)))
    with pytest.raises(MapFormatError, match="object arrays are never loaded"):
        load_map(tmp_path / "obj.npy")
    with pytest.raises(MapFormatError, match="not a valid .npy file"):
        load_map(tmp_path / "raw.npy")
    assert not marker.exists()
    # the marker works: a careless np.load would have made it
    np.load(tmp_path / "obj.npy", allow_pickle=True)[0, 0].close()
    assert marker.exists()


# -- decompression bombs -------------------------------------------------------------------
def _chunk(kind: bytes, body: bytes) -> bytes:
    return struct.pack(">I", len(body)) + kind + body + struct.pack(">I", zlib.crc32(kind + body))


def _png(width: int, height: int, idat: bytes, extra: bytes = b"") -> bytes:
    ihdr = struct.pack(">IIBB3s", width, height, 8, 0, b"\0\0\0")
    return (b"\x89PNG\r\n\x1a\n" + _chunk(b"IHDR", ihdr) + extra + _chunk(b"IDAT", idat)
            + _chunk(b"IEND", b""))


def _peak_growth(func):
    """Resident high-water growth while func runs (Linux), and what it raised."""
    with open("/proc/self/clear_refs", "w") as fh:
        fh.write("5")
    base = _status("VmRSS")
    try:
        func()
        raised = None
    except gridcov.GridcovError as exc:
        raised = exc
    return _status("VmHWM") - base, raised


def _status(key):
    with open("/proc/self/status") as fh:
        return next(int(line.split()[1]) * 1024 for line in fh if line.startswith(key))


needs_vmhwm = pytest.mark.skipif(not os.path.exists("/proc/self/clear_refs"), reason="Linux only")


@needs_vmhwm
@pytest.mark.parametrize("width, height", [(100_000, 100_000), (2 ** 31 - 1, 2), (70_000, 1_000)])
def test_png_bomb_over_the_cell_limit_is_refused_before_decoding(tmp_path, width, height):
    path = tmp_path / "bomb.png"
    path.write_bytes(_png(width, height, zlib.compress(b"\0" * (32 << 20), 9)))  # 32 KB on disk
    assert path.stat().st_size < 64 * 1024
    peak, raised = _peak_growth(lambda: load_map(path))
    assert isinstance(raised, CellLimitError) and "exceeds the cell limit" in str(raised)
    assert peak < 8 * 2 ** 20


@needs_vmhwm
def test_bomb_within_the_limit_costs_no_more_than_a_real_map_of_its_size(tmp_path):
    path = tmp_path / "bomb.png"
    path.write_bytes(_png(8192, 8192, zlib.compress(b"\0" * (8 << 20), 9)))  # rows run out early
    peak, raised = _peak_growth(lambda: load_map(path))
    assert isinstance(raised, MapFormatError)
    assert peak <= 5 * 8192 * 8192 + 8 * 2 ** 20  # the gray-image figure of gridcov/maps.py


@needs_vmhwm
def test_text_chunk_bomb_is_not_inflated(tmp_path):
    text = _chunk(b"zTXt", b"comment\0\0" + zlib.compress(b"x" * (256 << 20), 9))
    path = tmp_path / "text.png"
    path.write_bytes(_png(2, 2, zlib.compress(b"\0\xfe\xfe\0\xfe\xfe"), extra=text))
    peak, raised = _peak_growth(lambda: load_map(path))
    assert peak < 64 * 2 ** 20   # Pillow stops inflating text chunks at 1 MB


@pytest.mark.parametrize("make", ["pgm", "npy", "movingai", "yaml", "tiff"])
def test_every_loader_checks_the_limit_before_reading_pixels(tmp_path, make, monkeypatch):
    big = (60_000, 50_000)
    if make == "pgm":
        path = tmp_path / "m.pgm"
        path.write_bytes(b"P5\n%d %d\n255\n" % (big[1], big[0]) + b"\xfe" * 100)
    elif make == "npy":
        path = tmp_path / "m.npy"
        header = "{'descr': '|b1', 'fortran_order': False, 'shape': (%d, %d), }" % big
        text = header.encode() + b" " * (-(len(header) + 11) % 64) + b"\n"
        path.write_bytes(b"\x93NUMPY\x01\x00" + struct.pack("<H", len(text)) + text + b"\x01" * 100)
    elif make == "movingai":
        path = tmp_path / "m.map"
        path.write_text(f"type octile\nheight {big[0]}\nwidth {big[1]}\nmap\n....\n")
    elif make == "yaml":
        (tmp_path / "bomb.png").write_bytes(_png(big[1], big[0], zlib.compress(b"\0" * 1000)))
        path = tmp_path / "m.yaml"
        path.write_text("image: bomb.png\nresolution: 0.05\norigin: [0, 0, 0]\n")
    else:
        path = tmp_path / "m.tif"
        Image.new("L", (4, 4)).save(path)
        data = bytearray(path.read_bytes())
        # ImageWidth (256) and ImageLength (257) entries of the first IFD, type SHORT/LONG
        offset = struct.unpack("<I", data[4:8])[0]
        count = struct.unpack("<H", data[offset:offset + 2])[0]
        for i in range(count):
            entry = offset + 2 + 12 * i
            tag, kind = struct.unpack("<HH", data[entry:entry + 4])
            if tag in (256, 257):
                data[entry + 2:entry + 4] = struct.pack("<H", 4)  # LONG
                data[entry + 8:entry + 12] = struct.pack("<I", big[1] if tag == 256 else big[0])
        path.write_bytes(bytes(data))
    with pytest.raises(CellLimitError, match=f"{big[0]} x {big[1]} = {big[0] * big[1]} cells exceeds"):
        load_map(path)
    # and max_cells= / config.MAX_CELLS move the limit for every loader alike
    with pytest.raises(CellLimitError, match="cell limit of 10"):
        load_map(MAPS / "paper_square.yaml", max_cells=10)
    monkeypatch.setattr(gridcov.config, "MAX_CELLS", 10)
    for name in ("paper_square.pgm", "movingai/den001d.map"):
        with pytest.raises(CellLimitError, match="cell limit of 10"):
            load_map(MAPS / name)


def test_pillow_limit_is_restored_after_loading(tmp_path):
    saved = Image.MAX_IMAGE_PIXELS
    load_map(MAPS / "paper_square.pgm")
    (tmp_path / "bad.png").write_bytes(b"\x89PNG\r\n\x1a\n garbage")
    with pytest.raises(MapFormatError):
        load_map(tmp_path / "bad.png")
    assert Image.MAX_IMAGE_PIXELS == saved


def test_the_scan_lets_a_pickle_free_load_through(tmp_path):
    ok = tmp_path / "ok.py"
    ok.write_text("import numpy as np\nwith np.load(path, allow_pickle=False) as z:\n    pass\n")
    assert findings(ok) == []
