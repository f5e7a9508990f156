#!/usr/bin/env bash
# Measures the embedded world's perception against the paper and writes the figures, with the commit and the date,
# into docs/measurements.md (sections `perception`, `perception-ratios`, `controls-full`, `sensitivity`) and the
# README's benchmark block (`benchmark`); commit both files. Nothing in either is typed by hand.
#
#   tests/bench_perception.sh [--cache DIR]     (default data/cache; about 45 minutes on 2 cores with a cold cache)
#
# It runs, through the stage cache:
#   * `sstg bench perception` on full (gpt54, 120°): Table S4, S6, SR and the paired gains;
#   * the items-per-request ratios the world is calibrated on: 120°/90° for gpt54 and mimo, and qwen3b (on the 2×2
#     panorama, as the paper's Qwen lane) against gpt54 at 90°, on minival (the paper's split for them) and full;
#   * `sstg run pipelines/controls-full.toml`: Table 5's backend × FoV lanes on full with Wilson intervals, beside
#     the paper's Table 5;
#   * `sstg bench perception --sensitivity`: every free knob ×0.5 and ×2.
set -euo pipefail
cd "$(dirname "$0")/.."
cache=data/cache
if [[ "${1:-}" == "--cache" ]]; then cache="$2"; fi
cargo build --locked -p sstg-cli
work=target/bench-perception
mkdir -p "$work"
# A copy, so a build during the measurement does not change the binary under it.
cp target/debug/sstg "$work/sstg"
sstg="$work/sstg"
commit="$(git rev-parse --short HEAD)$(git diff --quiet HEAD || echo ' (with uncommitted changes)')"
stamp="$(date -u '+%Y-%m-%d %H:%M UTC')"
panorama=(--set detect.layout=panorama2x2 --set detect.parser=qwen-panorama-v1)

bench() { # NAME PRESET PROFILE FOV [settings...]
    local name=$1 preset=$2 profile=$3 fov=$4
    shift 4
    "$sstg" bench perception --preset "$preset" --profile "$profile" --fov "$fov" --cache "$cache" \
        --out "$work/runs/$name" "$@" > "$work/$name.md"
}

bench full-gpt54-120 full gpt54 120
{
    echo "## Perception against the paper (\`tests/bench_perception.sh\`)"
    echo
    echo "\`sstg bench perception --preset full --profile gpt54 --fov 120\` on $commit, $(nproc) cores, $stamp:"
    echo
    cat "$work/full-gpt54-120.md"
} | python3 tests/measurements.py perception

for preset in minival full; do
    bench "$preset-gpt54-90" "$preset" gpt54 90
    bench "$preset-gpt54-120" "$preset" gpt54 120
    bench "$preset-mimo-90" "$preset" mimo 90
    bench "$preset-mimo-120" "$preset" mimo 120
    bench "$preset-qwen3b-90" "$preset" qwen3b 90 "${panorama[@]}"
done
python3 - "$work" "$commit" "$stamp" <<'EOF' | python3 tests/measurements.py perception-ratios
import re, sys
work, commit, stamp = sys.argv[1:]
def items(name):
    text = open(f"{work}/{name}.md").read()
    return float(re.search(r"^\| items per request \| ([0-9.]+) \|", text, re.M).group(1))
# The paper's Table S4 items per request (minival: GPT-5.4 2.20 at 90°, 2.86 at 120°; MiMo 2.34, 3.01; Qwen 3.14).
paper = {"gpt54 120°/90°": 2.86 / 2.20, "mimo 120°/90°": 3.01 / 2.34, "qwen3b/gpt54 at 90°": 3.14 / 2.20}
print("## The items-per-request ratios of Table S4 (`tests/bench_perception.sh`)")
print()
print(f"`sstg bench perception` on {commit}, {stamp}; qwen3b is sent the 2×2 panorama (`detect.layout = \"panorama2x2\"`).")
print()
print("| ratio | paper (minival) | sstg minival | sstg full | minival within ±15 % | full within ±15 % |")
print("|---|---:|---:|---:|---|---|")
for name, (a, b) in {"gpt54 120°/90°": ("gpt54-120", "gpt54-90"), "mimo 120°/90°": ("mimo-120", "mimo-90"),
                     "qwen3b/gpt54 at 90°": ("qwen3b-90", "gpt54-90")}.items():
    ours = {p: items(f"{p}-{a}") / items(f"{p}-{b}") for p in ("minival", "full")}
    ok = {p: "yes" if abs(ours[p] / paper[name] - 1) <= 0.15 else "no" for p in ours}
    print(f"| {name} | {paper[name]:.2f} | {ours['minival']:.2f} | {ours['full']:.2f} | {ok['minival']} | {ok['full']} |")
