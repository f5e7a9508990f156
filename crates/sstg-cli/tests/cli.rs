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

/// `sstg sql` stays within the machine: a statement too long or too complex to plan in time is refused before
/// planning, `SET` only changes what it may, an endless recursive CTE stops at the timeout, the table format
/// prints at most `--max-rows`, and csv streams a large result.
#[test]
fn sql_refuses_what_would_take_the_machine() {
    let sum = format!("SELECT {} AS s", vec!["1"; 5000].join("+"));
    let unions = format!("SELECT count(*) FROM ({})", vec!["SELECT 1 AS x"; 3000].join(" UNION ALL "));
    let nested = format!("SELECT {}1{}", "(".repeat(500), ")".repeat(500));
    for q in [&sum, &unions, &nested] {
        let o = sstg(&["sql", q]);
        assert!(!o.status.success() && stderr(&o).contains("sstg sql plans statements of at most"), "{}", stderr(&o));
    }
    let long = format!("SELECT '{}' AS x", "a".repeat(100_000));
    let o = sstg(&["sql", &long]);
    assert!(!o.status.success() && stderr(&o).contains("at most 64 KiB"), "{}", stderr(&o));
    let o = sstg(&["sql", "SET datafusion.execution.target_partitions = 100000000"]);
    assert!(!o.status.success() && stderr(&o).contains("from 1 to 64"), "{}", stderr(&o));
    let o = sstg(&["sql", "SET datafusion.runtime.memory_limit = '1T'"]);
    assert!(!o.status.success() && stderr(&o).contains("may set only"), "{}", stderr(&o));
    assert!(sstg(&["sql", "SET datafusion.execution.batch_size = 4096"]).status.success());
    let endless = "WITH RECURSIVE t(n) AS (SELECT 1 UNION ALL SELECT n + 1 FROM t) SELECT count(*) FROM t";
    let o = sstg(&["sql", endless]);
    assert!(!o.status.success() && stderr(&o).contains("a recursive CTE passed 10000 iterations"), "{}", stderr(&o));
    let wide = "WITH RECURSIVE t(n) AS (SELECT value FROM generate_series(1, 400000) UNION ALL SELECT n FROM t) \
                SELECT count(*) FROM t";
    let o = sstg(&["sql", wide]);
    assert!(!o.status.success() && stderr(&o).contains("a recursive CTE passed 1000000 rows"), "{}", stderr(&o));
    let bounded =
        "WITH RECURSIVE t(n) AS (SELECT 1 UNION ALL SELECT n + 1 FROM t WHERE n < 500) SELECT count(*) AS c FROM t";
    let o = sstg(&["sql", "--format", "csv", bounded]);
    assert_eq!(stdout(&o), "c\n500\n", "{}", stderr(&o));
    let slow = "SELECT count(*) FROM generate_series(1, 100000) a, generate_series(1, 100000) b";
    let o = sstg(&["sql", "--timeout-s", "2", slow]);
    assert!(!o.status.success() && stderr(&o).contains("--timeout-s 2"), "{}", stderr(&o));
    let o = sstg(&["sql", "--max-rows", "5", "SELECT value FROM generate_series(1, 100000)"]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert_eq!(stdout(&o).lines().filter(|l| l.starts_with("| ")).count(), 6, "{}", stdout(&o));
    assert!(stderr(&o).contains("99995 more rows not shown"), "{}", stderr(&o));
    let o = sstg(&["sql", "--format", "csv", "SELECT value FROM generate_series(1, 300000)"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let text = stdout(&o);
    assert_eq!((text.lines().count(), text.lines().last()), (300_001, Some("300000")));
    let o = sstg(&["sql", "--format", "json", "SELECT 1 AS x WHERE false"]);
    assert_eq!(stdout(&o), "[]\n", "{}", stderr(&o));
}

/// Text from outside reaches the terminal with its control characters escaped: a cell holding an ANSI escape or
/// a bidi override, and an error quoting one.
#[test]
fn control_characters_print_as_escapes() {
    let o = sstg(&["sql", "SELECT 'red ' || chr(27) || '[31mtext' AS s, 'abc' || chr(8238) || 'fed' AS t"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let out = stdout(&o);
    assert!(out.contains("red \\u{1b}[31mtext") && out.contains("abc\\u{202e}fed"), "{out}");
    assert!(!out.contains('\u{1b}') && !out.contains('\u{202e}'), "{out:?}");
    let o = sstg(&["sql", "SELECT x FROM nope\u{1b}[2J"]);
    assert!(!o.status.success());
    assert!(stderr(&o).contains("\\u{1b}") && !stderr(&o).contains('\u{1b}'), "{:?}", stderr(&o));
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
