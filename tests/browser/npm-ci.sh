#!/usr/bin/env bash
# Installs tests/browser/node_modules from package-lock.json with `npm ci`
# (the npm registry; never a browser download: the tests use Debian's
# /usr/bin/chromium). Does nothing when node_modules already matches the lock.
set -euo pipefail
cd "$(dirname "$0")"
stamp=node_modules/.icart-lock
if [[ -f $stamp ]] && cmp -s package-lock.json "$stamp"; then
  echo "browser test deps: up to date"
  exit 0
fi
command -v npm >/dev/null || { echo "npm is missing (apt-get install npm)" >&2; exit 1; }
# playwright-core has no install script; PLAYWRIGHT_SKIP_BROWSER_DOWNLOAD is a belt and braces.
PLAYWRIGHT_SKIP_BROWSER_DOWNLOAD=1 npm ci --no-audit --no-fund --loglevel=error
cp package-lock.json "$stamp"
echo "browser test deps: installed"
