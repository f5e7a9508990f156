//! `sstg tables`, `sstg figures` and `sstg sql --format parquet` on the paper-tables fixture.
#![allow(clippy::unwrap_used)]
#![allow(clippy::disallowed_methods)] // test fixtures are written directly, not atomically

mod common;

use common::{sstg, text};

#[test]
fn every_table_renders_three_ways_and_the_figures_are_drawn() {
    let dir = tempfile::tempdir().unwrap();
    let run = dir.path().join("run");
    let run_s = run.to_str().unwrap();
    assert!(sstg(&["schema", "sample", "--tables-fixture", "--out", run_s]).status.success());
    let o = sstg(&["tables", "--run", run_s]);
    assert!(o.status.success(), "{}", text(&o));
    let md = String::from_utf8_lossy(&o.stdout).into_owned();
    assert_eq!(
        md.matches("\n|---").count(),
        16,
        "one Markdown table per paper table, Table M1 and Table 5 with intervals too:\n{md}"
    );
    assert!(md.contains("| + residual recovery | ✓ | ✓ | ✓ | 3 | 1.0 | 0.7 | – |"), "{md}");
    assert!(md.contains("_paper (success within 1.0 m"), "the header says the protocol");
    let out = dir.path().join("tex");
    let o = sstg(&["tables", "--run", run_s, "--format", "tex", "--out", out.to_str().unwrap()]);
    assert!(o.status.success(), "{}", text(&o));
    let tex = std::fs::read_to_string(out.join("table6_topk.tex")).unwrap();
    assert!(tex.contains("\\toprule") && tex.contains("\\midrule") && tex.contains("\\bottomrule"), "{tex}");
    assert!(tex.contains("Primary + two diverse residuals & 3 & 1.0 & 0.25 & 0.7 & 4 \\\\"), "{tex}");
    let o = sstg(&["tables", "--run", run_s, "--only", "s4_requests", "--format", "csv"]);
    assert_eq!(
        String::from_utf8_lossy(&o.stdout),
        "Backend,Requests,Completed,Raw detections,Valid depth candidates,Fused candidates\nsim,6,6,4,4,2\n\n"
    );
    // A run without outcomes: the tables that need them name the missing table and its stage.
    let bare = dir.path().join("bare");
    std::fs::create_dir_all(&bare).unwrap();
    for t in ["nodes", "edges"] {
        std::fs::rename(run.join(t), bare.join(t)).unwrap();
    }
    let o = sstg(&["tables", "--run", bare.to_str().unwrap(), "--only", "table6_topk"]);
    assert!(!o.status.success() && text(&o).contains("no outcomes (made by evaluate)"), "{}", text(&o));
    let o = sstg(&["tables", "--run", bare.to_str().unwrap()]);
    assert!(
        o.status.success()
            && text(&o).contains("| All scenes (2) | 6 | 4 |")
            && text(&o).contains("skipped table3_coverage"),
        "{}",
        text(&o)
    );
    // Figures (the fixture records no navigable space, so no semantic maps).
    for t in ["nodes", "edges"] {
        std::fs::rename(bare.join(t), run.join(t)).unwrap();
    }
    let figs = dir.path().join("fig");
    let o = sstg(&["figures", "--run", run_s, "--out", figs.to_str().unwrap()]);
    assert!(o.status.success(), "{}", text(&o));
    for f in ["results", "per_category", "density", "corruption"] {
        assert_eq!(&std::fs::read(figs.join(format!("{f}.png"))).unwrap()[1..4], b"PNG", "{f}");
        let svg = std::fs::read_to_string(figs.join(format!("{f}.svg"))).unwrap();
        assert!(svg.starts_with("<svg") && svg.trim_end().ends_with("</svg>"), "{f}");
    }
    // The same run draws the same bytes (the typeface is embedded, no system font is asked for).
    let again = dir.path().join("fig2");
    assert!(sstg(&["figures", "--run", run_s, "--out", again.to_str().unwrap()]).status.success());
    for f in ["results.png", "per_category.png", "density.png", "corruption.png", "results.svg"] {
        assert_eq!(std::fs::read(figs.join(f)).unwrap(), std::fs::read(again.join(f)).unwrap(), "{f}");
    }
    // Query results as Parquet.
    let o = sstg(&[
        "sql",
        "--run",
        run_s,
        "--format",
        "parquet",
        "SELECT variant, count(*) AS n FROM outcomes GROUP BY variant",
    ]);
    assert!(o.status.success() && o.stdout.starts_with(b"PAR1") && o.stdout.ends_with(b"PAR1"));
}
