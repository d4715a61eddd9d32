#!/usr/bin/env bash
# The main job: install what is missing, build (Release), run the garage demo:
# icart-server, icart-sim (lockstep) and the robot agents of garages/demo.json
# park and retrieve a sequence of cars through the REST API; progress and a
# summary are printed, the live map goes to out/demo/garage.svg and the DB
# stays in out/demo/run/ (see docs/e2e.md).
#
#   scripts/demo.sh                 the garage demo, pair P1 (extra options go to
#                                   icart-demo, e.g. --cars 10, --json, --stay,
#                                   --pairs P1,P2)
#   scripts/demo.sh --experiment    the paper's experiment in its three controller
#                                   modes instead (figures and CSVs in out/experiment/)
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
"$root/scripts/install-deps.sh"
"$root/scripts/build.sh" "$root/build"
cd "$root"
if [[ "${1:-}" == "--experiment" ]]; then
  out=$root/out/experiment
  mkdir -p "$out"
  for mode in off on improved; do
    echo "== icart-experiment --compensation $mode"
    "$root/build/bin/icart-experiment" --compensation "$mode" --out "$out/$mode"
  done
  echo "figures: $out/*/experiment.svg"
  exit 0
fi
# icart-demo defaults: --garage garages/demo.json --out out/demo (relative to the repo root).
# One pair unless --pairs is given: with both pairs of the demo garage, pairs
# still come into contact (README, "Known problems"; docs/e2e.md).
args=("$@")
if [[ " $* " != *" --pairs"* ]]; then args=(--pairs P1 "${args[@]}"); fi
exec "$root/build/bin/icart-demo" "${args[@]}"
