"""tests/perf/reference.py, the NumPy/SciPy yardstick of `sstg bench speed`, against sstg on one small scene: the
same clusters and the same outcomes, up to what its 16-connected grid geodesics change (they overestimate exact
geodesics by about 2 %, so a pair near r_g = 3 m can fall apart, and a DTG near 1 m can cross it). habitat-lab's
0.1 m success radius is two of the grid's 0.05 m cells, below what a grid resolves, so only the paper's protocol
is held to agreement."""

import json
import subprocess
import sys
from pathlib import Path

import polars as pl
import pytest

REFERENCE = Path(__file__).resolve().parents[1] / "perf" / "reference.py"


@pytest.fixture(scope="module")
def run(sstg, tmp_path_factory) -> Path:
    root = tmp_path_factory.mktemp("reference")
    world, capture, run = root / "world", root / "capture", root / "run"

    def sstg_do(*args):
        subprocess.run([str(sstg), *map(str, args)], check=True, capture_output=True)

    sstg_do("world", "generate", "--preset", "minival", "--scenes", "1", "--seed", "5", "--out", world)
    sstg_do("world", "survey", "--world", world, "--out", capture, "--scale", "0.1")
    for stage in ["topology", "ingest", "detect", "ground", "fuse", "episodes", "plan"]:
        sstg_do("stage", stage, "--world", world, "--capture", capture, "--out", run)
    sstg_do("stage", "evaluate", "--world", world, "--out", run, "--set", "studies=false")
    sstg_do("export", "navgrid", "--run", run, "--out", root / "grid")
    subprocess.run([sys.executable, str(REFERENCE), "--run", str(run), "--grid", str(root / "grid"),
                    "--out", str(root / "reference.json")], check=True, capture_output=True)
    return run


def reference(run: Path):
    return json.loads((run.parent / "reference.json").read_text())


def test_the_reference_finds_sstgs_clusters(run):
    ours = pl.read_parquet(run / "cluster_members", hive_partitioning=True)
    ours = {tuple(sorted(g["candidate_id"].to_list())) for _, g in ours.group_by("category", "cluster_id")}
    theirs = {tuple(k["members"]) for k in reference(run)["clusters"]}
    assert len(ours) > 10, "the scene has clusters to compare"
    same = len(ours & theirs)
    assert same >= 0.9 * len(ours), f"{same} of sstg's {len(ours)} clusters found, {len(theirs)} in all"


def test_the_reference_scores_episodes_as_sstg_does(run):
    ours = pl.read_parquet(run / "outcomes", hive_partitioning=True).select("variant", "episode_key", "k", "success")
    theirs = pl.DataFrame(reference(run)["outcomes"]).select("variant", "episode_key", "k", "success")
    both = ours.join(theirs, on=["variant", "episode_key", "k"], suffix="_ref")
    variants = set(theirs["variant"].unique())
    assert len(both) == len(theirs), "every outcome of the reference has sstg's (same variants, episodes, k)"
    assert {"fused", "raw_top3_sep3", "fusion_aware_top3_sep2", "fused@habitat"} <= variants
    paper = both.filter(~pl.col("variant").str.ends_with("@habitat"))
    agree = (paper["success"] == paper["success_ref"]).mean()
    assert agree >= 0.95, f"success under the paper's protocol agrees on {agree:.3f} of {len(paper)} outcomes"
