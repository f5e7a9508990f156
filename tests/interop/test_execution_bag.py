"""The execution bags (`sstg nav --bag`, `sstg execute`) read by independent ROS 2 readers: rosbags Reader and
AnyReader under the Humble and Jazzy type stores, and mcap with mcap_ros2 decoding and CRC validation. Every message
decodes, our CDR is byte-identical to rosbags' encoder, the QoS strings of metadata.yaml and the MCAP channels agree,
and the goal poses read back equal what `visits` says. Unservable requests exit non-zero and leave no bag."""

import json
import math
import subprocess
from pathlib import Path

import polars as pl
import pytest
from ruamel.yaml import YAML
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from rosbags.highlevel import AnyReader
from rosbags.rosbag2 import Reader
from rosbags.typesys import Stores, get_typestore

TOPICS = {
    "/tf_static": "tf2_msgs/msg/TFMessage",
    "/sstg/events": "std_msgs/msg/String",
    "/sstg/candidates": "visualization_msgs/msg/MarkerArray",
    "/plan": "nav_msgs/msg/Path",
    "/goal_pose": "geometry_msgs/msg/PoseStamped",
    "/map": "nav_msgs/msg/OccupancyGrid",
}
VARIANT = "fused_top3_sep2"


def run(sstg, *args, ok=True):
    out = subprocess.run([str(sstg), *map(str, args)], capture_output=True, text=True)
    if ok:
        assert out.returncode == 0, f"sstg {' '.join(map(str, args))}:\n{out.stdout}\n{out.stderr}"
    return out


@pytest.fixture(scope="module")
def lane(sstg, tmp_path_factory):
    root = tmp_path_factory.mktemp("lane")
    w, c, r = root / "w", root / "c", root / "r"
    run(sstg, "world", "generate", "--preset", "minival", "--scenes", "1", "--seed", "9", "--out", w)
    run(sstg, "world", "survey", "--world", w, "--out", c, "--scale", "0.05")
    run(sstg, "stage", "topology", "--world", w, "--out", r)
    run(sstg, "stage", "ingest", "--world", w, "--capture", c, "--out", r)
    run(sstg, "stage", "detect", "--world", w, "--capture", c, "--out", r)
    run(sstg, "stage", "ground", "--out", r)
    run(sstg, "stage", "fuse", "--out", r, "--set", "min_support=1")
    run(sstg, "stage", "episodes", "--world", w, "--out", r)
    run(sstg, "stage", "plan", "--out", r)
    scene = json.loads((w / "world.json").read_text())["scenes"][0]
    return root, r, scene


@pytest.fixture(scope="module")
def bags(sstg, lane):
    root, r, scene = lane
    nodes = pl.read_parquet(r / "nodes" / "**" / "*.parquet", hive_partitioning=True).sort("node_id")
    start = nodes.row(3, named=True)
    nav_bag = root / "nav_bag"
    out = run(sstg, "nav", "--run", r, "--scene", scene, "--start", f"{start['x_m']},{start['y_m']}", "Where's the TV?",
              "--bag", nav_bag, "--render", root / "nav.png")
    assert "tv_monitor" in out.stdout
    exec_bag = root / "exec_bag"
    run(sstg, "execute", "--run", r, "--variant", VARIANT, "--bag", exec_bag)
    return nav_bag, exec_bag


def test_metadata_qos_matches_the_mcap_channels(bags):
    for bag in bags:
        meta = YAML(typ="safe").load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
        assert meta["version"] == 8
        qos = {t["topic_metadata"]["name"]: t["topic_metadata"]["offered_qos_profiles"] for t in meta["topics_with_message_count"]}
        assert set(qos) == set(TOPICS)
        with open(next(bag.glob("*.mcap")), "rb") as f:
            reader = make_reader(f, decoder_factories=[DecoderFactory()], validate_crcs=True)
            assert reader.get_header().profile == "ros2"
            summary = reader.get_summary()
            for ch in summary.channels.values():
                assert ch.metadata["offered_qos_profiles"] == qos[ch.topic], ch.topic
                assert ch.message_encoding == "cdr"
            assert all(s.encoding == "ros2msg" for s in summary.schemas.values())
            n = sum(1 for _ in reader.iter_decoded_messages())
            assert n == summary.statistics.message_count > 0


