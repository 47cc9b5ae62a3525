#!/usr/bin/env bash
# What the test suite needs besides Python packages: the system's Chromium, which the
# playground's browser tests (tests/test_playground_browser.py) drive through Playwright.
# Playwright's own browser download is never used. Installs it with apt-get when it is missing
# (as root, or through sudo); without apt-get it says so, and the browser tests skip (under
# CI=true they fail instead).
set -euo pipefail
if command -v chromium >/dev/null 2>&1 || command -v chromium-browser >/dev/null 2>&1; then
  exit 0
fi
if ! command -v apt-get >/dev/null 2>&1; then
  echo "ensure-test-deps: no chromium and no apt-get: install Chromium by hand for the browser tests" >&2
  exit 0
fi
sudo=""
if [ "$(id -u)" != 0 ]; then sudo="sudo"; fi
echo "ensure-test-deps: installing chromium (apt-get) for the playground's browser tests" >&2
$sudo apt-get update -qq
DEBIAN_FRONTEND=noninteractive $sudo apt-get install -y -qq --no-install-recommends chromium >/dev/null
