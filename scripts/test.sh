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
ctest -j2 --output-on-failure --timeout 900