print()
print("| lane | items per request, minival | full |")
print("|---|---:|---:|")
for lane in ("gpt54-90", "gpt54-120", "mimo-90", "mimo-120", "qwen3b-90"):
    print(f"| {lane} | {items('minival-' + lane):.2f} | {items('full-' + lane):.2f} |")
EOF

"$sstg" run pipelines/controls-full.toml --cache "$cache" --out "$work/runs/controls-full" > "$work/controls-full.log" 2>&1
python3 - "$work/runs/controls-full/tables/table5_controls_ci.csv" "$commit" "$stamp" > "$work/controls.md" <<'EOF'
import csv, sys
path, commit, stamp = sys.argv[1:]
# The paper's Table 5, SR camera node / raw / fused: its full row (1,000 episodes) and its minival controls (30).
paper = {("sim-gpt54", 120.0, "main"): ("0.835 / 0.920 / 0.926", "full"),
         ("sim-gpt54", 90.0): ("0.733 / 0.867 / 0.967", "minival"), ("sim-gpt54", 120.0): ("0.933 / 0.933 / 1.000", "minival"),
         ("sim-qwen3b", 90.0): ("0.400 / 0.333 / 0.500", "minival"), ("sim-mimo", 90.0): ("0.200 / 0.833 / 0.900", "minival"),
         ("sim-mimo", 120.0): ("0.567 / 0.567 / 0.633", "minival")}
rows = list(csv.DictReader(open(path)))
print(f"`sstg run pipelines/controls-full.toml` on {commit}, {stamp}: every lane on the full split (1,000 episodes, "
      "36 scenes) with Wilson 95 % intervals; the paper's controls are on its two-scene minival (30 episodes a lane).")
print()
print("| backend | FoV | lane | episodes | camera node | raw RGB-D | soft fusion | paper camera / raw / fused (split) | fusion gain here |")
print("|---|---:|---|---:|---|---|---|---|---|")
def sr(cell):
    return float(cell.split(" ")[0]) if cell else float("nan")
for r in rows:
    fov = float(r["FoV"])
    key = (r["Backend"], fov, "main") if r["Lane"] == "main" else (r["Backend"], fov)
    theirs, split = paper.get(key, ("–", ""))
    gain = sr(r["Soft fusion SR [95% CI]"]) - sr(r["Raw RGB-D SR [95% CI]"])
    print(f"| {r['Backend']} | {fov:g}° | {r['Lane']} | {r['Episodes']} | {r['Camera node SR [95% CI]']} | "
          f"{r['Raw RGB-D SR [95% CI]']} | {r['Soft fusion SR [95% CI]']} | {theirs} ({split}) | {gain:+.3f} |")
EOF
{
    echo "## Table 5's controls on the full split (\`tests/bench_perception.sh\`)"
    echo
    cat "$work/controls.md"
} | python3 tests/measurements.py controls-full

"$sstg" bench perception --sensitivity --preset full --profile gpt54 --fov 120 --cache "$cache" \
    --out "$work/runs/sensitivity" > "$work/sensitivity.md"
{
    echo "## Sensitivity to the free knobs (\`tests/bench_perception.sh\`)"
    echo
    echo "\`sstg bench perception --sensitivity --preset full --profile gpt54 --fov 120\` on $commit, $stamp."
    echo
    cat "$work/sensitivity.md"
} | python3 tests/measurements.py sensitivity

{
    echo "Paper against embedded for every Table 5 lane ($commit, $stamp; written by \`tests/bench_perception.sh\`):"
    echo
    grep -v '^`sstg run' "$work/controls.md" | sed '/./,$!d'
    echo
    echo "Which of the paper's conclusions survive each free knob ×0.5 and ×2 (\`sstg bench perception --sensitivity\`;"
    echo "the whole table, and the Table S4 ratios, are in [docs/measurements.md](docs/measurements.md)):"
    echo
    sed -n '/^| effect | baseline/,$p' "$work/sensitivity.md"
} | python3 tests/measurements.py --page README.md benchmark
