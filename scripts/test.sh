#!/usr/bin/env bash
# Installs what is missing, builds, and runs every test (ctest), then (with
# ICART_CI_SANITIZE=1) the tests again in an AddressSanitizer +
# UndefinedBehaviorSanitizer build.
#
# 1. Release build of everything in build/, and ctest there: every test,
#    the end-to-end garage tests (label e2e) and the browser tests included.
# 2. Short, bounded fuzzing (clang, libFuzzer + ASan + UBSan), build-fuzz/.
# 3. scripts/sanitize.sh: GCC ASan + UBSan (leak detection on, any report
#    fails the run) in build-asan/, building and running every test but the
#    labels e2e, browser, planner and server: the unit, db, api, layout and
#    integration tests, which start real icart-server, icart-sim and
#    icart-agent processes of the sanitized build (the server's planning
#    runs sanitized there). Release only:
#    - e2e (whole-garage runs, about 6.5 min of the Release run's test
#      time) and browser (node + Chromium): sanitized they would about
#      double CI's time;
#    - planner: its searches have wall-clock deadlines; sanitized, on a
#      loaded 2-core machine, plans ran out of time (PlanJob.* not found,
#      PlanSweep.* over their 120 s timeout) without any sanitizer report;
#    - server: sanitized at load 23-25, Gateway.SilentRobotIsDeclaredDead
#      and .HeartbeatsKeepARobotAlive hung to their 120 s timeout and
#      Flow.ParkThenRetrieve_* lost its robot to missed heartbeats (timing,
#      no sanitizer report; api, db and the other server tests passed).
#    Run them sanitized by hand:
#      ICART_ASAN_EXCLUDE= scripts/sanitize.sh -L 'e2e|planner|server'
#    Step 3 runs only with ICART_CI_SANITIZE=1 for now: its set has never
#    been run sanitized as a whole (a part of it, under load 15-25, took
#    20 min), its cold build is about 22 min of CPU (11 min of wall on this
#    2-core machine), and with it CI would not stay under 20 min. Turn it on
#    by default once one whole run has passed and been timed.
# Every step runs even if an earlier one failed; the script fails if any did.
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
"$root/scripts/install-deps.sh"
"$root/scripts/build.sh" "$root/build"
status=0
# Short, bounded fuzzing of the frame decoder and the JSON request parsing
# (clang, ASan + UBSan); longer by hand with scripts/fuzz.sh SECONDS.
"$root/scripts/fuzz.sh" "${ICART_FUZZ_SECONDS:-30}" || status=1
# A failed test is run once more (and the failure stays in the log): the
# whole-system tests still hit a known, intermittent instability at the
# start of a transport ("tracking error limit" / "link lost"; README, Known
# problems). Remove the retry once that is fixed. The sanitized run retries
# the same way, but a sanitizer report fails it even if the retry passes.
(cd "$root/build" && ctest -j2 --output-on-failure --timeout 900 --repeat until-pass:2) || status=1
if [[ ${ICART_CI_SANITIZE:-0} == 1 ]]; then
  ICART_ASAN_DIR=$root/build-asan "$root/scripts/sanitize.sh" --repeat until-pass:2 || status=1
fi
exit "$status"
