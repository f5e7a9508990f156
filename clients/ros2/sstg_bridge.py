#!/usr/bin/env python3
"""A ROS 2 node that drives Nav2 from `sstg serve`.

It listens for requests on ``/sstg/request`` (``std_msgs/String``: "find the sofa"), asks the service for the
ranked STOP poses from the robot's pose in ``map``, sends the open leg's goal to Nav2 (``NavigateToPose``), and
on arrival takes the four views the paper's verifier looks at: it turns in place 90° at a time (view 0 facing the
goal's heading) and keeps one colour and one aligned depth frame at each. It posts them back and follows the
answer: accepted, the next goal (planned by the service from where the robot now stands), or exhausted. Every step
is published on ``/sstg/status`` (``std_msgs/String``, JSON).

Two halves:

* ``SstgClient`` and the image encoders below: the HTTP half, standard library only. ``tests/interop/test_bridge.py``
  runs it against the real server.
* ``Bridge``: the ROS half (rclpy, nav2_msgs, sensor_msgs, tf2_ros). ROS 2 cannot run where sstg's tests run, so this
  half is untested there: try it on a robot with ``ros2 run`` or ``python3 sstg_bridge.py --ros-args -p
  url:=http://127.0.0.1:8080 -p scene_id:=office``.

Parameters (ROS): ``url``, ``scene_id``, ``token_env`` (the name of an environment variable holding the service's
bearer token), ``verify`` (``views``: post the four views; ``accept``: accept every arrival, for a dry run),
``color_topic`` (a ``sensor_msgs/CompressedImage`` JPEG topic), ``depth_topic`` (``sensor_msgs/Image``, 16UC1 in
millimetres, aligned to colour), ``info_topic``, ``k``, ``policy`` and ``nav_timeout_s``.

A request is followed on a thread of its own while a multi-threaded executor spins the node: rclpy must not
spin inside one of its own callbacks, so the action's futures are waited for on that thread.
"""

from __future__ import annotations

import base64
import json
import math
import os
import struct
import urllib.error
import urllib.request
import zlib


class SstgError(RuntimeError):
    """The service answered with an error: its status and message."""

    def __init__(self, status: int, message: str):
        super().__init__(f"{status}: {message}")
        self.status = status
        self.message = message


class SstgClient:
    """The service's API, as the bridge uses it."""

    def __init__(self, url: str, token: str | None = None, timeout_s: float = 30.0):
        self.url = url.rstrip("/")
        self.token = token
        self.timeout_s = timeout_s

    def _call(self, method: str, path: str, body: dict | None = None) -> dict:
        data = None if body is None else json.dumps(body).encode()
        req = urllib.request.Request(self.url + path, data=data, method=method)
        if data is not None:
            req.add_header("Content-Type", "application/json")
        if self.token:
            req.add_header("Authorization", "Bearer " + self.token)
        try:
            with urllib.request.urlopen(req, timeout=self.timeout_s) as r:
                return json.loads(r.read())
        except urllib.error.HTTPError as e:
            try:
                message = json.loads(e.read()).get("error", e.reason)
            except ValueError:
                message = str(e.reason)
            raise SstgError(e.code, message) from None

    def scenes(self) -> list[dict]:
        return self._call("GET", "/v1/scenes")["scenes"]

    def request(self, scene_id: str, x: float, y: float, yaw_deg: float, text: str, k: int = 3,
                policy: str = "fusion_aware") -> dict:
        body = {"scene_id": scene_id, "start": {"x": x, "y": y, "yaw_deg": yaw_deg}, "text": text, "k": k,
                "policy": policy}
        return self._call("POST", "/v1/requests", body)

    def get(self, request_id: str) -> dict:
        return self._call("GET", f"/v1/requests/{request_id}")

    def arrive(self, request_id: str, leg: int, x: float, y: float, yaw_deg: float, *, verdict: str | None = None,
               views: list[dict] | None = None) -> dict:
        """Reports the arrival at leg ``leg``: a verdict ("accept"/"reject") or four views (``view`` below)."""
        body: dict = {"leg": leg, "pose": {"x": x, "y": y, "yaw_deg": yaw_deg}}
        if views is not None:
            body["views"] = views
        else:
            body["verdict"] = verdict
        return self._call("POST", f"/v1/requests/{request_id}/arrival", body)


