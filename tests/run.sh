#!/usr/bin/env bash
# Install what the tests need, then lint and run the whole test suite.
# Usage: bash tests/run.sh [pytest arguments]
set -euo pipefail
cd "$(dirname "$0")/.."

# The library's dependencies at their newest releases (what a fresh install gets); the test tools
# at the versions in tests/constraints.txt (a new ruff release brings new lint rules).
python3 -m pip install --quiet --disable-pip-version-check -c tests/constraints.txt -e '.[test]'

# The report tests drive a real headless Chromium (Debian's package; no browser download).
if ! command -v chromium >/dev/null 2>&1; then
  if [ "$(id -u)" = 0 ] && command -v apt-get >/dev/null 2>&1; then
    echo "installing Debian's chromium for the report tests" >&2
    apt-get update -qq >/dev/null
    DEBIAN_FRONTEND=noninteractive apt-get install -y -qq chromium >/dev/null
  else
    echo "chromium is not installed: the browser tests will be skipped" >&2
  fi
fi

python3 -m ruff check fixturekit tests benchmarks parts
python3 -m pytest "$@"
