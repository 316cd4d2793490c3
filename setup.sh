#!/usr/bin/env bash
# texval set-up on Debian 12, as root. Idempotent: a second run finds
# everything in place and only re-checks it.
#
#   bash setup.sh             install everything, then run the main job
#   bash setup.sh --no-run    install everything only (CI)
#
# 1. Debian packages: libllvm19 (Mitsuba's llvm_ad_rgb variant needs LLVM >= 16),
#    Mesa EGL for headless OpenGL, python3 + venv.
# 2. uv (pinned), in .tools/ unless uv is already on PATH.
# 3. The Python environment in .venv from uv.lock (uv sync --frozen: the dev and docs groups,
#    pyproject.toml's default-groups), byte-compiled.
# 4. three.js and Babylon.js for the threejs and babylon backends: npm ci from
#    package-lock.json into node_modules/ when it is missing or the lock's
#    checksum differs from the installed one's (Debian's nodejs and npm).
# 5. The main job: texval compare on the library scene spot_cube, writing its
#    images and result.json to out/spot_cube.
set -euo pipefail
cd "$(dirname "$0")"

UV_VERSION=0.13.14
DEB_PACKAGES="libllvm19 libegl1 libgl1 libopengl0 libegl-mesa0 libgl1-mesa-dri python3 python3-venv ca-certificates chromium"
# nodejs and npm: only when no node/npm is on PATH (a machine may bring its own Node.js)
command -v node >/dev/null 2>&1 || DEB_PACKAGES="$DEB_PACKAGES nodejs"
command -v npm >/dev/null 2>&1 || DEB_PACKAGES="$DEB_PACKAGES npm"

missing=""
for p in $DEB_PACKAGES; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing="$missing $p"
done
if [ -n "$missing" ]; then
  echo "setup: installing Debian packages:$missing" >&2
  export DEBIAN_FRONTEND=noninteractive
  apt-get update -qq
  apt-get install -y -qq --no-install-recommends $missing >&2
fi

if command -v uv >/dev/null 2>&1; then
  UV=$(command -v uv)
else
  if [ ! -x .tools/bin/uv ]; then
    echo "setup: installing uv $UV_VERSION into .tools" >&2
    python3 -m venv .tools
    .tools/bin/pip install -q "uv==$UV_VERSION" >&2
  fi
  UV=.tools/bin/uv
fi

export UV_PYTHON_DOWNLOADS=never
# --compile-bytecode and compileall: start-up reads .pyc files even where PYTHONDONTWRITEBYTECODE is set
# (without them every process compiles its imports from source; see the README's start-up table)
"$UV" sync --frozen --quiet --compile-bytecode >&2
.venv/bin/python -m compileall -q texval >/dev/null

# node_modules is stale when npm ci has not run since package-lock.json
# changed: after npm ci, texval stores the lock's SHA-256 in
# node_modules/.texval-lock.sha256, so any change to the lock (a package added,
# bumped or removed: three, babylonjs, ...) reinstalls. --ignore-scripts: the
# pinned packages' only install script is babylonjs's advertising message.
lock_sum=$(sha256sum package-lock.json | cut -d' ' -f1)
have_sum=$(cat node_modules/.texval-lock.sha256 2>/dev/null || true)
if [ ! -f node_modules/.package-lock.json ] || [ "$lock_sum" != "$have_sum" ]; then
  echo "setup: npm ci (package-lock.json sha256 $lock_sum)" >&2
  npm ci --no-audit --no-fund --ignore-scripts --loglevel=error >&2
  echo "$lock_sum" > node_modules/.texval-lock.sha256
fi

if [ "${1:-}" != "--no-run" ]; then
  .venv/bin/texval compare spot_cube --out out/spot_cube
fi
