#!/usr/bin/env bash
# A C compiler for the generated-code tests and `export`: the system cc, else gcc through apt-get.
set -u
if command -v cc >/dev/null 2>&1 || command -v gcc >/dev/null 2>&1 || command -v clang >/dev/null 2>&1; then
  exit 0
fi
if command -v apt-get >/dev/null 2>&1 && [ "$(id -u)" = "0" ]; then
  echo "setup: installing Debian's gcc (no C compiler found) for the generated C code"
  if (apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq gcc libc6-dev) >/dev/null 2>&1; then
    exit 0
  fi
  echo "setup: apt-get could not install gcc"
fi
echo "setup: no C compiler found; install gcc (or set CC) to compile the exported C code and run its tests"
exit 0
