#!/usr/bin/env bash
# Measures where users wait (`sstg bench speed`: a cold pipeline, the survey at two resolutions, a re-fusion, the
# paper tables alone, long geodesics) with the release binary, and writes its table, with the commit and the date,
# into docs/measurements.md (section `bench-speed`; commit that file). Run it with nothing else busy: a clean
# release build is about 20 minutes on 2 cores, the bench a few minutes more.
#
#   tests/bench_speed.sh [sstg bench speed options, e.g. --preset minival]
set -euo pipefail
cd "$(dirname "$0")/.."
cargo build --release --locked -p sstg-cli
log=target/bench-speed.log
target/release/sstg bench speed "$@" | tee "$log"
commit="$(git rev-parse --short HEAD)$(git diff --quiet HEAD || echo ' (with uncommitted changes)')"
{
    echo "## Where users wait (\`tests/bench_speed.sh $*\`)"
    echo
    echo "\`sstg bench speed\` on $commit, release build, $(nproc) cores, $(date -u '+%Y-%m-%d %H:%M UTC'):"
    echo
    grep '^|' "$log"
} | python3 tests/measurements.py bench-speed
