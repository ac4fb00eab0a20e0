#!/usr/bin/env bash
# Install (if missing) the system libraries of the rendering tests (tests/test_rendering.py): Mesa's EGL
# (headless rendering, MUJOCO_GL=egl), OSMesa (MUJOCO_GL=osmesa; without it PyOpenGL raises
# NullFunctionError) and Xvfb (the human viewer under a virtual display). Needs root for apt-get; exits
# non-zero if something is missing and cannot be installed (the tests that need it then skip).
set -euo pipefail
missing=()
ldconfig -p | grep -q 'libEGL_mesa\.so' || missing+=(libegl1 libegl-mesa0)
ldconfig -p | grep -q 'libOSMesa\.so' || missing+=(libosmesa6)
command -v Xvfb >/dev/null || missing+=(xvfb)
[ ${#missing[@]} = 0 ] && exit 0
[ "$(id -u)" = 0 ] || { echo "gl.sh: missing ${missing[*]} and this is not root" >&2; exit 1; }
echo "gl.sh: installing ${missing[*]} (apt-get)" >&2
apt-get update -qq >&2
DEBIAN_FRONTEND=noninteractive apt-get install -y -qq "${missing[@]}" >&2
