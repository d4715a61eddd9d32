#!/usr/bin/env bash
# The main job: install what is missing, build (Release), run the demo.
# Until the garage demo exists, the demo is the paper's experiment in the
# three controller modes; figures and CSVs go to out/experiment/.
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
"$root/scripts/install-deps.sh"
"$root/scripts/build.sh" "$root/build"
out=$root/out/experiment
mkdir -p "$out"
for mode in off on improved; do
  echo "== icart-experiment --compensation $mode"
  "$root/build/bin/icart-experiment" --compensation "$mode" --out "$out/$mode"
done
echo "figures: $out/*/experiment.svg"
