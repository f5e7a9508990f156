#!/usr/bin/env bash
# Measures a newcomer's two README commands the way a newcomer meets them: a fresh clone of this checkout's HEAD
# with an empty target/ (the cargo registry cache as it is), then `cargo run -- demo`, then `tests/run.sh`.
# The clone goes beside this checkout, so `../shared` resolves as it does here, and is removed afterwards.
# Run it with nothing else busy: the figure is a wall time on this machine.
#
#   tests/fresh_clone.sh [DIR]      (default DIR: ../fresh-clone-<pid>)
set -euo pipefail
here="$(cd "$(dirname "$0")/.." && pwd)"
dest="${1:-$(dirname "$here")/fresh-clone-$$}"
if [[ -e "$dest" ]]; then
    echo "$dest exists; give another directory" >&2
    exit 2
fi
git clone -q "$here" "$dest"
trap 'rm -rf "$dest"' EXIT
cd "$dest"
log="$here/target/fresh-clone.log"
mkdir -p "$(dirname "$log")"
: > "$log"
clock() { date +%s; }
t0=$(clock)
cargo run --locked -- demo >>"$log" 2>&1 || { echo "the demo failed; see $log" >&2; exit 1; }
t1=$(clock)
tests/run.sh >>"$log" 2>&1 || { echo "tests/run.sh failed; see $log" >&2; exit 1; }
t2=$(clock)
mmss() { printf '%d min %02d s' $(( $1 / 60 )) $(( $1 % 60 )); }
echo "fresh clone of $(git rev-parse --short HEAD), $(nproc) cores:"
echo "  cargo run -- demo   $(mmss $(( t1 - t0 )))"
echo "  tests/run.sh        $(mmss $(( t2 - t1 )))"
echo "  both                $(mmss $(( t2 - t0 )))  (target: 12 min)"
echo "  log: $log"
