#!/usr/bin/env bash
# Installs what is missing, builds, and runs every test (ctest); then the
# same tests, except the whole-system ones (labels e2e, browser), again in
# an ASan + UBSan build. ICART_SANITIZE=0 skips that second pass.
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
"$root/scripts/install-deps.sh"
"$root/scripts/build.sh" "$root/build"
# Short, bounded fuzzing of the frame decoder and the JSON request parsing
# (clang, ASan + UBSan); longer by hand with scripts/fuzz.sh SECONDS.
"$root/scripts/fuzz.sh" "${ICART_FUZZ_SECONDS:-30}"
(cd "$root/build" && ctest -j2 --output-on-failure --timeout 900)
if [[ ${ICART_SANITIZE:-1} != 0 ]]; then
  # Whole-system runs (a garage of real processes for minutes of simulated
  # time) are left to the plain build: under ASan they take 3-5 times as long.
  # scripts/sanitize.sh with no arguments runs them too.
  "$root/scripts/sanitize.sh" -LE 'e2e|browser'
fi
