#!/usr/bin/env bash
# Measures a newcomer's two README commands the way a newcomer meets them: a fresh clone of this checkout's HEAD
# into an empty directory with nothing beside it (no reference folder, no target/; the cargo registry cache as it
# is), then `cargo run -- demo`, then `tests/run.sh`. It fails when either command fails, and on success writes the
# figures, with the commit and the date, into docs/measurements.md (section `fresh-clone`; commit that file).
# Run it with nothing else busy: the figure is a wall time on this machine.
#
#   tests/fresh_clone.sh [DIR]      (default: a new empty directory under ${TMPDIR:-/tmp})
set -euo pipefail
here="$(cd "$(dirname "$0")/.." && pwd)"
if [[ $# -gt 0 ]]; then
    parent="$1"
    if [[ -e "$parent" && -n "$(ls -A "$parent")" ]]; then
        echo "$parent is not empty; give an empty or new directory" >&2
        exit 2
    fi
    mkdir -p "$parent"
else
    parent="$(mktemp -d "${TMPDIR:-/tmp}/sstg-fresh-clone.XXXXXX")"
fi
dest="$parent/sstg"
git clone -q "$here" "$dest"
trap 'rm -rf "$dest"' EXIT
cd "$dest"
commit="$(git rev-parse --short HEAD)"
log="$here/target/fresh-clone.log"
mkdir -p "$(dirname "$log")"
: > "$log"
clock() { date +%s; }
t0=$(clock)
cargo run --locked -- demo >>"$log" 2>&1 || { echo "the demo failed in the fresh clone; see $log" >&2; exit 1; }
t1=$(clock)
tests/run.sh >>"$log" 2>&1 || { echo "tests/run.sh failed in the fresh clone; see $log" >&2; exit 1; }
t2=$(clock)
mmss() { printf '%d min %02d s' $(( $1 / 60 )) $(( $1 % 60 )); }
summary="$(grep -E '^(Summary|test result:|[0-9]+ passed)' "$log" | tail -n 3 || true)"
report="$(cat <<MD
## A newcomer's two commands (\`tests/fresh_clone.sh\`)

A clone of $commit into an empty directory with nothing beside it, on $(nproc) cores, $(date -u '+%Y-%m-%d %H:%M UTC'):

| command | wall time |
|---|---|
| \`cargo run -- demo\` (build and demo) | $(mmss $(( t1 - t0 ))) |
| \`tests/run.sh\` (every test) | $(mmss $(( t2 - t1 ))) |
| both (target: 12 min) | $(mmss $(( t2 - t0 ))) |

The tests' closing lines:

\`\`\`text
$summary
\`\`\`
MD
)"
echo "$report"
printf '%s\n' "$report" | python3 "$here/tests/measurements.py" fresh-clone
echo "log: $log"
