#!/usr/bin/env bash
# Headless Chromium for the questionnaire's browser test (tests/integration/test_study_browser.py):
# Debian's chromium package (Playwright drives it through executable_path=/usr/bin/chromium; it never
# downloads a browser of its own). Needs root for apt-get; does nothing when chromium is already there.
set -euo pipefail
if command -v chromium >/dev/null 2>&1; then
  exit 0
fi
if [ "$(id -u)" != "0" ]; then
  echo "install_browser.sh: chromium is missing and installing it needs root (apt-get install chromium);" \
    "the browser test will be skipped" >&2
  exit 0
fi
export DEBIAN_FRONTEND=noninteractive
if ! { apt-get update -qq && apt-get install -y -qq --no-install-recommends chromium >/dev/null; }; then
  echo "install_browser.sh: apt-get could not install chromium; the browser test will be skipped" >&2
  exit 0
fi
command -v chromium
