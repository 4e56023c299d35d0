"""Maps from ROS 1 and ROS 2 bags (sqlite3 and MCAP), written here with rosbags and read
back cell for cell; and the Nav2 waypoint files of ``gridcov run --waypoints``."""

from __future__ import annotations

import json

import numpy as np
import pytest
import yaml

from gridcov import load_map
from gridcov.cli import main
from gridcov.errors import InputError, MapFormatError
from gridcov.ros import read_bag_map
from gridcov.ros.waypoints import thinned_path, write_waypoints

from ros_support import require

T0_NS = 1_700_000_000 * 10 ** 9


def random_values(rng, h, w):
    """Occupancy values as map_server and SLAM publish them, plus in-between values."""
    return rng.choice(np.array([0, 0, 0, 100, -1, 10, 19, 20, 50, 65, 66, 101], dtype=np.int8), size=(h, w))


def occupancy_message(typestore, values, resolution, origin, ros1=False):
    """A nav_msgs/OccupancyGrid with ``values`` (H, W) given with GridMap's row order
    (row 0 at the top): the message stores the bottom row first."""
    t = typestore.types
    h, w = values.shape
    header_fields = dict(stamp=t["builtin_interfaces/msg/Time"](sec=1, nanosec=0), frame_id="map")
    if ros1:
        header_fields["seq"] = 0
    pose = t["geometry_msgs/msg/Pose"](position=t["geometry_msgs/msg/Point"](x=origin[0], y=origin[1], z=0.0),
                                       orientation=t["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=0.0, w=1.0))
    info = t["nav_msgs/msg/MapMetaData"](map_load_time=t["builtin_interfaces/msg/Time"](sec=1, nanosec=0),
                                         resolution=resolution, width=w, height=h, origin=pose)
    return t["nav_msgs/msg/OccupancyGrid"](header=t["std_msgs/msg/Header"](**header_fields), info=info,
                                           data=np.ascontiguousarray(np.flipud(values)).reshape(-1))


def write_bag(path, kind, maps, topic="/map", extra_topic=True):
    """A bag of ``kind`` ("sqlite3", "mcap", "ros1") holding ``maps``: (seconds, values,
    resolution, origin) on ``topic``, and a std_msgs/String on /chatter."""
    require("rosbags")
    from rosbags.typesys import Stores, get_typestore

    occ_type = "nav_msgs/msg/OccupancyGrid"
    if kind == "ros1":
        from rosbags.rosbag1 import Writer

        ts = get_typestore(Stores.ROS1_NOETIC)
        writer = Writer(path)
        serialize = ts.serialize_ros1
    else:
        from rosbags.rosbag2 import StoragePlugin, Writer

        ts = get_typestore(Stores.ROS2_HUMBLE)
        plugin = StoragePlugin.MCAP if kind == "mcap" else StoragePlugin.SQLITE3
        writer = Writer(path, version=9, storage_plugin=plugin)
        serialize = ts.serialize_cdr
    with writer:
        conn = writer.add_connection(topic, occ_type, typestore=ts)
        if extra_topic:
            chat = writer.add_connection("/chatter", "std_msgs/msg/String", typestore=ts)
            writer.write(chat, T0_NS, serialize(ts.types["std_msgs/msg/String"](data="hello"), "std_msgs/msg/String"))
        for seconds, values, resolution, origin in maps:
            msg = occupancy_message(ts, values, resolution, origin, ros1=kind == "ros1")
            writer.write(conn, T0_NS + int(seconds * 1e9), serialize(msg, occ_type))


def expected_masks(values):
    """The rule, cell by cell: free below 19.6 %, occupied above 65 %, unknown otherwise
    (and for -1 and values over 100)."""
    free = np.zeros(values.shape, bool)
    unknown = np.zeros(values.shape, bool)
    for (r, c), v in np.ndenumerate(values.astype(int)):
        if 0 <= v <= 100 and v / 100 < 0.196:
            free[r, c] = True
        elif not (0 <= v <= 100 and v / 100 > 0.65):
            unknown[r, c] = True
    return free, unknown


@pytest.fixture
def three_maps():
    rng = np.random.default_rng(4)
    return [(0.0, random_values(rng, 7, 11), 0.05, (-1.5, 2.25)),
            (10.0, random_values(rng, 9, 5), 0.1, (0.0, 0.0)),
            (20.0, random_values(rng, 13, 17), 0.25, (3.0, -4.0))]


@pytest.mark.parametrize("kind", ["sqlite3", "mcap", "ros1"])
def test_bag_maps_read_back_cell_for_cell(tmp_path, kind, three_maps):
    path = tmp_path / ("maps.bag" if kind == "ros1" else "maps")
    write_bag(path, kind, three_maps)
    for at, index in [(None, 2), (0.0, 0), (9.999, 0), (10.0, 1), (15.0, 1), (1e6, 2)]:
        grid, source = read_bag_map(path, at=at, with_source=True)
        _, values, resolution, origin = three_maps[index]
        free, unknown = expected_masks(values)
        assert source.index == index and source.count == 3
        assert grid.shape == values.shape
        assert np.array_equal(grid.free, free)
        assert np.array_equal(grid.unknown, unknown)
        assert grid.resolution == resolution and grid.origin == origin
    # load_map dispatches on bags, with the reading options
    same = load_map(path, topic="/map", at=12.0, unknown="free")
    free, unknown = expected_masks(three_maps[1][1])
    assert np.array_equal(same.free, free | unknown)


def test_ros2_bag_file_inside_its_folder(tmp_path, three_maps):
    path = tmp_path / "maps"
    write_bag(path, "mcap", three_maps[:1])
    (storage,) = list(path.glob("*.mcap"))
    assert np.array_equal(load_map(storage).free, expected_masks(three_maps[0][1])[0])


def test_bag_errors_are_one_line(tmp_path, three_maps):
    path = tmp_path / "maps"
    write_bag(path, "sqlite3", three_maps[1:])
    with pytest.raises(MapFormatError, match=r"no topic /grid in the bag \(topics with an OccupancyGrid: /map\)"):
        read_bag_map(path, topic="/grid")
    with pytest.raises(MapFormatError, match="topic /chatter carries std_msgs/msg/String"):
        read_bag_map(path, topic="/chatter")
    with pytest.raises(InputError, match=r"at: no message on /map at or before 5 s \(the first is at 10.000 s\)"):
        read_bag_map(path, at=5.0)
    with pytest.raises(InputError, match="do not apply to a bag"):
        load_map(path, resolution=0.1)
    (tmp_path / "empty").mkdir()
    with pytest.raises(MapFormatError, match="not a ROS 2 bag"):
        read_bag_map(tmp_path / "empty")


def test_rotated_grid_is_refused(tmp_path):
    require("rosbags")
    from rosbags.rosbag2 import Writer
    from rosbags.typesys import Stores, get_typestore

    ts = get_typestore(Stores.ROS2_HUMBLE)
    msg = occupancy_message(ts, np.zeros((3, 3), np.int8), 0.1, (0.0, 0.0))
    msg.info.origin.orientation.z, msg.info.origin.orientation.w = np.sin(0.25), np.cos(0.25)
    with Writer(tmp_path / "rot", version=9) as writer:
        conn = writer.add_connection("/map", "nav_msgs/msg/OccupancyGrid", typestore=ts)
        writer.write(conn, T0_NS, ts.serialize_cdr(msg, "nav_msgs/msg/OccupancyGrid"))
    with pytest.raises(MapFormatError, match="rotated"):
        read_bag_map(tmp_path / "rot")


def test_cli_info_on_a_bag(tmp_path, capsys, three_maps):
    path = tmp_path / "maps.bag"
    write_bag(path, "ros1", three_maps)
    assert main(["info", str(path), "--topic", "/map", "--at", "12", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert (out["rows"], out["cols"], out["resolution_m"]) == (9, 5, 0.1)
    assert out["bag"]["message"] == 1 and out["bag"]["offset_s"] == 10.0
    assert main(["info", str(path)]) == 0
    assert "bag message 3 of 3 on /map, 20.000 s after" in capsys.readouterr().out
    assert main(["info", str(path), "--topic", "/nothing"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "no topic /nothing" in err
    assert main(["info", "maps/paper_square.yaml", "--at", "3"]) == 2
    assert "--topic and --at apply to ROS bags only" in capsys.readouterr().err


# -- Nav2 waypoint files ----------------------------------------------------------------------
def test_thinned_path_spacing_and_end():
    track = np.column_stack([np.linspace(0, 10, 101), np.zeros(101)])
    points = thinned_path(track, np.array([10.2, 0.0]), 2.5)
    assert np.allclose(points[:, 0], [2.5, 5.0, 7.5, 10.2]) and np.all(points[:, 1] == 0)


def test_waypoint_files_have_follow_waypoints_shape(tmp_path):
    positions = np.array([[[0.0, 0.0], [5.0, 5.0]], [[1.0, 0.0], [5.0, 4.0]], [[2.0, 0.0], [5.0, 3.0]],
                          [[2.0, 1.0], [5.0, 2.0]]])
    goals = np.array([[2.0, 2.0], [5.0, 1.0]])
    files = write_waypoints(tmp_path, goals, positions=positions, spacing=1.0, names=["a", "b"])
    assert [f.name for f in files] == ["a.yaml", "b.yaml"]
    doc = yaml.safe_load(files[0].read_text())
    poses = doc["poses"]
    assert set(doc) == {"poses"}
    xy = [(p["pose"]["position"]["x"], p["pose"]["position"]["y"]) for p in poses]
    assert xy == [(1.0, 0.0), (2.0, 0.0), (2.0, 1.0), (2.0, 2.0)]
    for p in poses:
        assert p["header"]["frame_id"] == "map" and p["header"]["stamp"] == {"sec": 0, "nanosec": 0}
        assert set(p["pose"]) == {"position", "orientation"} and p["pose"]["position"]["z"] == 0.0
    # each pose faces the way the robot travels to it: east, east, north, north
    q = [p["pose"]["orientation"] for p in poses]
    yaws = [2 * np.arctan2(o["z"], o["w"]) for o in q]
    assert np.allclose(yaws, [0, 0, np.pi / 2, np.pi / 2])
    assert all(np.isclose(o["x"] ** 2 + o["y"] ** 2 + o["z"] ** 2 + o["w"] ** 2, 1) for o in q)
    # without a spacing only the final goal; existing files are never replaced silently
    with pytest.raises(Exception, match="exists"):
        write_waypoints(tmp_path, goals, names=["a", "b"])
    (only,) = yaml.safe_load(write_waypoints(tmp_path / "final", goals)[1].read_text())["poses"]
    assert only["pose"]["position"] == {"x": 5.0, "y": 1.0, "z": 0.0}


def test_run_writes_waypoints(tmp_path, capsys):
    out = tmp_path / "run"
    assert main(["run", "maps/paper_square.yaml", "--robots", "3", "--start", "corner", "--iterations", "5",
                 "--no-animation", "--waypoints", "--waypoint-spacing", "1.5", "--out", str(out), "-q"]) == 0
    goals = np.load(out / "trajectory" / "goals.npy")
    assert {f"waypoints/robot_{i}.yaml" for i in range(3)} <= set(json.loads((out / "summary.json").read_text())
                                                                    ["manifest"])
    for i in range(3):
        poses = yaml.safe_load((out / "waypoints" / f"robot_{i}.yaml").read_text())["poses"]
        last = poses[-1]["pose"]["position"]
        assert (last["x"], last["y"]) == tuple(goals[-1, i])
        assert len(poses) >= 2
    assert main(["run", "maps/paper_square.yaml", "--waypoint-spacing", "1", "--out", str(tmp_path / "x")]) == 2
    assert "--waypoint-spacing goes with --waypoints" in capsys.readouterr().err
