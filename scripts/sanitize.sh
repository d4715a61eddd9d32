#!/usr/bin/env bash
# Builds everything with ASan + UBSan (GCC, RelWithDebInfo) in build-asan/
# and runs the test suite there. Any sanitizer report fails the test that
# triggered it (-fno-sanitize-recover=all).
#   scripts/sanitize.sh [ctest args...]
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
bdir=$root/build-asan
if [[ ! -f $bdir/CMakeCache.txt ]]; then
  cmake -S "$root" -B "$bdir" -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo \
    -DICART_SANITIZE=address,undefined -DICART_BUILD_BENCH=OFF
fi
cmake --build "$bdir" -j "${ICART_JOBS:-2}"
export ASAN_OPTIONS=detect_leaks=1:abort_on_error=1:strict_string_checks=1
export UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1
cd "$bdir"
ctest -j2 --output-on-failure --timeout 900 "$@"
