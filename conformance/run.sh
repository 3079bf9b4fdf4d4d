#!/usr/bin/env bash
# The conformance suite (conformance/README.md): the peers' shipped test files converted with
# the brickcast CLI and compared with the peers' own readings; writes docs/conformance.md.
#
#   bash conformance/run.sh [--check] [--write-expected] [--only SUBSTRING]
#   bash conformance/run.sh --in-place [--only SUBSTRING] [--keep DIR]   (conformance/in_place.py alone)
#
# Installs what it needs: Debian's insighttoolkit5-examples and mricron-data (apt-get, when
# missing), and the peers of conformance/requirements.txt into a venv under the cargo target
# dir (${CARGO_TARGET_DIR:-target}/conformance-venv, reused while requirements.txt is the same).
# The CLI is $BRICKCAST_CLI, else ${CARGO_TARGET_DIR:-target}/debug/brickcast.
set -euo pipefail
cd "$(dirname "$0")/.."
target="${CARGO_TARGET_DIR:-target}"
python=${PYTHON:-python3}

sudo=""
[ "$(id -u)" = 0 ] || sudo="sudo"
missing=()
for p in insighttoolkit5-examples mricron-data; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if ! "$python" -c "import ensurepip, venv" >/dev/null 2>&1; then missing+=(python3-venv); fi
if [ ${#missing[@]} -gt 0 ] && command -v apt-get >/dev/null 2>&1; then
  echo "conformance: installing ${missing[*]} with apt-get"
  $sudo apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $sudo apt-get install -y -qq "${missing[@]}" >/dev/null \
    || echo "conformance: could not install ${missing[*]}: their files are left out (expected.toml will say so)"
fi

venv="$target/conformance-venv"
stamp="$venv/.requirements"
if [ ! -x "$venv/bin/python" ] || ! cmp -s conformance/requirements.txt "$stamp"; then
  rm -rf "$venv"
  "$python" -m venv "$venv"
  start=$(date +%s)
  "$venv/bin/pip" install --quiet --disable-pip-version-check -r conformance/requirements.txt
  cp conformance/requirements.txt "$stamp"
  echo "conformance: installed the peers into $venv in $(( $(date +%s) - start )) s"
fi

if [ -z "${BRICKCAST_CLI:-}" ]; then
  BRICKCAST_CLI="$(realpath "$target/debug/brickcast" 2>/dev/null || true)"
  if [ ! -x "$BRICKCAST_CLI" ]; then
    cargo build -p brickcast
    BRICKCAST_CLI="$(realpath "$target/debug/brickcast")"
  fi
fi
export BRICKCAST_CLI

# >>> in-place suite (conformance/in_place.py; issue 20) >>>
# OME-Zarr images written by zarr-python, rendered in place against their converted stores.
# `run.sh --in-place [ARGS]` runs it alone (ARGS: in_place.py's); otherwise it runs after the
# conversions (with --check when given), and either failing fails the run. With --only the
# conversions' filter applies and it is not run (said so).
if [ "${1:-}" = "--in-place" ]; then
  shift
  exec "$venv/bin/python" conformance/in_place.py "$@"
fi
status=0
"$venv/bin/python" conformance/conformance.py "$@" || status=$?
only=0
check=()
for a in "$@"; do
  case "$a" in
    --only|--only=*) only=1 ;;
    --check) check=(--check) ;;
  esac
done
if [ "$only" = 1 ]; then
  echo "conformance: --only: the in-place suite is not run (bash conformance/run.sh --in-place runs it)"
else
  "$venv/bin/python" conformance/in_place.py ${check[@]+"${check[@]}"} || { [ "$status" != 0 ] || status=1; }
fi
exit "$status"
# <<< in-place suite <<<
