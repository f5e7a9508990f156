#!/usr/bin/env bash
# Measures `sstg serve` under load (`sstg bench serve`) on the full split's map, with the release binary: 1, 8 and
# 32 concurrent clients for 30 s each on loopback, then SIGKILL under load and a restart, counting acknowledged
# operations lost. Writes the table, with the commit and the date, into docs/measurements.md (section
# `bench-serve`; commit that file). About four minutes on 2 cores once built and once the full run is cached.
#
#   tests/bench_serve.sh [sstg bench serve options]
set -euo pipefail
cd "$(dirname "$0")/.."
cargo build --release --locked -p sstg-cli
run=target/bench-serve/full
target/release/sstg run pipelines/full.toml --out "$run" >target/bench-serve.run.log 2>&1 ||
    { cat target/bench-serve.run.log >&2; exit 1; }
log=target/bench-serve.log
status=0
target/release/sstg bench serve --run "$run" "$@" | tee "$log" || status=$?
commit="$(git rev-parse --short HEAD)$(git diff --quiet HEAD || echo ' (with uncommitted changes)')"
{
    echo "## \`sstg serve\` under load (\`tests/bench_serve.sh${*:+ $*}\`)"
    echo
    echo "\`sstg bench serve\` on $commit, release build, $(nproc) cores, $(date -u '+%Y-%m-%d %H:%M UTC'): the full split's"
    echo "map (\`pipelines/full.toml\`), the server in its own process with 4 workers, clients on the same machine over"
    echo "loopback, each looping over a request (\"find the <category>\" from a scene's first node), a rejected arrival"
    echo "at its first goal (planning the next from there) and a read-back. Latencies from connect to the last byte."
    echo
    grep -v '^sstg serve on' "$log" | sed '/./,$!d'
    echo
    grep '^sstg serve on' "$log"
} | python3 tests/measurements.py bench-serve
exit "$status"
