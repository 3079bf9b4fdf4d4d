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

start=$(date +%s)
"$venv/bin/pip" install --quiet --disable-pip-version-check ./python
echo "pip install ./python: $(( $(date +%s) - start )) s"
# npe2 (light, no Qt) validates the napari manifest; napari itself is not needed by the tests.
"$venv/bin/pip" install --quiet --disable-pip-version-check "pytest>=7" npe2

# Run from the repository root with the venv's pytest (not `python -m pytest`, which would put
# the working directory on sys.path): `import brickcast` is the installed wheel.
"$venv/bin/pytest" -q python/tests "$@"
