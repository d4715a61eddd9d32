#!/usr/bin/env bash
# Builds the tests with AddressSanitizer + UndefinedBehaviorSanitizer (GCC,
# -O1 -g1, leak detection on) and runs them there. CI runs it after the
# Release tests (scripts/test.sh); by hand:
#   scripts/sanitize.sh [ctest args...]
# Environment:
#   ICART_ASAN_DIR      build dir (default build-asan/)
#   ICART_ASAN_EXCLUDE  ctest labels neither built nor run here (default
#                       "e2e browser planner server"); the set is chosen by label: every
#                       icart-tests-<label> target (cmake/IcartTargets.cmake)
#                       but these is built, ctest -LE runs all but these.
#
# Any sanitizer report fails the run: our code is built with
# -fno-sanitize-recover=all and run with halt_on_error, and every report, of
# a test binary or of a process a test started (icart-server, icart-sim,
# icart-agent, ... from the same build, via ICART_BIN_DIR), is also written
# under <build>/sanitizer-reports/; if any is there after ctest, the run
# fails and prints it, whatever the test itself made of its child's exit.
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
bdir=${ICART_ASAN_DIR:-$root/build-asan}
read -r -a exclude <<<"${ICART_ASAN_EXCLUDE-e2e browser planner server}"

# -O1 -g1: file:line in every report at less than half the compile time of
# -O2 -g (server/src/router.cpp with ASan: 16 s CPU against 34 s).
flags=(-DCMAKE_BUILD_TYPE=RelWithDebInfo "-DCMAKE_CXX_FLAGS_RELWITHDEBINFO=-O1 -g1 -DNDEBUG"
       -DICART_SANITIZE=address,undefined -DICART_BUILD_BENCH=OFF)
if [[ ! -f $bdir/CMakeCache.txt ]]; then
  cmake -S "$root" -B "$bdir" -G Ninja "${flags[@]}"
else
  cmake "$bdir" "${flags[@]}" >/dev/null
fi

targets=()
while read -r t; do
  label=${t#icart-tests-}
  skip=0
  for x in "${exclude[@]}"; do [[ $label == "$x" ]] && skip=1; done
  ((skip)) || targets+=("$t")
done < <(ninja -C "$bdir" -t targets all | sed -n 's/^\(icart-tests-[A-Za-z0-9_-]*\): phony$/\1/p' | sort -u)
echo "sanitize: building ${targets[*]}"
cmake --build "$bdir" --target "${targets[@]}" -j "${ICART_JOBS:-2}"

reports=$bdir/sanitizer-reports
rm -rf "$reports"
mkdir -p "$reports"
supp=$root/scripts/sanitizer-suppressions
export ASAN_OPTIONS=detect_leaks=1:halt_on_error=1:abort_on_error=1:strict_string_checks=1:check_initialization_order=1:log_path=$reports/asan:log_exe_name=1
export LSAN_OPTIONS=suppressions=$supp/lsan.supp:print_suppressions=0
export UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1:log_path=$reports/ubsan:log_exe_name=1

exclude_re=$(IFS='|'; echo "${exclude[*]}")
cd "$bdir"
status=0
ctest -j2 --output-on-failure --timeout 900 ${exclude_re:+-LE "^($exclude_re)\$"} "$@" || status=$?
if compgen -G "$reports/*" >/dev/null; then
  echo "sanitize: sanitizer reports (also in $reports):" >&2
  for f in "$reports"/*; do echo "== $f" >&2; cat "$f" >&2; done
  status=1
fi
exit "$status"
