#!/usr/bin/env bash
# Measures navigable space against the size of the building (`sstg bench scale`: generated office floors from a
# house to a campus) with the release binary, and writes the table, with the commit and the date, into
# docs/measurements.md (section `bench-scale`; commit that file). About five minutes on 2 cores.
#
#   tests/bench_scale.sh [sstg bench scale options]
set -euo pipefail
cd "$(dirname "$0")/.."
cargo build --release --locked -p sstg-cli
log=target/bench-scale.log
target/release/sstg bench scale "$@" | tee "$log"
commit="$(git rev-parse --short HEAD)$(git diff --quiet HEAD || echo ' (with uncommitted changes)')"
{
    echo "## Navigable space against the size of the building (\`tests/bench_scale.sh $*\`)"
    echo
    echo "\`sstg bench scale\` on $commit, release build, $(nproc) cores, $(date -u '+%Y-%m-%d %H:%M UTC'): office floors"
    echo "from \`sstg map generate\` (seed 1), queries on one core, one-to-many stopped after 10 s per size, the topology"
    echo "with its derived pool and node cap, peak memory per size. The corner graph keeps an all-pairs table up to"
    echo "\`MAX_CORNER_NODES\` nodes and hub labels above it. Long queries: between points no query has seen, then the"
    echo "same pairs a third time, between known points (what each end sees and its virtual label kept, as for the"
    echo "method's fixed candidates and nodes)."
    echo
    grep '^|' "$log"
} | python3 tests/measurements.py bench-scale
