#!/usr/bin/env bash
# Debian's Chromium and ChromeDriver for the page tests (tests/heli_twin/test_pages.py), where they
# are missing and apt-get is available; never a downloaded browser build.
set -u
if command -v chromium >/dev/null 2>&1 && command -v chromedriver >/dev/null 2>&1; then
  exit 0
fi
if command -v apt-get >/dev/null 2>&1 && [ "$(id -u)" = "0" ]; then
  echo "setup: installing Debian's chromium and chromium-driver for the page tests"
  if (apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq chromium chromium-driver) \
      >/dev/null 2>&1; then
    exit 0
  fi
  echo "setup: apt-get could not install chromium and chromium-driver"
fi
echo "setup: the page tests need Debian's browser: apt-get install -y chromium chromium-driver"
exit 0
