"""sstg's Parquet tables read by real clients: polars and DuckDB, with hive partitioning.

The same questions asked through `sstg sql` (DataFusion) and through polars / DuckDB must agree.
"""

import json
from pathlib import Path

import duckdb
import polars as pl


def test_every_table_reads_in_polars_with_scene_id_from_the_directory(sample_run: Path):
    schemas = {p.stem: json.loads(p.read_text()) for p in (Path(__file__).parents[2] / "schemas" / "tables").glob("*.json")}
    assert len(schemas) == 19
    for name, schema in schemas.items():
        if schema["partitioned_by"]:
            df = pl.scan_parquet(str(sample_run / name / "**" / "*.parquet"), hive_partitioning=True).collect()
            assert set(df["scene_id"].unique()) == {"apt-0", "apt-1"}, name
        else:
            df = pl.read_parquet(sample_run / name / "part-0.parquet")
        assert sorted(df.columns) == sorted(c["name"] for c in schema["columns"]), name
        assert df.height > 0, name


def test_polars_and_sstg_sql_agree_on_counts_and_means(sample_run: Path, sql):
    outcomes = pl.scan_parquet(str(sample_run / "outcomes" / "**" / "*.parquet"), hive_partitioning=True)
    ours = sql("SELECT variant, count(*) AS n, sum(CAST(success AS BIGINT)) AS s, avg(spl) AS spl FROM outcomes GROUP BY variant ORDER BY variant")
    theirs = (
        outcomes.group_by("variant")
        .agg(pl.len().alias("n"), pl.col("success").cast(pl.Int64).sum().alias("s"), pl.col("spl").mean().alias("spl"))
        .sort("variant")
        .collect()
        .to_dicts()
    )
    assert [(r["variant"], r["n"], r["s"]) for r in ours] == [(r["variant"], r["n"], r["s"]) for r in theirs]
    for a, b in zip(ours, theirs):
        assert abs(a["spl"] - b["spl"]) < 1e-12


def test_duckdb_reads_the_hive_layout_and_the_sstg_metadata(sample_run: Path, sql):
    con = duckdb.connect()
    rows = con.sql(
        f"SELECT scene_id, status, count(*) FROM read_parquet('{sample_run}/detections/*/*.parquet', hive_partitioning = 1) "
        "GROUP BY ALL ORDER BY ALL"
    ).fetchall()
    ours = sql("SELECT scene_id, status, count(*) AS n FROM detections GROUP BY scene_id, status ORDER BY scene_id, status")
    assert rows == [(r["scene_id"], r["status"], r["n"]) for r in ours]
    kv = dict(
        (k.decode(), v.decode())
        for _, k, v in con.sql(f"SELECT * FROM parquet_kv_metadata('{sample_run}/nodes/scene_id=apt-0/part-0.parquet')").fetchall()
    )
    assert kv["sstg.table"] == "nodes" and kv["sstg.schema_version"] == "1"


def test_binary_image_columns_survive(sample_run: Path):
    frames = pl.scan_parquet(str(sample_run / "frames" / "**" / "*.parquet"), hive_partitioning=True).collect()
    first = frames.sort(["scene_id", "node_id", "view_index"]).row(0, named=True)
    assert first["rgb"] == bytes(range(24))
    depth_mm = [int.from_bytes(first["depth"][i : i + 2], "little") for i in range(0, 16, 2)]
    assert depth_mm == [2000, 2000, 1500, 1500, 2100, 2100, 0, 0]
