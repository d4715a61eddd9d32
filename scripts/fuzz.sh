#!/usr/bin/env bash
# Builds the libFuzzer targets with clang (ASan + UBSan) and runs each for a
# bounded time. CI runs it short; run it longer by hand:
#   scripts/fuzz.sh [SECONDS_PER_TARGET]      (default 30)
# Crashes and sanitizer reports fail the run; reproducers land in out/fuzz/.
set -euo pipefail
# -Werror is the GCC build's job; clang's extra warnings stay warnings here.
root=$(cd "$(dirname "$0")/.." && pwd)
secs=${1:-30}
bdir=$root/build-fuzz
if [[ ! -f $bdir/CMakeCache.txt ]]; then
  CXX=clang++ cmake -S "$root" -B "$bdir" -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo \
    -DICART_FUZZ=ON -DICART_BUILD_TESTS=OFF -DICART_BUILD_BENCH=OFF -DICART_SANITIZE=address,undefined -DICART_WERROR=OFF
fi
cmake --build "$bdir" --target fuzz_frame_decoder fuzz_job_request -j "${ICART_JOBS:-2}"
out=$root/out/fuzz
mkdir -p "$out"
declare -A corpus=([fuzz_frame_decoder]=frame [fuzz_job_request]=job_request)
# The two targets run at once, one per core (each fuzzer is one process).
run() {
  local t=$1 work
  work=$(mktemp -d)
  cp "$root/fuzz/corpus/${corpus[$t]}/"* "$work/"
  "$bdir/bin/$t" -max_total_time="$secs" -max_len=8192 -artifact_prefix="$out/$t-" -print_final_stats=1 "$work" \
    >"$out/$t.log" 2>&1 || true
  rm -rf "$work"
}
pids=()
for t in fuzz_frame_decoder fuzz_job_request; do
  echo "== $t for ${secs}s"
  run "$t" &
  pids+=($!)
done
wait "${pids[@]}"
status=0
for t in fuzz_frame_decoder fuzz_job_request; do
  echo "== $t"
  grep -E "^#[0-9]+.*DONE|stat::number_of_executed_units|ERROR|SUMMARY|crash|deadly" "$out/$t.log" || true
  if ! grep -q "DONE" "$out/$t.log"; then
    echo "fuzz: $t did not run to its time limit (log: $out/$t.log)" >&2
    status=1
  fi
  if ls "$out/$t-"* >/dev/null 2>&1; then
    echo "fuzz: $t found a failure: $(ls "$out/$t-"*) (log: $out/$t.log)" >&2
    status=1
  fi
done
((status == 0)) && echo "fuzz: no crash, no sanitizer report"
exit "$status"
