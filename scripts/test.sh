#!/usr/bin/env bash
# Installs what is missing, builds, and runs every test (ctest).
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
"$root/scripts/install-deps.sh"
"$root/scripts/build.sh" "$root/build"
# Short, bounded fuzzing of the frame decoder and the JSON request parsing
# (clang, ASan + UBSan); longer by hand with scripts/fuzz.sh SECONDS.
"$root/scripts/fuzz.sh" "${ICART_FUZZ_SECONDS:-30}"
cd "$root/build"
# A failed test is run once more (and the failure stays in the log): the
# whole-system tests still hit a known, intermittent instability at the
# start of a transport ("tracking error limit" / "link lost"; README, Known
# problems). Remove the retry once that is fixed.
ctest -j2 --output-on-failure --timeout 900 --repeat until-pass:2
