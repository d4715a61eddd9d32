#!/usr/bin/env bash
# Configures and builds iCART Garage.
#   [ICART_TARGETS="t1 t2"] scripts/build.sh [BUILD_DIR] [extra cmake args...]
# BUILD_DIR defaults to build/ (Release). Uses -j2 (the machine has 2 cores).
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
bdir=${1:-$root/build}
shift || true
gen=()
command -v ninja >/dev/null && gen=(-G Ninja)
if [[ ! -f $bdir/CMakeCache.txt ]]; then
  cmake -S "$root" -B "$bdir" "${gen[@]}" -DCMAKE_BUILD_TYPE=Release "$@"
elif (($#)); then
  cmake "$bdir" "$@"
fi
# ICART_TARGETS (space-separated) builds only those targets (scripts/test.sh).
read -r -a targets <<<"${ICART_TARGETS:-}"
cmake --build "$bdir" -j "${ICART_JOBS:-2}" ${targets[@]:+--target "${targets[@]}"}
