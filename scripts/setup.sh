#!/usr/bin/env bash
# TOHO Studio set-up: system packages, a virtual environment with everything, the glTF validator.
#   bash scripts/setup.sh studio   install, then start the studio on the bundled defaults
#   bash scripts/setup.sh test     install, then run the whole test suite (under Xvfb)
#   bash scripts/setup.sh install  install only
set -euo pipefail
cd "$(dirname "$0")/.."
what="${1:-install}"
shift || true

# 1. System packages (Debian/Ubuntu). Qt's xcb platform plugin and VTK's GL need these; Xvfb gives
#    tests a real X server (Qt's offscreen platform does not work with VTK's interactor).
SYSTEM_PACKAGES="python3 python3-venv python3-dev xvfb xauth libgl1 libgl1-mesa-dri libglx-mesa0
  libegl1 libosmesa6 libxkbcommon-x11-0 libxcb-cursor0 libxcb-icccm4 libxcb-keysyms1 libxcb-image0
  libxcb-render-util0 libxcb-shape0 libxcb-xinerama0 libxcb-randr0 libxcb-xfixes0 libxcb-xkb1
  libfontconfig1 libdbus-1-3 nodejs npm"
# node/npm may come from elsewhere (e.g. a NodeSource build): keep those
if command -v node >/dev/null && command -v npm >/dev/null; then
  SYSTEM_PACKAGES=$(echo $SYSTEM_PACKAGES | tr ' ' '\n' | grep -v -x -e nodejs -e npm | tr '\n' ' ')
fi
missing=""
for p in $SYSTEM_PACKAGES; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "ok installed" || missing="$missing $p"
done
if [ -n "$missing" ]; then
  if [ "$(id -u)" = 0 ] && command -v apt-get >/dev/null; then
    echo "== installing system packages:$missing"
    export DEBIAN_FRONTEND=noninteractive
    apt-get update -qq
    apt-get install -y -qq --no-install-recommends $missing >/dev/null
  else
    echo "== please install these system packages first (as root):$missing" >&2
  fi
fi

# 2. Python environment. torch is pinned (2.13.0); the CPU build is what these machines keep.
PY="${PYTHON:-python3}"
if [ ! -x .venv/bin/python ]; then
  echo "== creating .venv"
  "$PY" -m venv .venv
fi
echo "== installing toho-studio and its test tools into .venv"
.venv/bin/python -m pip install -q --disable-pip-version-check -e ".[test]"

# 3. The Khronos glTF validator (npm) for the export tests.
if [ -f tools/gltf_validator/package.json ] && [ ! -d tools/gltf_validator/node_modules ]; then
  echo "== installing the glTF validator (npm)"
  (cd tools/gltf_validator && { [ -f package-lock.json ] && npm ci --silent --no-audit --no-fund \
      || npm install --silent --no-audit --no-fund; })
fi

export XDG_CACHE_HOME="${XDG_CACHE_HOME:-$PWD/.cache}"
case "$what" in
  install) echo "== installed. Start the studio with: .venv/bin/toho-studio" ;;
  studio)
    if [ -z "${DISPLAY:-}${WAYLAND_DISPLAY:-}" ]; then
      echo "== no display found: starting the studio on a virtual screen (xvfb-run)"
      exec xvfb-run -a -s "-screen 0 1600x1000x24" .venv/bin/toho-studio "$@"
    fi
    exec .venv/bin/toho-studio "$@" ;;
  test)
    # the lint gates first (ruff, import-linter contracts, mypy on toho_core); any failure stops here
    bash scripts/lint.sh
    # pytest-xvfb starts Xvfb for the GUI tests; a hard cap keeps CI inside its time budget
    exec .venv/bin/python -m pytest -q "$@" ;;
  *) echo "usage: $0 [install|studio|test]" >&2; exit 2 ;;
esac
