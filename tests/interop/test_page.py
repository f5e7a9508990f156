"""The web page of `sstg serve` in a real headless Chromium (Debian's `chromium`, which tests/run.sh installs): the
page loads with nothing from outside, a request submitted through its form is answered, the ranked goals are read
back from the DOM and match the API's, and a screenshot is kept in target/serve-page.png to check by eye."""

import json
import re
import shutil
import subprocess
import urllib.request
from pathlib import Path

import pytest
from conftest import start_server

ROOT = Path(__file__).resolve().parents[2]


def chromium() -> str:
    for name in ("chromium", "chromium-browser"):
        path = shutil.which(name)
        if path:
            return path
    pytest.fail("chromium is not installed; tests/run.sh installs Debian's chromium package (see target/chromium.log)")


def browse(url: str, *extra: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        [chromium(), "--headless", "--no-sandbox", "--disable-gpu", "--disable-dev-shm-usage", "--no-first-run",
         "--disable-extensions", "--disable-background-networking", "--virtual-time-budget=15000",
         "--window-size=1280,1000", *extra, url],
        capture_output=True, text=True, timeout=120)


@pytest.fixture
def server(sstg, small_run, tmp_path):
    proc, url = start_server(sstg, small_run, tmp_path / "journal")
    yield url
    proc.terminate()
    assert proc.wait(timeout=30) == 0


def test_the_page_answers_a_request_and_shows_its_ranked_goals(server):
    scenes = json.loads(urllib.request.urlopen(server + "/v1/scenes").read())["scenes"]
    scene = scenes[0]
    start = scene["suggested_start"]
    link = f"{server}/?scene={scene['scene_id']}&text=find+the+chair&x={start['x']}&y={start['y']}&k=3"
    dom = browse(link, "--dump-dom")
    assert dom.returncode == 0, dom.stderr[-2000:]
    html = dom.stdout
    rows = re.findall(r'<tr class="goal" data-rank="(\d+)" data-x="([^"]+)" data-y="([^"]+)"', html)
    assert rows, "no goals in the page's DOM:\n" + html[-3000:]
    # The page asked through the API: the request it made is the first one, with the same goals.
    kept = json.loads(urllib.request.urlopen(server + "/v1/requests/r000001").read())
    assert kept["text"] == "find the chair"
    assert [(int(r), float(x), float(y)) for r, x, y in rows] == [(g["rank"], g["x"], g["y"]) for g in kept["goals"]]
    assert 'id="picture"' in html and "/v1/requests/r000001/map?format=svg" in html
    assert "r000001" in re.search(r'<ul id="history">(.*?)</ul>', html, re.S).group(1)
    shot = ROOT / "target" / "serve-page.png"
    shot.parent.mkdir(exist_ok=True)
    taken = browse(link, f"--screenshot={shot}")
    assert taken.returncode == 0, taken.stderr[-2000:]
    assert shot.stat().st_size > 10_000 and shot.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
