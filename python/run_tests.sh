#!/usr/bin/env bash
# Builds the Python package into a fresh virtual environment exactly as a user would
# (`pip install ./python` from the repository root, nothing else first) and runs its pytest
# suite. The render-vs-CLI tests use the `brickcast` binary cargo built (target/release or
# target/debug; BRICKCAST_CLI overrides); under CI they fail rather than skip without it.
#
#   bash python/run_tests.sh [pytest args...]     # BRICKCAST_VENV=dir keeps the venv there
set -euo pipefail
cd "$(dirname "$0")/.."

python=${PYTHON:-python3}
if [ -n "${BRICKCAST_VENV:-}" ]; then
  venv=$BRICKCAST_VENV
else
  tmp=$(mktemp -d)
  trap 'rm -rf "$tmp"' EXIT
  venv=$tmp/venv
fi
# Debian splits venv (and pip inside it) into python3-venv: install it when missing.
if ! "$python" -c "import ensurepip, venv" >/dev/null 2>&1; then
  sudo=""
  [ "$(id -u)" = 0 ] || sudo="sudo"
  $sudo apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $sudo apt-get install -y -qq python3-venv >/dev/null
fi
"$python" -m venv "$venv"

# The binding crate is its own cargo workspace (python/Cargo.toml): format-check and lint it
# here, as `cargo fmt --all` and clippy at the root do not reach it.
if command -v cargo >/dev/null 2>&1; then
  cargo fmt --manifest-path python/Cargo.toml -- --check
  cargo clippy --manifest-path python/Cargo.toml --all-targets -- -D warnings
fi

run=()
extra=("")
# >>> napari suite >>>
# The plugin in a real napari (python/tests/test_napari_model.py, test_napari_qt.py): the
# `[napari]` extra as a user installs it (napari with PyQt5; the versions pinned to those the
# tests were written against), pytest-qt, and the X server napari's OpenGL canvas needs (Qt's
# offscreen platform fails inside vispy): Xvfb and the xcb libraries, installed with apt-get
# when missing; pytest then runs under xvfb-run. BRICKCAST_NAPARI=0 leaves it out (the napari
# tests then skip; under CI they fail).
if [ "${BRICKCAST_NAPARI:-1}" != 0 ]; then
  start=$(date +%s)
  extra=("[napari]" "napari==0.9.2" "pyqt5==5.15.11" "pytest-qt>=4")
  xpkgs="xvfb xauth libxcb-icccm4 libxcb-keysyms1 libxcb-xinerama0 libxcb-image0
    libxcb-render-util0 libxcb-randr0 libxcb-shape0 libxcb-xfixes0 libxcb-xkb1
    libxkbcommon-x11-0 libgl1-mesa-dri"
  missing=""
  for p in $xpkgs; do dpkg -s "$p" >/dev/null 2>&1 || missing="$missing $p"; done
  if [ -n "$missing" ] && command -v apt-get >/dev/null 2>&1; then
    sudo=""
    [ "$(id -u)" = 0 ] || sudo="sudo"
    echo "installing with apt-get:$missing"
    $sudo apt-get update -qq
    # shellcheck disable=SC2086
    DEBIAN_FRONTEND=noninteractive $sudo apt-get install -y -qq $missing >/dev/null
  fi
  echo "Xvfb: $(( $(date +%s) - start )) s"
  command -v xvfb-run >/dev/null 2>&1 && run=(xvfb-run -a -s "-screen 0 1280x1024x24")
fi
# <<< napari suite <<<

start=$(date +%s)
"$venv/bin/pip" install --quiet --disable-pip-version-check "./python${extra[0]}" "${extra[@]:1}"
echo "pip install ./python${extra[0]}: $(( $(date +%s) - start )) s"
# npe2 (light, no Qt) validates the napari manifest.
"$venv/bin/pip" install --quiet --disable-pip-version-check "pytest>=7" npe2


# Run from the repository root with the venv's pytest (not `python -m pytest`, which would put
# the working directory on sys.path): `import brickcast` is the installed wheel.
"${run[@]}" "$venv/bin/pytest" -q python/tests "$@"
