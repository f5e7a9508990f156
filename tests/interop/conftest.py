"""Shared fixtures: the sstg binary that tests/run.sh built, and a sample run written by it."""

import json
import os
import subprocess
from pathlib import Path

import pytest


@pytest.fixture(scope="session")
def sstg() -> Path:
    binary = Path(os.environ.get("SSTG_BIN", "target/debug/sstg")).resolve()
    if not binary.exists():
        pytest.fail(f"sstg binary not found at {binary}; build it with `cargo build -p sstg-cli` or set SSTG_BIN")
    return binary


@pytest.fixture(scope="session")
def sample_run(sstg, tmp_path_factory) -> Path:
    run = tmp_path_factory.mktemp("sample") / "run"
    subprocess.run([str(sstg), "schema", "sample", "--out", str(run)], check=True, capture_output=True)
    return run


@pytest.fixture(scope="session")
def sql(sstg, sample_run):
    """Runs a query through `sstg sql --format json` and returns the rows."""

    def run(query: str):
        out = subprocess.run(
            [str(sstg), "sql", "--run", str(sample_run), "--format", "json", query],
            check=True,
            capture_output=True,
            text=True,
        )
        return json.loads(out.stdout)

    return run


@pytest.fixture(scope="session")
def small_run(sstg, tmp_path_factory) -> Path:
    """A one-scene embedded world, surveyed at an eighth of the images, mapped and planned: a run to serve."""
    d = tmp_path_factory.mktemp("small")
    pipeline = Path(__file__).resolve().parents[2] / "tests" / "fixtures" / "serve.toml"
    subprocess.run([str(sstg), "run", str(pipeline), "--out", str(d / "run"), "--cache", str(d / "cache")],
                   check=True, capture_output=True)
    return d / "run"


def start_server(sstg, run, journal, *args):
    """`sstg serve` on a free loopback port; returns the process and its base URL."""
    proc = subprocess.Popen(
        [str(sstg), "serve", "--run", str(run), "--addr", "127.0.0.1:0", "--journal", str(journal), *args],
        stderr=subprocess.PIPE, text=True)
    said = []
    for line in proc.stderr:
        if "on http://" in line:
            return proc, "http://" + line.split("on http://")[1].split("/")[0]
        said.append(line)
    raise RuntimeError("sstg serve did not start: " + "".join(said))
