"""A survey capture written by an independent writer (the Python `rosbags` package, MCAP storage, Humble and
Jazzy type stores) is ingested by `sstg stage ingest`, and the tables it writes are read back with polars:
nodes, views with the camera pose resolved through TF, frames with the bytes as sent. `sstg capture check`
passes such a capture, and names the fix for one laid out as a RealSense on a Nav2 robot writes it."""

import math
import struct
import subprocess
import zlib
from pathlib import Path

import numpy as np
import polars as pl
import pytest
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.typesys import Stores, get_typestore

T0 = 1_767_225_600_000_000_000
W, H = 16, 12


def png_rgb(rgb: np.ndarray) -> bytes:
    """A minimal PNG encoder (8-bit RGB, no filter), so the test needs no imaging library."""
    raw = b"".join(b"\x00" + rgb[y].tobytes() for y in range(rgb.shape[0]))
    def chunk(kind: bytes, data: bytes) -> bytes:
        return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data) & 0xFFFFFFFF)
    ihdr = struct.pack(">IIBBBBB", rgb.shape[1], rgb.shape[0], 8, 2, 0, 0, 0)
    return b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", ihdr) + chunk(b"IDAT", zlib.compress(raw)) + chunk(b"IEND", b"")


# A RealSense (realsense2_camera 4.x) on a Nav2 robot: the camera namespace doubled, bgr8 colour, base_footprint.
ROBOT = {
    "rgb": "/camera/camera/color/image_raw",
    "depth": "/camera/camera/aligned_depth_to_color/image_raw",
    "info": "/camera/camera/color/camera_info",
    "base": "base_footprint",
    "encoding": "bgr8",
}
OURS = {
    "rgb": "/camera/color/image_raw",
    "depth": "/camera/aligned_depth_to_color/image_raw",
    "info": "/camera/color/camera_info",
    "base": "base_link",
    "encoding": "rgb8",
}


def survey_shots():
    """The survey convention: three nodes 2 m apart, four views each, turned 90° apart."""
    shots = []
    for k in range(3):
        t = T0 + 1_000_000_000 + k * 3_000_000_000
        for v in range(4):
            shots.append((k, t, 1.0 + 2.0 * k, 3.0, v * math.pi / 2, t + 100_000_000 + v * 500_000_000))
    return shots


def drive_shots():
    """A robot that never publishes /survey/node: it drives along +x at 0.25 m an image, stops at x = 3 to turn
    in place (four images 90° apart), and drives on."""
    track = [(1.0 + 0.25 * i, 0.0) for i in range(8)]
    track += [(3.0, v * math.pi / 2) for v in range(4)]
    track += [(3.25 + 0.25 * i, 0.0) for i in range(8)]
    return [(None, None, x, 3.0, yaw, T0 + 1_000_000_000 + i * 200_000_000) for i, (x, yaw) in enumerate(track)]


