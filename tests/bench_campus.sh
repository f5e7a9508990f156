#!/usr/bin/env bash
# Measures the whole method at building scale: `pipelines/campus.toml` (survey, ingest, detect, ground, fuse, plan,
# verify, evaluate) on generated campus floors from a house's size to about 20,000 m², cold (each size into an
# empty cache), with the release binary. Writes the table, with the commit and the date, into
# docs/measurements.md (section `bench-campus`; commit that file). About ten minutes on 2 cores.
#
#   tests/bench_campus.sh [WIDTHxDEPTH ...]     (default: 25x20 45x30 70x50 100x75 150x100 170x120)
set -euo pipefail
cd "$(dirname "$0")/.."
cargo build --release --locked -p sstg-cli
sizes=("$@")
[ ${#sizes[@]} -gt 0 ] || sizes=(25x20 45x30 70x50 100x75 150x100 170x120)
work=target/bench-campus
rm -rf "$work"
mkdir -p "$work"
for size in "${sizes[@]}"; do
    w=${size%x*}
    d=${size#*x}
    echo "campus: $w × $d m" >&2
    start=$(date +%s.%N)
    target/release/sstg run pipelines/campus.toml --out "$work/$size" --cache "$work/cache-$size" \
        --set world.campus.width_m="$w" --set world.campus.depth_m="$d" > "$work/$size.log" 2>&1 ||
        { cat "$work/$size.log" >&2; exit 1; }
    end=$(date +%s.%N)
    target/release/sstg world info --world "$work/$size/world" > "$work/$size.info"
    cp "$work/$size/tables/table4_ablation.md" "$work/$size.table4.md"
    echo "$size $start $end" >> "$work/runs.txt"
    # A building's run and cache hold gigabytes of frames: only the log, the world's summary and Table 4 stay.
    rm -rf "$work/$size" "$work/cache-$size"
done
commit="$(git rev-parse --short HEAD)$(git diff --quiet HEAD || echo ' (with uncommitted changes)')"
{
    echo "## The whole method at building scale (\`tests/bench_campus.sh $*\`)"
    echo
    echo "\`sstg run pipelines/campus.toml\` on $commit, release build, $(nproc) cores, $(date -u '+%Y-%m-%d %H:%M UTC'):"
    echo "one generated campus floor per size (\`world.campus.width_m\`, \`depth_m\`; 200 episodes), each run cold into"
    echo "an empty cache. Stage times and peaks are the run's own lines (each stage's resident high-water mark);"
    echo "plan is both lanes' plan, verify and evaluate."
    echo
    python3 - "$work" <<'EOF'
import re, sys, pathlib
work = pathlib.Path(sys.argv[1])
print("| footprint | navigable m² | rooms | survey nodes | frames | world s | survey s | ingest s | detect s | ground s "
      "| plan s | whole run s | largest stage peak MiB | SR, + residual recovery |")
print("|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|")
for line in (work / "runs.txt").read_text().splitlines():
    size, start, end = line.split()
    log = (work / f"{size}.log").read_text()
    stages = {m[1]: (float(m[2]), int(m[3])) for m in re.finditer(r"^(\S+)\s+ran in ([0-9.]+) s, peak (\d+) MiB", log, re.M)}
    rows = {}
    for listed in re.findall(r"rows: ([^\n]+)", log):
        for item in listed.split(", "):
            name, count = item.split(" ")
            rows.setdefault(name, count)
    info = (work / f"{size}.info").read_text().splitlines()[2].split()
    area, rooms = float(info[4]), int(info[2])
    t = lambda name: stages.get(name, (0.0, 0))[0]
    plan = sum(v[0] for k, v in stages.items() if k.split(".")[0] in ("plan", "verify", "evaluate"))
    peak = max(v[1] for v in stages.values())
    table4_path = work / f"{size}.table4.md"
    table4 = table4_path.read_text() if table4_path.exists() else ""
    sr = next((r.split("|")[6].strip() for r in table4.splitlines() if "residual recovery" in r), "–")
    w, d = size.split("x")
    print(f"| {w} × {d} m | {area:.0f} | {rooms} | {rows.get('nodes', '–')} | {rows.get('frames', '–')} | {t('world'):.1f} "
          f"| {t('survey'):.1f} | {t('ingest'):.1f} | {t('detect'):.1f} | {t('ground'):.1f} | {plan:.1f} "
          f"| {float(end) - float(start):.0f} | {peak} | {sr} |")
EOF
} | tee "$work/table.md" | python3 tests/measurements.py bench-campus
