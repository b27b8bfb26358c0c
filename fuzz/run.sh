#!/usr/bin/env bash
# Fuzz daf's decoders and parsers: build the cargo-fuzz targets once, make seed inputs, then
# run each target in turn for a bounded time. Crashes land in fuzz/artifacts/TARGET/.
#   fuzz/run.sh                      # every target, 180 s each
#   fuzz/run.sh 60 sample_batch      # one target, 60 s
# Needs cargo-fuzz (`cargo install cargo-fuzz`) and only the stable toolchain: the targets
# are built without a sanitizer (`-s none`: safe Rust, panics are what we look for), which
# needs no nightly flag. With RUSTC_BOOTSTRAP=1 and `SANITIZER=address` the same runs under
# AddressSanitizer.
set -euo pipefail
cd "$(dirname "$0")/.."
secs=${1:-180}
[ "$#" -gt 0 ] && shift
if [ "$#" -eq 0 ]; then set -- mcap_reader wav_reader sample_batch agent_config; fi
san=${SANITIZER:-none}
# The file targets write their input to a temporary file: keep it in memory when possible.
if [ -z "${TMPDIR:-}" ] && [ -d /dev/shm ] && [ -w /dev/shm ]; then export TMPDIR=/dev/shm; fi
cargo fuzz build -s "$san"

# Seeds (not committed): a short simulated recording, its WAV channel and results, sample
# batches, the shipped configurations.
seeds=fuzz/seeds
rm -rf "$seeds"
mkdir -p "$seeds"/{mcap_reader,wav_reader,sample_batch,agent_config}
daf=${DAF:-target/release/daf}
[ -x "$daf" ] || { cargo build --release --bin daf; daf=target/release/daf; }
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
"$daf" simulate --bridge 10 --vehicle two-axle --vehicles 1 --speed-kmh 90 --road smooth \
  --noise none --seed 1 --out "$tmp/rec.mcap" --wav "$tmp/wav"
"$daf" replay "$tmp/rec.mcap" --quiet --format jsonl --output /dev/null --results "$tmp/results.mcap"
cp "$tmp/rec.mcap" "$tmp/results.mcap" "$seeds/mcap_reader/"
python3 - "$tmp/wav" "$seeds/wav_reader" <<'PY'
import pathlib, struct, sys
src, out = pathlib.Path(sys.argv[1]), pathlib.Path(sys.argv[2])
for wav in sorted(src.glob("*.wav")):
    side = wav.with_suffix(".json").read_bytes()
    data = wav.read_bytes()
    # Short and full versions: the fuzzer mutates the short one faster.
    for name, body in [("short", data[:4096]), ("full", data)]:
        (out / f"{wav.stem}-{name}").write_bytes(struct.pack("<H", len(side)) + side + body + b"\x10")
PY
printf '%s\n' '0{"t0_ns":1000,"period_ns":10000000,"values":[1.0,2.0,30.0,2.0]}' \
  '1{"t0_ns":1000,"period_ns":5000000,"values":[0.01,-0.02]}' > "$seeds/sample_batch/two"
cp config/agent.toml config/agent-live-example.toml "$seeds/agent_config/"
cp config/dls/*.toml "$seeds/agent_config/" 2>/dev/null || true

for t in "$@"; do
  mkdir -p "fuzz/corpus/$t"
  echo "== $t: ${secs} s"
  cargo fuzz run -s "$san" "$t" "fuzz/corpus/$t" "$seeds/$t" -- \
    -max_total_time="$secs" -timeout=20 -rss_limit_mb=4096 -max_len=262144 -print_final_stats=1
done
