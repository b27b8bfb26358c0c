#!/usr/bin/env bash
# Issue 18's study and simulate figures, median of 5 runs each, with the machine's load:
#   cargo build --release && scripts/bench/issue18.sh
# (the replay figures: docs/benchmarks.md, "Issue 18", the Python-written files and the
# NumPy peer; the shards: scripts/bench/shards.sh).
set -euo pipefail
cd "$(dirname "$0")/../.."
daf=${DAF:-target/release/daf}
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
sed 's/^crossings_per_bridge = .*/crossings_per_bridge = 20/' config/studies/bd7-stock.toml >"$work/st20.toml"
median() { sort -g | sed -n 3p; }
echo "load before: $(cut -d' ' -f1-3 /proc/loadavg)"
for i in 1 2 3 4 5; do
  rm -rf "$work/st"
  s=$(date +%s.%N)
  "$daf" study --config "$work/st20.toml" --out "$work/st" >/dev/null
  awk -v s="$s" -v e="$(date +%s.%N)" 'BEGIN { print e - s }'
done | median | awk '{ printf "daf study, 620 crossings (bd7-stock, 20 per bridge): %.2f s, %.0f crossings/s\n", $1, 620 / $1 }'
for i in 1 2 3 4 5; do
  s=$(date +%s.%N)
  "$daf" simulate --scenario config/scenarios/bd7-stock-30m.toml --vehicles 40 --out "$work/sim.mcap" >/dev/null 2>&1
  awk -v s="$s" -v e="$(date +%s.%N)" 'BEGIN { print e - s }'
done | median >"$work/sim.s"
awk -v b="$(stat -c %s "$work/sim.mcap")" '{ printf "daf simulate, bd7-stock-30m, 40 vehicles, 1 kHz: %.2f s, %.1f ms/vehicle, %.1f MB\n", $1, 1000 * $1 / 40, b / 1e6 }' "$work/sim.s"
echo "load after: $(cut -d' ' -f1-3 /proc/loadavg)"
