#!/usr/bin/env bash
# The one test command: formatting, lints, the Rust tests (unit, property, SQL logic, CLI), doc tests, and
# the interop tests that read sstg's outputs with real clients (polars, DuckDB, NumPy, rosbags, mcap). It installs what it
# needs itself: a Python virtual environment in tests/.venv from tests/interop/requirements.txt.
#
#   tests/run.sh            everything
#   SSTG_SKIP_LINT=1 ...    skip fmt and clippy (quick local runs)
set -euo pipefail
cd "$(dirname "$0")/.."

step() { printf '\n==> %s\n' "$*"; }
started=$(date +%s)

if [[ -z "${SSTG_SKIP_LINT:-}" ]]; then
    step "cargo fmt --check"
    cargo fmt --all -- --check
    # Clippy lints while the test build compiles: clippy-driver wraps rustc for the workspace's crates (what
    # `cargo clippy` does, in check mode), so the dependencies are compiled once, for the tests and the demo,
    # instead of a second time for a check build. Warnings are errors. Every target the lints should see is
    # built below (libraries, binaries, unit and integration tests; the workspace has no benches or examples).
    export RUSTC_WORKSPACE_WRAPPER="$(rustc --print sysroot)/bin/clippy-driver"
    export CLIPPY_ARGS="-D__CLIPPY_HACKERY__warnings__CLIPPY_HACKERY__"
    if [[ ! -x "$RUSTC_WORKSPACE_WRAPPER" ]]; then
        RUSTC_WORKSPACE_WRAPPER="$(command -v clippy-driver || true)"
    fi
    if [[ -z "$RUSTC_WORKSPACE_WRAPPER" ]]; then
        echo "clippy-driver not found: install it with 'rustup component add clippy'" >&2
        exit 1
    fi
    step "build with clippy's lints (warnings are errors)"
    mkdir -p target
    cargo test --workspace --locked --no-run 2>&1 | tee target/lint.log
    # CLIPPY_ARGS is clippy's own channel to its driver; should a toolchain stop honouring it, a lint would only
    # warn, so any warning the build prints (cargo replays cached ones) fails here too.
    if grep -q '^warning' target/lint.log; then
        echo "the build printed warnings (above); they are errors" >&2
        exit 1
    fi
fi

step "dependency rules (ARCHITECTURE.md)"
python3 tests/check_dependencies.py

step "Rust tests (unit, property, SQL logic tests in tests/sql, CLI)"
if cargo nextest --version >/dev/null 2>&1; then
    cargo nextest run --workspace --locked --no-fail-fast
else
    cargo test --workspace --locked --no-fail-fast
fi
step "doc tests"
cargo test --workspace --locked --doc

step "interop tests (Python: polars, DuckDB, NumPy, rosbags, mcap)"
# The binary the test build made (the CLI tests run it), so no second build with another feature set.
export SSTG_BIN="$PWD/target/debug/sstg"
if [[ ! -x "$SSTG_BIN" ]]; then
    cargo build --locked -p sstg-cli
fi
venv=tests/.venv
if [[ ! -x "$venv/bin/python" ]]; then
    python3 -m venv "$venv"
fi
stamp="$venv/.requirements"
if ! cmp -s tests/interop/requirements.txt "$stamp" 2>/dev/null; then
    "$venv/bin/pip" install --quiet --disable-pip-version-check -r tests/interop/requirements.txt
    cp tests/interop/requirements.txt "$stamp"
fi
"$venv/bin/python" -m pytest -q tests/interop

step "all tests passed in $(( $(date +%s) - started )) s"