def png16(width: int, height: int, depth_be: bytes) -> bytes:
    """A 16-bit greyscale PNG of big-endian samples (what 16UC1 depth is stored as)."""
    if len(depth_be) != width * height * 2:
        raise ValueError(f"{len(depth_be)} bytes of depth for {width}x{height} pixels")

    def chunk(kind: bytes, data: bytes) -> bytes:
        return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data) & 0xFFFFFFFF)

    stride = width * 2
    raw = b"".join(b"\x00" + depth_be[y * stride:(y + 1) * stride] for y in range(height))
    header = struct.pack(">IIBBBBB", width, height, 16, 0, 0, 0, 0)
    return b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", header) + chunk(b"IDAT", zlib.compress(raw, 6)) + chunk(b"IEND", b"")


def depth_16uc1_to_png(width: int, height: int, data: bytes, big_endian: bool) -> bytes:
    """A ROS ``sensor_msgs/Image`` 16UC1 buffer (row step = width * 2) as a 16-bit PNG."""
    if big_endian:
        return png16(width, height, data)
    swapped = bytearray(data)
    swapped[0::2], swapped[1::2] = data[1::2], data[0::2]
    return png16(width, height, bytes(swapped))


def view(colour_jpeg: bytes, depth_png: bytes, intrinsics: tuple[float, float, float, float] | None = None) -> dict:
    """One arrival view as the service takes it."""
    v = {"colour": base64.b64encode(colour_jpeg).decode(), "depth": base64.b64encode(depth_png).decode()}
    if intrinsics is not None:
        fx, fy, cx, cy = intrinsics
        v["intrinsics"] = {"fx": fx, "fy": fy, "cx": cx, "cy": cy}
    return v


def yaw_of(q) -> float:
    """Yaw (radians) of a quaternion with x, y, z, w."""
    return math.atan2(2.0 * (q.w * q.z + q.x * q.y), 1.0 - 2.0 * (q.y * q.y + q.z * q.z))


