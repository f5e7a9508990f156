#!/usr/bin/env bash
# The one test command: formatting, lints, the Rust tests (unit, property, SQL logic, CLI), doc tests, and
# the interop tests that read sstg's outputs with real clients (polars, DuckDB, NumPy, rosbags, mcap) and drive
# `sstg serve`'s page in a headless Chromium. It installs what it needs itself: a Python virtual environment in
# tests/.venv from tests/interop/requirements.txt, and Debian's chromium package.
#
#   tests/run.sh            everything
#   SSTG_SKIP_LINT=1 ...    skip fmt and clippy (quick local runs)
set -euo pipefail
cd "$(dirname "$0")/.."

started=$(date +%s)
# Each step says when it started, in seconds since the command began (where a fresh clone's time goes).
step() { printf '\n==> %s (at %d s)\n' "$*" "$(( $(date +%s) - started ))"; }

# The interop tests' Python environment (tests/.venv from tests/interop/requirements.txt) is set up in the
# background while Rust compiles: it is mostly downloading and unpacking, which the build does not wait on.
venv=tests/.venv
# The installs run in the background at the lowest CPU and disk priority: the build is what this command waits for,
# and they have until the interop step, minutes later, to finish.
lowest_priority() {
    renice -n 19 -p "$BASHPID" >/dev/null 2>&1 || true
    ionice -c 3 -p "$BASHPID" >/dev/null 2>&1 || true
}
setup_venv() {
    lowest_priority
    if [[ ! -x "$venv/bin/python" ]]; then
        python3 -m venv "$venv"
    fi
    local stamp="$venv/.requirements"
    if ! cmp -s tests/interop/requirements.txt "$stamp" 2>/dev/null; then
        "$venv/bin/pip" install --quiet --disable-pip-version-check -r tests/interop/requirements.txt
        cp tests/interop/requirements.txt "$stamp"
    fi
}
mkdir -p target
setup_venv >target/venv.log 2>&1 &
venv_job=$!

# The web page's test drives a real headless Chromium: Debian's package, installed in the background too (a
# download and an unpack, about as long as the build's first minutes). Nothing is installed when it is there.
setup_chromium() {
    lowest_priority
    if command -v chromium >/dev/null || command -v chromium-browser >/dev/null; then
        return 0
    fi
    local sudo=""
    if [[ $(id -u) -ne 0 ]]; then
        sudo="sudo"
    fi
    $sudo apt-get update -q
    DEBIAN_FRONTEND=noninteractive $sudo apt-get install -y -q --no-install-recommends chromium
}
setup_chromium >target/chromium.log 2>&1 &
chromium_job=$!

if [[ -z "${SSTG_SKIP_LINT:-}" ]]; then
    step "cargo fmt --check"
    cargo fmt --all -- --check
    # Clippy lints as the test build compiles: .cargo/config.toml makes tests/lint-wrapper (clippy-driver, which
    # compiles as rustc does and lints too) the compiler of the workspace's own crates in every build, so the
    # crates `cargo run -- demo` compiled are the ones the tests use, and nothing is compiled twice. Every target
    # the lints should see is built below (libraries, binaries, unit and integration tests; the workspace has no
    # benches or examples). The wrapper falls back to rustc without a clippy-driver; the lints are required here.
    sysroot_driver="$(rustc --print sysroot)/bin/clippy-driver"
    if [[ ! -x "$sysroot_driver" ]] && ! command -v clippy-driver >/dev/null; then
        echo "clippy-driver not found: install it with 'rustup component add clippy'" >&2
        exit 1
    fi
    step "build with clippy's lints (warnings are errors)"
    mkdir -p target
    cargo test --workspace --locked --no-run 2>&1 | tee target/lint.log
    # A lint is a warning (as in any build); here any warning the build prints fails. Cargo replays the warnings
    # of crates it did not recompile (the demo's build compiled most of them), so none is missed.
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

step "interop tests (Python: polars, DuckDB, NumPy, rosbags, mcap; Chromium)"
# The binary the test build made (the CLI tests run it), so no second build with another feature set.
export SSTG_BIN="$PWD/target/debug/sstg"
if [[ ! -x "$SSTG_BIN" ]]; then
    cargo build --locked -p sstg-cli
fi
if ! wait "$venv_job"; then
    cat target/venv.log >&2
    echo "setting up the Python environment in $venv failed (pip's output above)" >&2
    exit 1
fi
if ! wait "$chromium_job"; then
    cat target/chromium.log >&2
    echo "installing Debian's chromium for the web page's test failed (apt-get's output above)" >&2
    exit 1
fi
"$venv/bin/python" -m pytest -q tests/interop

printf "\n==> all tests passed in %d s\n" "$(( $(date +%s) - started ))"
