"""The survey capture read by independent ROS 2 readers: rosbags (Reader and AnyReader, Humble and Jazzy type
stores) and mcap with mcap_ros2 decoding and CRC validation. Every message must decode."""

import subprocess
from pathlib import Path

import numpy as np
import pytest
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from rosbags.highlevel import AnyReader
from rosbags.rosbag2 import Reader
from rosbags.typesys import Stores, get_typestore

TOPICS = {
    "/survey/node": "geometry_msgs/msg/PoseStamped",
    "/tf": "tf2_msgs/msg/TFMessage",
    "/tf_static": "tf2_msgs/msg/TFMessage",
    "/camera/color/image_raw": "sensor_msgs/msg/Image",
    "/camera/aligned_depth_to_color/image_raw": "sensor_msgs/msg/Image",
    "/camera/color/camera_info": "sensor_msgs/msg/CameraInfo",
    "/map": "nav_msgs/msg/OccupancyGrid",
    "/sim/semantic/image_raw": "sensor_msgs/msg/Image",
}


@pytest.fixture(scope="module")
def capture(sstg, tmp_path_factory) -> Path:
    root = tmp_path_factory.mktemp("capture")
    world = root / "world"
    subprocess.run([str(sstg), "world", "generate", "--preset", "minival", "--scenes", "1", "--seed", "3", "--out", str(world)], check=True, capture_output=True)
    out = root / "captures"
    subprocess.run([str(sstg), "world", "survey", "--world", str(world), "--out", str(out), "--scale", "0.1"], check=True, capture_output=True)
    bags = sorted(p for p in out.iterdir() if p.is_dir())
    assert len(bags) == 1
    return bags[0]


def test_rosbags_reader_lists_every_topic(capture: Path):
    with Reader(capture) as reader:
        topics = {c.topic: c.msgtype for c in reader.connections}
        assert topics == TOPICS
        counts = {c.topic: c.msgcount for c in reader.connections}
        assert counts["/tf_static"] == 1 and counts["/map"] == 1
        nodes = counts["/survey/node"]
        for t in ("/tf", "/camera/color/image_raw", "/camera/aligned_depth_to_color/image_raw", "/camera/color/camera_info"):
            assert counts[t] == 4 * nodes


@pytest.mark.parametrize("store", [Stores.ROS2_HUMBLE, Stores.ROS2_JAZZY])
def test_anyreader_decodes_every_message(capture: Path, store):
    typestore = get_typestore(store)
    decoded = 0
    with AnyReader([capture], default_typestore=typestore) as reader:
        total = reader.message_count
        for connection, _, raw in reader.messages():
            msg = reader.deserialize(raw, connection.msgtype)
            decoded += 1
            if connection.topic == "/camera/color/camera_info":
                assert msg.k[0] > 0 and msg.width == msg.height
            if connection.topic == "/tf_static":
                frames = {(t.header.frame_id, t.child_frame_id) for t in msg.transforms}
                assert frames == {("base_link", "camera_link"), ("camera_link", "camera_color_optical_frame")}
    assert decoded == total > 0


def test_mcap_decodes_every_message_with_crc_validation(capture: Path):
    files = list(capture.glob("*.mcap"))
    assert len(files) == 1
    with open(files[0], "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()], validate_crcs=True)
        assert reader.get_header().profile == "ros2"
        summary = reader.get_summary()
        assert all(s.encoding == "ros2msg" for s in summary.schemas.values())
        n = 0
        stamps = {}
        for _, channel, message, decoded in reader.iter_decoded_messages():
            n += 1
            assert channel.metadata["offered_qos_profiles"].startswith("- history:")
            if channel.topic == "/camera/aligned_depth_to_color/image_raw":
                depth = np.frombuffer(bytes(decoded.data), dtype="<u2").reshape(decoded.height, decoded.width)
                assert decoded.encoding == "16UC1" and depth.max() < 20000
                stamps.setdefault(message.log_time, set()).add("depth")
            if channel.topic == "/camera/color/image_raw":
                assert decoded.encoding == "rgb8" and len(decoded.data) == 3 * decoded.width * decoded.height
                stamps.setdefault(message.log_time, set()).add("rgb")
            if channel.topic == "/camera/color/camera_info":
                stamps.setdefault(message.log_time, set()).add("info")
        assert n == summary.statistics.message_count
        # Colour, depth and camera info of one view share a stamp.
        assert all(v == {"rgb", "depth", "info"} for v in stamps.values())


@pytest.mark.parametrize("store", [Stores.ROS2_HUMBLE, Stores.ROS2_JAZZY])
def test_our_cdr_is_byte_identical_to_rosbags(capture: Path, store):
    """Every message rosbags decodes from our bag, rosbags re-encodes to exactly our bytes."""
    typestore = get_typestore(store)
    seen = set()
    with AnyReader([capture], default_typestore=typestore) as reader:
        for connection, _, raw in reader.messages():
            msg = reader.deserialize(raw, connection.msgtype)
            again = typestore.serialize_cdr(msg, connection.msgtype)
            assert bytes(again) == bytes(raw), f"{connection.topic} ({connection.msgtype}) differs from rosbags' encoding"
            seen.add(connection.msgtype)
    assert seen == set(TOPICS.values())
