#!/usr/bin/env bash
# Installs what is missing, builds, and runs every test (ctest): each test
# once, in one of two builds.
#
# 1. Release build in build/: every program (icart-programs: the server,
#    simulator, agent, demo, tools and benchmarks) and the tests of the
#    labels e2e, browser, planner, server and realtime, run there:
#    - e2e (whole-garage runs) and browser (node + Chromium): sanitized they
#      would about double CI's time;
#    - planner: its searches have wall-clock deadlines; sanitized, on a
#      loaded 2-core machine, plans ran out of time (PlanJob.* not found,
#      PlanSweep.* over their 120 s timeout) without any sanitizer report;
#    - server: sanitized at load 23-25, Gateway.SilentRobotIsDeclaredDead
#      and .HeartbeatsKeepARobotAlive hung to their 120 s timeout and
#      Flow.ParkThenRetrieve_* lost its robot to missed heartbeats (timing,
#      no sanitizer report);
#    - realtime: the control step's allocation and lock counters replace
#      malloc and pthread_mutex_lock, as the sanitizers do.
#    Run the sanitized ones by hand:
#      ICART_ASAN_EXCLUDE= scripts/sanitize.sh -L 'e2e|planner|server'
# 2. Short, bounded fuzzing (clang, libFuzzer + ASan + UBSan), build-fuzz/.
# 3. scripts/sanitize.sh: GCC ASan + UBSan (leak detection on, any report
#    fails the run) in build-asan/: the other labels, unit, db, api, layout
#    and integration, whose tests start real icart-server, icart-sim and
#    icart-agent processes of the sanitized build. They are not run in
#    Release as well: a second build of them is about 2 min of CI.
# ICART_CI_SANITIZE=0 skips step 3 and runs every test in Release instead.
# Every step runs even if an earlier one failed; the script fails if any did.
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
"$root/scripts/install-deps.sh"
release_labels=(e2e browser planner server realtime)
status=0
if [[ ${ICART_CI_SANITIZE:-1} == 1 ]]; then
  targets=(icart-programs)
  for l in "${release_labels[@]}"; do
    [[ $l == browser ]] || targets+=("icart-tests-$l")  # the browser tests are node scripts
  done
  ICART_TARGETS="${targets[*]}" "$root/scripts/build.sh" "$root/build"
  select=(-L "^($(IFS='|'; echo "${release_labels[*]}"))\$")
else
  "$root/scripts/build.sh" "$root/build"
  select=()
fi
# Short, bounded fuzzing of the frame decoder and the JSON request parsing
# (clang, ASan + UBSan); longer by hand with scripts/fuzz.sh SECONDS.
"$root/scripts/fuzz.sh" "${ICART_FUZZ_SECONDS:-30}" || status=1
# Every test runs once; none is rerun. The tests labelled flaky
# (docs/testing.md: each with its measured failure record) run apart after
# the others, and their failures are reported without failing the run.
# The whole-garage tests keep their run directories (DB with the jobs and
# the transports' telemetry, every process's log) in build/test-runs, so
# that a failure in CI can be read afterwards (4-5 MB per 3-pair run).
rm -rf "$root/build/test-runs"
mkdir -p "$root/build/test-runs"
(cd "$root/build" && TMPDIR=$root/build/test-runs ICART_E2E_KEEP=1 \
  ctest -j2 --output-on-failure --timeout 900 "${select[@]}" -LE '^flaky$') || status=1
# The quarantined ones of this build (integration runs sanitized, below).
quarantine=(-L '^flaky$')
[[ ${ICART_CI_SANITIZE:-1} == 1 ]] && quarantine+=(-LE '^integration$')
(cd "$root/build" && TMPDIR=$root/build/test-runs ICART_E2E_KEEP=1 \
  ctest -j2 --output-on-failure --timeout 900 "${quarantine[@]}") ||
  echo "test.sh: a quarantined (flaky) test failed; it does not fail the run (docs/testing.md)"
if [[ ${ICART_CI_SANITIZE:-1} == 1 ]]; then
  ICART_ASAN_DIR=$root/build-asan "$root/scripts/sanitize.sh" || status=1
fi
exit "$status"
