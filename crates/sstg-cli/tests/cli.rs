//! The `sstg` binary as a user runs it.
#![allow(clippy::unwrap_used)]

use std::io::Write;
use std::process::{Command, Output, Stdio};

fn sstg(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_sstg")).args(args).output().unwrap()
}

fn stdout(o: &Output) -> String {
    String::from_utf8_lossy(&o.stdout).into_owned()
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

#[test]
fn help_explains_every_subcommand() {
    let o = sstg(&["--help"]);
    assert!(o.status.success());
    let text = stdout(&o);
    for needle in ["sql", "schema", "SSTG-Nav"] {
        assert!(text.contains(needle), "--help lacks {needle:?}:\n{text}");
    }
    let text = stdout(&sstg(&["sql", "--help"]));
    assert!(text.contains("wilson_lo") && text.contains("--run") && text.contains("\\d"), "{text}");
}

#[test]
fn sql_without_a_run_evaluates_the_statistics_functions() {
    let o = sstg(&[
        "sql",
        "--format",
        "csv",
        "SELECT round(wilson_lo(926, 1000), 3) AS lo, round(wilson_hi(926, 1000), 3) AS hi",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert_eq!(stdout(&o), "lo,hi\n0.908,0.941\n");
    let o = sstg(&["sql", "SELECT round(mcnemar_p(28, 22), 3) AS p"]);
    assert!(stdout(&o).contains("| 0.48 |"), "{}", stdout(&o));
}

#[test]
fn sample_run_then_sql_over_it_in_every_format() {
    let dir = tempfile::tempdir().unwrap();
    let run = dir.path().join("run");
    let o = sstg(&["schema", "sample", "--out", run.to_str().unwrap()]);
    assert!(o.status.success(), "{}", stderr(&o));
    let q = "SELECT variant, sum(CAST(success AS BIGINT)) AS s, count(*) AS n FROM outcomes GROUP BY variant ORDER BY variant";
    let o = sstg(&["sql", "--run", run.to_str().unwrap(), "--format", "csv", q]);
    assert_eq!(stdout(&o), "variant,s,n\nfused,3,4\nraw,3,4\n", "{}", stderr(&o));
    let o = sstg(&["sql", "--run", run.to_str().unwrap(), "--format", "json", q]);
    let v: serde_json::Value = serde_json::from_str(&stdout(&o)).unwrap();
    assert_eq!(v[1]["variant"], "raw");
    assert_eq!(v[1]["s"], 3);
    // SQL is read-only unless asked: neither INSERT nor COPY writes, and the run is unchanged.
    let count = "SELECT count(*) AS n FROM candidates";
    let before = stdout(&sstg(&["sql", "--run", run.to_str().unwrap(), "--format", "csv", count]));
    let target = dir.path().join("copied.csv");
    for write in [
        "INSERT INTO candidates SELECT * FROM candidates".to_owned(),
        format!("COPY (SELECT 1 AS x) TO '{}'", target.display()),
        "CREATE TABLE t AS SELECT 1 AS x".to_owned(),
    ] {
        let o = sstg(&["sql", "--run", run.to_str().unwrap(), &write]);
        assert!(!o.status.success() && stderr(&o).contains("--writable"), "{write}: {}", stderr(&o));
    }
    assert!(!target.exists(), "COPY wrote a file");
    assert_eq!(stdout(&sstg(&["sql", "--run", run.to_str().unwrap(), "--format", "csv", count])), before);
    let o = sstg(&["sql", "--writable", "--run", run.to_str().unwrap(), "--format", "csv", count]);
    assert!(o.status.success() && stdout(&o) == before, "{}", stderr(&o));
    // A second sample into the same, now non-empty, directory is refused and changes nothing.
    let o = sstg(&["schema", "sample", "--out", run.to_str().unwrap()]);
    assert!(!o.status.success());
    assert!(stderr(&o).contains("not empty"), "{}", stderr(&o));
}

#[test]
fn statements_from_a_pipe_stop_at_the_first_error() {
    let mut child = Command::new(env!("CARGO_BIN_EXE_sstg"))
        .args(["sql", "--format", "csv"])
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    child
        .stdin
        .take()
        .unwrap()
        .write_all(b"\\f\nSELECT 1 AS one;\nSELECT wilson_lo(0, 0);\nSELECT 2 AS two;\n")
        .unwrap();
    let o = child.wait_with_output().unwrap();
    assert!(!o.status.success());
    let out = stdout(&o);
    assert!(out.contains("wilson_lo(successes, n)") && out.contains("one\n1\n") && !out.contains("two\n2"), "{out}");
    assert!(stderr(&o).contains("needs at least one trial"), "{}", stderr(&o));
}

#[test]
fn bad_input_gets_a_clear_error_and_a_non_zero_exit() {
    let o = sstg(&["schema", "show", "nodez"]);
    assert!(!o.status.success());
    assert!(stderr(&o).contains("no table named \"nodez\"") && stderr(&o).contains("nodes"), "{}", stderr(&o));
    let o = sstg(&["sql", "SELECT * FROM visits"]);
    assert!(!o.status.success());
    assert!(stderr(&o).contains("made by the plan stage"), "{}", stderr(&o));
    let o = sstg(&["sql", "--run", "/nonexistent/run", "SELECT 1"]);
    assert!(!o.status.success());
    assert!(stderr(&o).contains("/nonexistent/run"), "{}", stderr(&o));
}

#[test]
fn schema_show_lists_and_describes_tables() {
    let text = stdout(&sstg(&["schema", "show"]));
    assert!(text.contains("candidates") && text.contains("ground"), "{text}");
    let text = stdout(&sstg(&["schema", "show", "candidates"]));
    assert!(text.contains("stop_x_m") && text.contains("snap_failed"), "{text}");
}
