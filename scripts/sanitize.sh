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
# icart-agent, ... from the same build, via ICART_BIN_DIR), is looked for
# after ctest, whatever the test itself made of its child's exit:
# - ASan and LSan reports are written under <build>/sanitizer-reports/;
# - UBSan's are not: built together with ASan (GCC 12), it ignores log_path
#   and writes to stderr. So the test's own output (ctest keeps all of it in
#   Testing/Temporary/LastTest.log) and the stderr files of the processes
#   the tests start are searched too: TMPDIR is <build>/sanitizer-tmp/ and
#   the tests keep their run directories there (ICART_TEST_KEEP and the
#   like).
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
bdir=${ICART_ASAN_DIR:-$root/build-asan}
read -r -a exclude <<<"${ICART_ASAN_EXCLUDE-e2e browser planner server}"

# -O1 -g1 (file:line in every report), but -O0 for the template-heavy
# network and storage code (ICART_SANITIZE_O0), which is I/O-bound at run
# time: server/src/net.cpp with ASan + UBSan, GCC 12, takes 101 s at -O1 and
# 53 s at -O0. Measured cold (2026-12-17, quiet machine): all at -O1, 1268 s
# of CPU; all at -O0, 881 s, but the simulations and the controller's Eigen
# code ran up to 20 times slower (Experiment.IsDeterministic 26.5 s against
# 1.1 s) and the tests took longer than the build saved; as here, 1154 s of
# CPU (9.6 min of wall) and 66 s of tests.
flags=(-DCMAKE_BUILD_TYPE=RelWithDebInfo "-DCMAKE_CXX_FLAGS_RELWITHDEBINFO=-O1 -g1 -DNDEBUG"
       "-DICART_SANITIZE_O0=server;api;db;launch;tests/api;tests/db"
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
# The integration tests start icart-server (the server label excludes only
# its own tests) and skip when it is absent, so it is built here whatever
# the labels.
targets+=(icart-server)
echo "sanitize: building ${targets[*]}"
cmake --build "$bdir" --target "${targets[@]}" -j "${ICART_JOBS:-2}"

reports=$bdir/sanitizer-reports
rm -rf "$reports" "$bdir/sanitizer-tmp"
mkdir -p "$reports" "$bdir/sanitizer-tmp"
export TMPDIR=$bdir/sanitizer-tmp ICART_TEST_KEEP=1 ICART_E2E_KEEP=1 ICART_KEEP_RUN_DIR=1
supp=$root/scripts/sanitizer-suppressions
export ASAN_OPTIONS=detect_leaks=1:halt_on_error=1:abort_on_error=1:strict_string_checks=1:check_initialization_order=1:log_path=$reports/asan:log_exe_name=1
export LSAN_OPTIONS=suppressions=$supp/lsan.supp:print_suppressions=0
export UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1:log_path=$reports/ubsan:log_exe_name=1

exclude_re=$(IFS='|'; echo "${exclude[*]}")
cd "$bdir"
status=0
# gtest_discover_tests leaves a <binary>_NOT_BUILT entry, without labels,
# for each test binary that was not built (those of the excluded labels).
ctest -j2 --output-on-failure --timeout 900 -LE "^(${exclude_re:+$exclude_re|}flaky)\$" -E '_NOT_BUILT$' "$@" || status=$?
# The quarantined (flaky) tests of what was built run apart: a failure is
# reported and does not fail the run; a sanitizer report from them does (below).
ctest -j2 --output-on-failure --timeout 900 -L '^flaky$' ${exclude_re:+-LE "^($exclude_re)\$"} -E '_NOT_BUILT$' "$@" ||
  echo "sanitize: a quarantined (flaky) test failed; it does not fail the run (docs/testing.md)"
if compgen -G "$reports/*" >/dev/null; then
  echo "sanitize: sanitizer reports (also in $reports):" >&2
  for f in "$reports"/*; do echo "== $f" >&2; cat "$f" >&2; done
  status=1
fi
pattern=': runtime error: |ERROR: (AddressSanitizer|LeakSanitizer)'
while read -r f; do
  echo "== sanitize: a sanitizer report in $f:" >&2
  grep -E -A30 "$pattern" "$f" | head -80 >&2
  status=1
done < <(grep -rlE "$pattern" Testing/Temporary/LastTest.log "$TMPDIR" 2>/dev/null)
exit "$status"
