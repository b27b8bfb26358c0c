#!/usr/bin/env bash
# Issue 18 item 4: a population study run as N shards one after another on this machine,
# each through the cluster recipes' own command lines, merged, and compared byte for byte
# with one unsharded run; prints the wall time of each and the node-hours 9.9 M crossings
# (the thesis's 319 076 BD7 × 31 bridges) would take at the measured rate.
#   scripts/bench/shards.sh [STUDY.toml] [N]       (default: bd7-stock at 20 per bridge, 4)
# Shard i runs as Slurm array task i (deploy/study-slurm.sh, the variables Slurm sets) when
# i is even and as Kubernetes Indexed Job pod i (the Job's `daf study --shard
# "${JOB_COMPLETION_INDEX}/N"`) when odd; the merge is the recipes' `daf study merge`.
set -euo pipefail
cd "$(dirname "$0")/../.."
daf=${DAF:-target/release/daf}
n=${2:-4}
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
if [ -n "${1:-}" ]; then
  cfg=$1
else
  cfg=$work/st20.toml
  sed 's/^crossings_per_bridge = .*/crossings_per_bridge = 20/' config/studies/bd7-stock.toml >"$cfg"
fi
now() { date +%s.%N; }
calc() { awk "BEGIN { print $1 }"; }
mkdir -p "$work/sharded" "$work/one"
t0=$(now)
for ((i = 0; i < n; i++)); do
  s=$(now)
  if ((i % 2 == 0)); then
    SLURM_ARRAY_TASK_ID=$i SLURM_ARRAY_TASK_COUNT=$n DAF=$daf \
      deploy/study-slurm.sh "$cfg" "$work/sharded" >/dev/null
  else
    JOB_COMPLETION_INDEX=$i sh -c "exec \"$daf\" study --config \"$cfg\" --out \"$work/sharded\" --shard \"\${JOB_COMPLETION_INDEX}/$n\"" >/dev/null
  fi
  printf 'shard %d/%d: %.2f s\n' "$i" "$n" "$(calc "$(now) - $s")"
done
DAF=$daf deploy/study-slurm.sh --merge "$cfg" "$work/sharded" >/dev/null
t1=$(now)
"$daf" study --config "$cfg" --out "$work/one" >/dev/null
t2=$(now)
rows=$(($(wc -l <"$work/one/study.csv") - 1))
cmp "$work/sharded/study.csv" "$work/one/study.csv"
sharded=$(calc "$t1 - $t0")
one=$(calc "$t2 - $t1")
printf 'merged study.csv of %d shards: byte-identical to one run (%d rows)\n' "$n" "$rows"
printf '%d shards one after another, merge included: %.2f s; one run: %.2f s\n' "$n" "$sharded" "$one"
rate=$(calc "$rows / $one")
printf 'this node (%d cores): %.0f crossings/s; 9.9 M crossings: %.1f node-hours\n' \
  "$(nproc)" "$rate" "$(calc "9900000 / $rate / 3600")"
