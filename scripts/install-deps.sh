#!/usr/bin/env bash
# Installs the Debian 12 packages iCART Garage needs, and only those missing.
# Idempotent: a second run installs nothing and needs no network.
set -euo pipefail

PKGS=(
  build-essential cmake ninja-build pkg-config git
  libeigen3-dev libompl-dev libfcl-dev libboost-dev
  libsqlite3-dev sqlite3 libssl-dev nlohmann-json3-dev libspdlog-dev libcli11-dev
  libgtest-dev libgmock-dev libbenchmark-dev
  clang libclang-rt-14-dev
  chromium
)
# Extra packages a caller may ask for (e.g. chromium for the browser test).
PKGS+=("$@")

missing=()
for p in "${PKGS[@]}"; do
  if ! dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed"; then
    missing+=("$p")
  fi
done

# The browser tests' npm packages (playwright-core, from package-lock.json;
# no browser download: they drive Debian's chromium). Needs the machine's npm.
npm_deps() {
  if command -v npm >/dev/null; then
    "$(dirname "$0")/../tests/browser/npm-ci.sh"
  else
    echo "install-deps: npm not found; the browser tests will not run" >&2
  fi
}

if ((${#missing[@]} == 0)); then
  echo "install-deps: all ${#PKGS[@]} packages present"
  npm_deps
  exit 0
fi

echo "install-deps: installing ${missing[*]}"
SUDO=""
if [[ $(id -u) -ne 0 ]]; then
  command -v sudo >/dev/null || { echo "install-deps: need root or sudo to install: ${missing[*]}" >&2; exit 1; }
  SUDO=sudo
fi
export DEBIAN_FRONTEND=noninteractive
$SUDO apt-get update -qq
$SUDO apt-get install -y -qq --no-install-recommends "${missing[@]}"
npm_deps
