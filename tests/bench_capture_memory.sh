#!/usr/bin/env bash
# Measures the peak resident memory of ingest and of `sstg capture check` on a capture of several gigabytes
# (`sstg bench capture-memory`: 640×640 noise images zstd cannot shrink, so the bag is as large as its images)
# with the release binary, and writes the figures, with the commit and the date, into docs/measurements.md
# (section `capture-memory`; commit that file). The capture stays in DIR/capture for reruns; it needs about
# twice its size free on disk (the capture and the ingested frames).
#
#   tests/bench_capture_memory.sh [--gb 5] [--dir data/bench/capture-memory]
set -euo pipefail
cd "$(dirname "$0")/.."
cargo build --release --locked -p sstg-cli
log=target/bench-capture-memory.log
target/release/sstg bench capture-memory "$@" | tee "$log"
commit="$(git rev-parse --short HEAD)$(git diff --quiet HEAD || echo ' (with uncommitted changes)')"
{
    echo "## Memory on a capture of several gigabytes (\`tests/bench_capture_memory.sh $*\`)"
    echo
    echo "\`sstg bench capture-memory\` on $commit, release build, $(nproc) cores, $(date -u '+%Y-%m-%d %H:%M UTC'):"
    echo
    echo "| | |"
    echo "|---|---|"
    awk '{ l = substr($0, 1, 34); v = substr($0, 36); gsub(/^ +| +$/, "", l); gsub(/^ +| +$/, "", v);
           print "| " l " | " v " |" }' "$log"
} | python3 tests/measurements.py capture-memory