def write_capture(path: Path, store, compressed: bool, layout: dict = OURS, shots=None) -> dict:
    ts = get_typestore(store)
    T = ts.types
    Time = T["builtin_interfaces/msg/Time"]
    Header = T["std_msgs/msg/Header"]
    Vector3, Quaternion = T["geometry_msgs/msg/Vector3"], T["geometry_msgs/msg/Quaternion"]
    Transform, TransformStamped = T["geometry_msgs/msg/Transform"], T["geometry_msgs/msg/TransformStamped"]
    TFMessage = T["tf2_msgs/msg/TFMessage"]
    Point, Pose, PoseStamped = T["geometry_msgs/msg/Point"], T["geometry_msgs/msg/Pose"], T["geometry_msgs/msg/PoseStamped"]
    Image, CompressedImage = T["sensor_msgs/msg/Image"], T["sensor_msgs/msg/CompressedImage"]
    CameraInfo, RegionOfInterest = T["sensor_msgs/msg/CameraInfo"], T["sensor_msgs/msg/RegionOfInterest"]
    OccupancyGrid, MapMetaData = T["nav_msgs/msg/OccupancyGrid"], T["nav_msgs/msg/MapMetaData"]

    def stamp(ns):
        return Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)

    def header(ns, frame):
        return Header(stamp=stamp(ns), frame_id=frame)

    def tf(ns, parent, child, xyz, q):
        return TransformStamped(
            header=header(ns, parent), child_frame_id=child,
            transform=Transform(translation=Vector3(x=xyz[0], y=xyz[1], z=xyz[2]), rotation=Quaternion(x=q[0], y=q[1], z=q[2], w=q[3])))

    # base_link -> optical: x right = -y_base, y down = -z_base, z forward = x_base.
    optical_q = (-0.5, 0.5, -0.5, 0.5)
    sent = {"nodes": [], "rgb": {}}
    with Writer(path, version=8, storage_plugin=StoragePlugin.MCAP) as w:
        rgb_topic = layout["rgb"] + "/compressed" if compressed else layout["rgb"]
        rgb_type = "sensor_msgs/msg/CompressedImage" if compressed else "sensor_msgs/msg/Image"
        c = {
            **({"node": w.add_connection("/survey/node", "geometry_msgs/msg/PoseStamped", typestore=ts)} if shots is None else {}),
            "tf": w.add_connection("/tf", "tf2_msgs/msg/TFMessage", typestore=ts),
            "tf_static": w.add_connection("/tf_static", "tf2_msgs/msg/TFMessage", typestore=ts),
            "rgb": w.add_connection(rgb_topic, rgb_type, typestore=ts),
            "depth": w.add_connection(layout["depth"], "sensor_msgs/msg/Image", typestore=ts),
            "info": w.add_connection(layout["info"], "sensor_msgs/msg/CameraInfo", typestore=ts),
            "map": w.add_connection("/map", "nav_msgs/msg/OccupancyGrid", typestore=ts),
        }

        def put(name, ns, msg, msgtype):
            w.write(c[name], ns, ts.serialize_cdr(msg, msgtype))

        put("tf_static", T0, TFMessage(transforms=[
            tf(T0, layout["base"], "camera_link", (0.0, 0.0, 1.25), (0.0, 0.0, 0.0, 1.0)),
            tf(T0, "camera_link", "camera_color_optical_frame", (0.0, 0.0, 0.0), optical_q),
        ]), "tf2_msgs/msg/TFMessage")
        grid = OccupancyGrid(
            header=header(T0, "map"),
            info=MapMetaData(map_load_time=stamp(T0), resolution=0.1, width=100, height=80,
                             origin=Pose(position=Point(x=-1.0, y=-1.0, z=0.0), orientation=Quaternion(x=0.0, y=0.0, z=0.0, w=1.0))),
            data=np.zeros(100 * 80, dtype=np.int8))
        put("map", T0, grid, "nav_msgs/msg/OccupancyGrid")
        rng = np.random.default_rng(0)
        opened = set()
        for n, (k, t, x, y, yaw, s) in enumerate(shots or survey_shots()):
            # Survey shots carry their node (k) and its /survey/node stamp (t); a trajectory's carry neither.
            if k is not None and k not in opened:
                opened.add(k)
                sent["nodes"].append((x, y))
                put("node", t, PoseStamped(header=header(t, "map"), pose=Pose(position=Point(x=x, y=y, z=0.0),
                    orientation=Quaternion(x=0.0, y=0.0, z=0.0, w=1.0))), "geometry_msgs/msg/PoseStamped")
            key = (k, n % 4) if k is not None else s
            put("tf", s, TFMessage(transforms=[tf(s, "map", layout["base"], (x, y, 0.0), (0.0, 0.0, math.sin(yaw / 2), math.cos(yaw / 2)))]),
                "tf2_msgs/msg/TFMessage")
            rgb = rng.integers(0, 255, size=(H, W, 3), dtype=np.uint8)
            if compressed:
                data = png_rgb(rgb)
                put("rgb", s, CompressedImage(header=header(s, "camera_color_optical_frame"), format="png",
                    data=np.frombuffer(data, dtype=np.uint8)), "sensor_msgs/msg/CompressedImage")
                sent["rgb"][key] = data
            else:
                put("rgb", s, Image(header=header(s, "camera_color_optical_frame"), height=H, width=W, encoding=layout["encoding"],
                    is_bigendian=0, step=3 * W, data=rgb.reshape(-1)), "sensor_msgs/msg/Image")
                sent["rgb"][key] = rgb.tobytes()
            depth = np.full((H, W), 2.0, dtype=np.float32)
            put("depth", s, Image(header=header(s, "camera_color_optical_frame"), height=H, width=W, encoding="32FC1",
                is_bigendian=0, step=4 * W, data=depth.view(np.uint8).reshape(-1)), "sensor_msgs/msg/Image")
            f = W / 2.0
            info = CameraInfo(header=header(s, "camera_color_optical_frame"), height=H, width=W, distortion_model="plumb_bob",
                d=np.zeros(5), k=np.array([f, 0, W / 2 - 0.5, 0, f, H / 2 - 0.5, 0, 0, 1], dtype=np.float64),
                r=np.eye(3).reshape(-1), p=np.zeros(12), binning_x=0, binning_y=0,
                roi=RegionOfInterest(x_offset=0, y_offset=0, height=0, width=0, do_rectify=False))
            put("info", s, info, "sensor_msgs/msg/CameraInfo")
    return sent


