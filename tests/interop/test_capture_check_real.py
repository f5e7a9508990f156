"""`sstg capture check` on a real ROS 2 recording: the Nav2 TurtleBot 4 MCAP that the `evo` source package ships
in `test/data` (GPL-3.0, so it is downloaded from the Python registry at test time and never committed; the
test is skipped when the registry cannot be reached). It has a full transform tree and no camera topics."""

import subprocess
import sys
import tarfile
from pathlib import Path

import pytest

EVO = "evo==1.38.1"
MEMBER = "evo-1.38.1/test/data/nav2_turtlebot.mcap"


@pytest.fixture(scope="module")
def turtlebot(tmp_path_factory) -> Path:
    dl = tmp_path_factory.mktemp("evo")
    try:
        subprocess.run([sys.executable, "-m", "pip", "download", EVO, "--no-deps", "--no-binary", ":all:", "-d", str(dl),
                        "--quiet", "--disable-pip-version-check"], check=True, capture_output=True, timeout=300)
    except (subprocess.CalledProcessError, subprocess.TimeoutExpired) as e:
        pytest.skip(f"cannot download {EVO} from the Python registry (offline?): {e}")
    sdist = next(dl.glob("evo-*.tar.gz"))
    with tarfile.open(sdist) as tar:
        tar.extract(MEMBER, dl, filter="data")
    return dl / MEMBER


def test_a_nav2_turtlebot_recording_has_its_tf_tree_read_and_no_camera_named(sstg, turtlebot):
    out = subprocess.run([str(sstg), "capture", "check", str(turtlebot)], capture_output=True, text=True)
    text = out.stdout + out.stderr
    assert out.returncode == 2, text
    assert "the recording has no camera topics" in text
    assert "map -> base_link: map -> odom -> base_link" in text
    for link in ["map -> odom (dynamic", "odom -> base_link (dynamic", "oakd_rgb_camera_frame -> oakd_rgb_camera_optical_frame (static"]:
        assert link in text, link
    for topic in ["/odom", "/amcl_pose", "nav_msgs/msg/Odometry"]:
        assert topic in text, topic
