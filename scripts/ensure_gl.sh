#!/usr/bin/env bash
# Make an offscreen OpenGL library available to MuJoCo: OSMesa where possible, else EGL.
set -u
if ldconfig -p 2>/dev/null | grep -q 'libOSMesa\.so'; then
  exit 0
fi
if command -v apt-get >/dev/null 2>&1 && [ "$(id -u)" = "0" ]; then
  echo "setup: installing Debian's libosmesa6 for offscreen rendering"
  if (apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq libosmesa6) >/dev/null 2>&1; then
    exit 0
  fi
  echo "setup: apt-get could not install libosmesa6"
fi
if ldconfig -p 2>/dev/null | grep -q 'libEGL\.so'; then
  echo "setup: OSMesa is not available; rendering will use EGL (MUJOCO_GL=egl)"
else
  echo "setup: neither OSMesa nor EGL found; install libosmesa6 (Debian) to render videos"
fi
exit 0
