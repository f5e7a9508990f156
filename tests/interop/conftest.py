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
