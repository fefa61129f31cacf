#!/usr/bin/env bash
# Install everything the tests need into .venv (and Debian's Chromium for the
# browser end-to-end tests) and run the whole test suite.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh test
if ! command -v chromium >/dev/null 2>&1; then
    if [ "$(id -u)" = "0" ] && command -v apt-get >/dev/null 2>&1; then
        echo "installing Debian's chromium for the browser tests" >&2
        (apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq chromium chromium-driver) \
            >.venv/correlate-apt.log 2>&1 || echo "chromium could not be installed (see .venv/correlate-apt.log)" >&2
    else
        echo "chromium not found and not root: the browser tests will be skipped" >&2
    fi
fi
exec .venv/bin/python -m pytest -q "$@"