@pytest.mark.parametrize("store,compressed", [(Stores.ROS2_HUMBLE, False), (Stores.ROS2_JAZZY, True)])
def test_sstg_ingests_a_rosbags_capture(sstg, tmp_path, store, compressed):
    bag = tmp_path / "survey"
    sent = write_capture(bag, store, compressed)
    run = tmp_path / "run"
    out = subprocess.run([str(sstg), "stage", "ingest", "--capture", str(bag), "--out", str(run)], capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
    nodes = pl.read_parquet(run / "nodes" / "**" / "*.parquet", hive_partitioning=True).sort("node_id")
    assert [(r["x_m"], r["y_m"]) for r in nodes.iter_rows(named=True)] == sent["nodes"]
    assert nodes["scene_id"].unique().to_list() == ["survey"]
    views = pl.read_parquet(run / "views" / "**" / "*.parquet", hive_partitioning=True).sort(["node_id", "view_index"])
    assert views.height == 12
    for r in views.iter_rows(named=True):
        x, y = sent["nodes"][r["node_id"]]
        assert (r["camera_x_m"], r["camera_y_m"], r["camera_z_m"]) == pytest.approx((x, y, 1.25))
        assert r["yaw_offset_deg"] == pytest.approx(90.0 * r["view_index"])
        assert r["hfov_deg"] == pytest.approx(90.0)
        # The optical z axis (third column of R) points along the base heading.
        qx, qy, qz, qw = r["camera_qx"], r["camera_qy"], r["camera_qz"], r["camera_qw"]
        zx, zy = 2 * (qx * qz + qw * qy), 2 * (qy * qz - qw * qx)
        yaw = math.radians(r["yaw_offset_deg"])
        assert (zx, zy) == pytest.approx((math.cos(yaw), math.sin(yaw)), abs=1e-9)
    frames = pl.read_parquet(run / "frames" / "**" / "*.parquet", hive_partitioning=True)
    for r in frames.iter_rows(named=True):
        assert r["rgb"] == sent["rgb"][(r["node_id"], r["view_index"])]
        assert r["rgb_encoding"] == ("png" if compressed else "rgb8")
        assert np.frombuffer(r["depth"], dtype="<f4").tolist() == [2.0] * (W * H)
    scenes = pl.read_parquet(run / "scenes" / "**" / "*.parquet", hive_partitioning=True)
    assert scenes["source"].to_list() == ["robot_capture"]
    # The bare .mcap file works too.
    mcap = next(bag.glob("*.mcap"))
    out = subprocess.run([str(sstg), "stage", "ingest", "--capture", str(mcap), "--scene", "survey", "--out", str(tmp_path / "run2")],
                         capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
    again = pl.read_parquet(tmp_path / "run2" / "views" / "**" / "*.parquet", hive_partitioning=True).sort(["node_id", "view_index"])
    assert again.equals(views)


def test_capture_check_passes_ours_and_names_the_fix_for_a_robot_layout(sstg, tmp_path):
    """`sstg capture check` on rosbags-written bags: our layout passes; a RealSense/Nav2 layout fails with the
    exact --set lines, and after them it passes and ingests the same nodes."""
    ours = tmp_path / "ours"
    write_capture(ours, Stores.ROS2_HUMBLE, False)
    out = subprocess.run([str(sstg), "capture", "check", str(ours)], capture_output=True, text=True)
    assert out.returncode == 0, out.stdout + out.stderr
    assert "ingest keeps 3 nodes and 12 views" in out.stdout

    robot = tmp_path / "robot"
    sent = write_capture(robot, Stores.ROS2_JAZZY, False, ROBOT)
    out = subprocess.run([str(sstg), "capture", "check", str(robot)], capture_output=True, text=True)
    assert out.returncode == 2, out.stdout + out.stderr
    lines = out.stdout.splitlines()
    fix = lines[lines.index("likely fix (sstg capture check / sstg stage ingest):") + 1].split()
    assert fix == ["--set", "base_frame=base_footprint", "--set", "topics.camera_info=" + ROBOT["info"],
                   "--set", "topics.depth=" + ROBOT["depth"], "--set", "topics.rgb=" + ROBOT["rgb"]], fix
    out = subprocess.run([str(sstg), "capture", "check", str(robot), *fix], capture_output=True, text=True)
    assert out.returncode == 0, out.stdout + out.stderr
    run = tmp_path / "run"
    out = subprocess.run([str(sstg), "stage", "ingest", "--capture", str(robot), "--out", str(run), *fix],
                         capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
    nodes = pl.read_parquet(run / "nodes" / "**" / "*.parquet", hive_partitioning=True).sort("node_id")
    assert [(r["x_m"], r["y_m"]) for r in nodes.iter_rows(named=True)] == sent["nodes"]
    frames = pl.read_parquet(run / "frames" / "**" / "*.parquet", hive_partitioning=True)
    # bgr8 is stored as rgb8: the same pixels with the channels swapped.
    assert frames["rgb_encoding"].unique().to_list() == ["rgb8"]
    for r in frames.iter_rows(named=True):
        got = np.frombuffer(r["rgb"], dtype=np.uint8).reshape(H, W, 3)
        bgr = np.frombuffer(sent["rgb"][(r["node_id"], r["view_index"])], dtype=np.uint8).reshape(H, W, 3)
        assert (got == bgr[..., ::-1]).all()


def test_a_robot_with_no_node_topic_maps_from_its_trajectory(sstg, tmp_path):
    """A RealSense/Nav2 layout with no /survey/node (bgr8 colour, 32FC1 depth, base_footprint), driving with one
    stop to turn in place: `capture check` names every fix, `nodes=trajectory` among them; after them it passes,
    and ingest makes nodes from the map -> base_footprint track: every 0.8 m of path while driving (the first
    image at or past it), the stop one node with four views."""
    robot = tmp_path / "robot"
    sent = write_capture(robot, Stores.ROS2_JAZZY, False, ROBOT, drive_shots())
    out = subprocess.run([str(sstg), "capture", "check", str(robot)], capture_output=True, text=True)
    assert out.returncode == 2, out.stdout + out.stderr
    lines = out.stdout.splitlines()
    fix = lines[lines.index("likely fix (sstg capture check / sstg stage ingest):") + 1].split()
    assert fix == ["--set", "base_frame=base_footprint", "--set", "nodes=trajectory",
                   "--set", "topics.camera_info=" + ROBOT["info"], "--set", "topics.depth=" + ROBOT["depth"],
                   "--set", "topics.rgb=" + ROBOT["rgb"]], fix
    out = subprocess.run([str(sstg), "capture", "check", str(robot), *fix], capture_output=True, text=True)
    assert out.returncode == 0, out.stdout + out.stderr
    assert "ingest keeps 5 nodes and 8 views" in out.stdout, out.stdout
    run = tmp_path / "run"
    out = subprocess.run([str(sstg), "stage", "ingest", "--capture", str(robot), "--out", str(run), *fix],
                         capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
    nodes = pl.read_parquet(run / "nodes" / "**" / "*.parquet", hive_partitioning=True).sort("node_id")
    assert [(r["x_m"], r["y_m"]) for r in nodes.iter_rows(named=True)] == [(1.0, 3.0), (2.0, 3.0), (3.0, 3.0), (3.25, 3.0), (4.25, 3.0)]
    views = pl.read_parquet(run / "views" / "**" / "*.parquet", hive_partitioning=True).sort(["node_id", "view_index"])
    assert [(r["node_id"], r["view_index"]) for r in views.iter_rows(named=True)] == [
        (0, 0), (1, 0), (2, 0), (2, 1), (2, 2), (2, 3), (3, 0), (4, 0)]
    for r in views.iter_rows(named=True):
        assert r["yaw_offset_deg"] == pytest.approx(90.0 * r["view_index"])
    # Each view's frame holds the image taken at its stamp (bgr8 stored as rgb8).
    frames = pl.read_parquet(run / "frames" / "**" / "*.parquet", hive_partitioning=True)
    assert frames.height == 8
    for r in frames.iter_rows(named=True):
        got = np.frombuffer(r["rgb"], dtype=np.uint8).reshape(H, W, 3)
        bgr = np.frombuffer(sent["rgb"][r["stamp_ns"]], dtype=np.uint8).reshape(H, W, 3)
        assert (got == bgr[..., ::-1]).all()
    # The twelve images between offsets are counted in the stage's report, not lost silently.
    assert "between_offsets 12" in out.stdout + out.stderr, out.stdout + out.stderr
    # The route graph for Nav2's Route Server: the robot's own nodes, joined by the topology's edge rule on the
    # capture's /map (the run has no topology of its own).
    import json
    graph = tmp_path / "graph.geojson"
    out = subprocess.run([str(sstg), "export", "route-graph", "--run", str(run), "--scene", "robot", "-o", str(graph)],
                         capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
    features = json.loads(graph.read_text())["features"]
    points = [f for f in features if f["geometry"]["type"] == "Point"]
    lines = [f for f in features if f["geometry"]["type"] == "MultiLineString"]
    assert len(points) == 5 and lines, out.stdout
    # Each edge in both directions, between nodes that exist.
    ids = {f["properties"]["id"] for f in points}
    assert all(f["properties"]["startid"] in ids and f["properties"]["endid"] in ids for f in lines)
    assert len(lines) % 2 == 0
