#!/usr/bin/env bash
# The whole test suite, set-up included (README "Run the tests").
# Installs robolab with its test extra, Debian's Chromium for the browser tests when it is
# missing (as root, through apt-get), checks lint, format and types, then runs pytest.
# Extra arguments go to pytest, e.g.  scripts/test.sh -m "not browser"  or  -k locus.
set -euo pipefail
cd "$(dirname "$0")/.."

python3 -m pip install --quiet --disable-pip-version-check -e '.[test]'

if ! command -v chromium >/dev/null 2>&1; then
    if [ "$(id -u)" = "0" ] && command -v apt-get >/dev/null 2>&1; then
        echo "scripts/test.sh: installing Debian's chromium for the browser tests"
        apt-get update -qq
        DEBIAN_FRONTEND=noninteractive apt-get install -y -qq chromium >/dev/null
    else
        echo "scripts/test.sh: chromium not found; browser tests will be skipped" \
             "(install it with: sudo apt-get install -y chromium)" >&2
    fi
fi

python3 -m ruff check src tests
python3 -m ruff format --check src tests
python3 -m mypy  # src/, as configured in pyproject.toml
python3 -m pytest "$@"