@pytest.mark.parametrize("store", [Stores.ROS2_HUMBLE, Stores.ROS2_JAZZY])
def test_rosbags_decodes_every_message_and_our_cdr_is_theirs(bags, store):
    typestore = get_typestore(store)
    for bag in bags:
        with Reader(bag) as reader:
            assert {c.topic: c.msgtype for c in reader.connections} == TOPICS
        seen = set()
        with AnyReader([bag], default_typestore=typestore) as reader:
            stamps = []
            for connection, t, raw in reader.messages():
                msg = reader.deserialize(raw, connection.msgtype)
                assert bytes(typestore.serialize_cdr(msg, connection.msgtype)) == bytes(raw), connection.topic
                seen.add(connection.topic)
                stamps.append(t)
                if connection.topic == "/sstg/events":
                    assert json.loads(msg.data)["event"] in {"request", "leg_start", "arrive", "verdict", "skip"}
                if connection.topic == "/goal_pose":
                    assert msg.header.frame_id == "map"
            assert stamps == sorted(stamps)
        assert seen == set(TOPICS)


def test_the_foxglove_layout_beside_each_bag_names_only_its_topics(bags):
    for bag in bags:
        layout = json.loads((bag / "foxglove_layout.json").read_text())
        config = layout["configById"]
        named = set()
        for panel in config.values():
            named |= set(panel.get("topics", {}))
            if "topicPath" in panel:
                named.add(panel["topicPath"])
        assert named <= set(TOPICS), named - set(TOPICS)
        three_d = next(v for k, v in config.items() if k.startswith("3D!"))
        assert {"/map", "/plan", "/sstg/candidates", "/goal_pose"} <= set(three_d["topics"])
        assert config["RawMessages!sstgevents"]["topicPath"] == "/sstg/events"
        # Every panel in the layout tree is configured.
        def leaves(node):
            return [node] if isinstance(node, str) else leaves(node["first"]) + leaves(node["second"])
        assert set(leaves(layout["layout"])) == set(config)


def test_goal_poses_are_the_planned_visits(bags, lane):
    _, r, _ = lane
    _, exec_bag = bags
    visits = (pl.read_parquet(r / "visits" / "**" / "*.parquet", hive_partitioning=True)
              .filter((pl.col("variant") == VARIANT) & pl.col("reachable")).sort(["episode_key", "rank"]))
    episodes = pl.read_parquet(r / "episodes" / "**" / "*.parquet", hive_partitioning=True).sort("episode_key")
    order = {k: i for i, k in enumerate(episodes["episode_key"].to_list())}
    visits = visits.with_columns(pl.col("episode_key").replace_strict(order).alias("i")).sort(["i", "rank"])
    typestore = get_typestore(Stores.ROS2_JAZZY)
    goals, plans = [], []
    with AnyReader([exec_bag], default_typestore=typestore) as reader:
        for connection, t, raw in reader.messages():
            msg = reader.deserialize(raw, connection.msgtype)
            if connection.topic == "/goal_pose":
                p, q = msg.pose.position, msg.pose.orientation
                goals.append((p.x, p.y, p.z, 2 * math.atan2(q.z, q.w), t))
            if connection.topic == "/plan":
                plans.append(msg.poses)
    assert len(goals) == visits.height
    for (x, y, z, yaw, _), v in zip(goals, visits.iter_rows(named=True)):
        assert (x, y, z) == pytest.approx((v["stop_x_m"], v["stop_y_m"], v["stop_z_m"]))
    # Goals go out one at a time: each after the previous leg's drive and verification.
    gaps = [b[4] - a[4] for a, b in zip(goals, goals[1:])]
    assert min(gaps) >= 5_000_000_000
    # Each plan ends at its goal.
    for poses, (x, y, _, _, _) in zip(plans, goals):
        assert poses and (poses[-1].pose.position.x, poses[-1].pose.position.y) == pytest.approx((x, y), abs=1e-6)


def test_unservable_requests_fail_and_leave_no_bag(sstg, lane):
    root, r, scene = lane
    for args, why in [
        (["find the unicorn"], "no category matches"),
        (["--start", "999,999", "find the sofa"], "off the navmesh"),
    ]:
        bag = root / f"bad_{len(why)}"
        start = [] if "--start" in args else ["--start", "0,0"]
        out = run(sstg, "nav", "--run", r, "--scene", scene, *start, *args, "--bag", bag, ok=False)
        assert out.returncode != 0
        assert why in out.stderr or "off the navmesh" in out.stderr, out.stderr
        assert not bag.exists() and not bag.with_name(bag.name + ".partial").exists()
    out = run(sstg, "nav", "--run", r, "--scene", "no-such-scene", "--start", "0,0", "sofa", ok=False)
    assert out.returncode != 0 and "its scenes are" in out.stderr