def main() -> None:  # pragma: no cover - needs ROS 2
    import threading
    import time

    import rclpy
    from rclpy.action import ActionClient
    from rclpy.executors import MultiThreadedExecutor
    from rclpy.node import Node
    from rclpy.time import Time
    from nav2_msgs.action import NavigateToPose
    from geometry_msgs.msg import PoseStamped
    from sensor_msgs.msg import CameraInfo, CompressedImage, Image
    from std_msgs.msg import String
    import tf2_ros

    def wait(future, timeout_s: float):
        """A future's result, waited for on this thread while the executor spins on another (rclpy must not spin
        inside one of its own callbacks)."""
        done = threading.Event()
        future.add_done_callback(lambda _: done.set())
        if not done.wait(timeout_s):
            raise TimeoutError(f"no answer within {timeout_s} s")
        return future.result()

    class Bridge(Node):
        def __init__(self):
            super().__init__("sstg_bridge")
            p = lambda name, default: self.declare_parameter(name, default).value  # noqa: E731
            token_env = p("token_env", "")
            token = os.environ.get(token_env) if token_env else None
            self.client = SstgClient(p("url", "http://127.0.0.1:8080"), token)
            self.scene_id, self.verify = p("scene_id", ""), p("verify", "views")
            self.k, self.policy = p("k", 3), p("policy", "fusion_aware")
            self.nav_timeout_s = p("nav_timeout_s", 600.0)
            self.status = self.create_publisher(String, "/sstg/status", 10)
            self.nav = ActionClient(self, NavigateToPose, "navigate_to_pose")
            self.tf = tf2_ros.Buffer()
            self.listener = tf2_ros.TransformListener(self.tf, self)
            self.frames = {"colour": None, "depth": None, "info": None}
            keep = lambda key: (lambda m: self.frames.__setitem__(key, m))  # noqa: E731
            self.create_subscription(CompressedImage, p("color_topic", "/camera/color/image_raw/compressed"), keep("colour"), 2)
            self.create_subscription(Image, p("depth_topic", "/camera/aligned_depth_to_color/image_raw"), keep("depth"), 2)
            self.create_subscription(CameraInfo, p("info_topic", "/camera/color/camera_info"), keep("info"), 2)
            self.create_subscription(String, "/sstg/request", self.on_request, 10)
            self.busy = threading.Lock()

        def say(self, **what):
            self.status.publish(String(data=json.dumps(what)))
            self.get_logger().info(json.dumps(what))

        def pose(self):
            t = self.tf.lookup_transform("map", "base_link", Time())
            return t.transform.translation.x, t.transform.translation.y, math.degrees(yaw_of(t.transform.rotation))

        def go(self, x, y, yaw_deg):
            goal = NavigateToPose.Goal()
            goal.pose = PoseStamped()
            goal.pose.header.frame_id = "map"
            goal.pose.pose.position.x, goal.pose.pose.position.y = x, y
            half = math.radians(yaw_deg) / 2.0
            goal.pose.pose.orientation.z, goal.pose.pose.orientation.w = math.sin(half), math.cos(half)
            if not self.nav.wait_for_server(timeout_sec=30.0):
                raise TimeoutError("no navigate_to_pose action server (is Nav2 up?)")
            handle = wait(self.nav.send_goal_async(goal), 30.0)
            if not handle.accepted:
                raise RuntimeError("Nav2 refused the goal")
            return wait(handle.get_result_async(), self.nav_timeout_s).status

        def fresh(self, key):
            self.frames[key] = None
            deadline = time.monotonic() + 5.0
            while self.frames[key] is None:
                if time.monotonic() > deadline:
                    raise TimeoutError(f"no {key} frame within 5 s")
                time.sleep(0.05)
            return self.frames[key]

        def four_views(self, x, y, yaw_deg):
            views = []
            for k in range(4):
                self.go(x, y, yaw_deg + 90.0 * k)
                colour, d = self.fresh("colour"), self.fresh("depth")
                depth_png = depth_16uc1_to_png(d.width, d.height, bytes(d.data), bool(d.is_bigendian))
                info = self.frames["info"]
                k_ = (info.k[0], info.k[4], info.k[2], info.k[5]) if info is not None else None
                views.append(view(bytes(colour.data), depth_png, k_))
            return views

        def on_request(self, msg):
            if not self.busy.acquire(blocking=False):
                self.say(event="busy", request=msg.data)
                return
            threading.Thread(target=self.handle, args=(msg.data,), daemon=True).start()

        def handle(self, text):
            try:
                x, y, yaw = self.pose()
                r = self.client.request(self.scene_id, x, y, yaw, text, self.k, self.policy)
                self.say(event="planned", id=r["id"], category=r["category"], goals=len(r["goals"]))
                goal, leg = r["current_goal"], 0
                while True:
                    self.say(event="leg", id=r["id"], leg=leg, goal=goal)
                    self.go(goal["x"], goal["y"], goal["yaw_deg"])
                    x, y, yaw = self.pose()
                    if self.verify == "views":
                        views = self.four_views(x, y, goal["yaw_deg"])
                        answer = self.client.arrive(r["id"], leg, x, y, yaw, views=views)
                    else:
                        answer = self.client.arrive(r["id"], leg, x, y, yaw, verdict="accept")
                    self.say(event="arrival", id=r["id"], leg=leg, status=answer["status"], accepted=answer["accepted"])
                    if answer["status"] != "navigating":
                        break
                    goal, leg = answer["next"], answer["leg"]
            except SstgError as e:
                self.say(event="error", status=e.status, error=e.message)
            except Exception as e:  # noqa: BLE001 - a failed leg is reported, and the node takes the next request
                self.say(event="error", error=repr(e))
            finally:
                self.busy.release()

    rclpy.init()
    node = Bridge()
    executor = MultiThreadedExecutor()
    executor.add_node(node)
    try:
        executor.spin()
    finally:
        node.destroy_node()
        rclpy.shutdown()


if __name__ == "__main__":
    main()
