"""The HTTP half of the ROS 2 bridge (clients/ros2/sstg_bridge.py) against the real `sstg serve`, ROS stubbed out:
a request, its legs and arrivals with verdicts, and arrivals whose four views (a JPEG and a 16UC1 depth PNG each,
encoded by the bridge) are verified by a live chat-completions endpoint stub. The ROS half (Nav2 actions, TF,
camera topics) is not run here: ROS 2 is not installed where the tests run."""

import importlib.util
import json
import threading
from http.server import BaseHTTPRequestHandler, HTTPServer
from pathlib import Path

import pytest
from conftest import start_server

ROOT = Path(__file__).resolve().parents[2]


def load_bridge():
    spec = importlib.util.spec_from_file_location("sstg_bridge", ROOT / "clients/ros2/sstg_bridge.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


class Chat(BaseHTTPRequestHandler):
    """A chat-completions endpoint that sees the chair in view 0 and keeps what it was asked."""

    asked: list = []

    def do_POST(self):  # noqa: N802 (http.server's name)
        body = json.loads(self.rfile.read(int(self.headers["Content-Length"])))
        Chat.asked.append(body)
        raw = {"target_category": "chair", "target_visible": True, "stop_geometry": "valid", "view_index": 0,
               "bbox_norm": [0.3, 0.3, 0.7, 0.7], "confidence": 0.9}
        out = json.dumps({"model": "stub", "choices": [{"message": {"content": json.dumps(raw)}}]}).encode()
        self.send_response(200)
        self.send_header("Content-Type", "application/json")
        self.send_header("Content-Length", str(len(out)))
        self.end_headers()
        self.wfile.write(out)

    def log_message(self, *args):
        pass


@pytest.fixture
def server(sstg, small_run, tmp_path):
    chat = HTTPServer(("127.0.0.1", 0), Chat)
    threading.Thread(target=chat.serve_forever, daemon=True).start()
    proc, url = start_server(sstg, small_run, tmp_path / "journal", "--verifier", "openai", "--verifier-url",
                             f"http://127.0.0.1:{chat.server_port}/v1", "--verifier-model", "stub")
    yield url
    proc.terminate()
    assert proc.wait(timeout=30) == 0, "SIGTERM ends the server with 0"
    chat.shutdown()


def test_a_request_is_followed_leg_by_leg_with_verdicts(server):
    bridge = load_bridge()
    client = bridge.SstgClient(server)
    scene = client.scenes()[0]
    start = scene["suggested_start"]
    r = client.request(scene["scene_id"], start["x"], start["y"], 0.0, "find the chair", k=3)
    assert r["status"] == "navigating" and r["current_goal"] == r["goals"][0]
    g = r["current_goal"]
    answer = client.arrive(r["id"], 0, g["x"], g["y"], g["yaw_deg"], verdict="reject")
    assert answer["accepted"] is False
    if answer["status"] == "navigating":
        g = answer["next"]
        answer = client.arrive(r["id"], answer["leg"], g["x"], g["y"], g["yaw_deg"], verdict="accept")
        assert answer == {"id": r["id"], "leg": 1, "accepted": True, "status": "accepted"}
    kept = client.get(r["id"])
    assert [leg["arrival"]["decided_by"] for leg in kept["legs"]] == ["client"] * len(kept["legs"])
    with pytest.raises(bridge.SstgError) as e:
        client.arrive(r["id"], 0, g["x"], g["y"], 0.0, verdict="accept")
    assert e.value.status == 409
    with pytest.raises(bridge.SstgError) as e:
        client.request("nowhere", 0, 0, 0, "find the chair")
    assert e.value.status == 404 and scene["scene_id"] in e.value.message


def test_the_bridges_four_views_are_verified_by_the_live_endpoint(server):
    bridge = load_bridge()
    client = bridge.SstgClient(server)
    scene = client.scenes()[0]
    start = scene["suggested_start"]
    r = client.request(scene["scene_id"], start["x"], start["y"], 0.0, "find the chair")
    g = r["current_goal"]
    width, height = 64, 48
    # A 16UC1 frame as a ROS Image carries it (little-endian), 1.5 m everywhere; a tiny JPEG's first bytes.
    depth_le = (1500).to_bytes(2, "little") * (width * height)
    depth_png = bridge.depth_16uc1_to_png(width, height, depth_le, big_endian=False)
    jpeg = bytes([0xFF, 0xD8, 0xFF, 0xE0]) + b"\x00\x10JFIF"
    views = [bridge.view(jpeg, depth_png, (320.0, 320.0, 32.0, 24.0)) for _ in range(4)]
    Chat.asked.clear()
    answer = client.arrive(r["id"], 0, g["x"], g["y"], g["yaw_deg"], views=views)
    assert answer["accepted"] is True, answer
    assert len(Chat.asked) == 1
    images = [p for p in Chat.asked[0]["messages"][0]["content"] if p["type"] == "image_url"]
    assert len(images) == 4 and images[0]["image_url"]["url"].startswith("data:image/jpeg;base64,")
    detail = json.loads(client.get(r["id"])["legs"][0]["arrival"]["detail"])
    assert abs(detail["depth_m"] - 1.5) < 1e-6, detail
    # Three views are refused, naming what is expected.
    r = client.request(scene["scene_id"], start["x"], start["y"], 0.0, "find the chair")
    with pytest.raises(bridge.SstgError) as e:
        client.arrive(r["id"], 0, g["x"], g["y"], 0.0, views=views[:3])
    assert e.value.status == 422 and "expected 4" in e.value.message
