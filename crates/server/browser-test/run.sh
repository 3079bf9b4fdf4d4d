#!/usr/bin/env bash
# The viewer's real-browser test: installs Debian's chromium when it is missing (apt-get; no
# browser is downloaded), installs puppeteer-core and pngjs with npm (exactly the versions of
# package-lock.json), makes a small store and a store of two channels with the binary and runs
# test.mjs against them.
# Usage: run.sh BRICKCAST_BINARY [STORE [TF]]
set -euo pipefail
here="$(cd "$(dirname "$0")" && pwd)"
bin="$(realpath "${1:?usage: run.sh BRICKCAST_BINARY [STORE [TF]]}")"
# What the test needs from Debian: chromium, and node with npm (apt-get as root, else sudo).
sudo=""
[ "$(id -u)" = 0 ] || sudo="sudo"
need=()
command -v chromium >/dev/null 2>&1 || need+=(chromium)
command -v node >/dev/null 2>&1 || need+=(nodejs)
command -v npm >/dev/null 2>&1 || need+=(npm)
if [ ${#need[@]} -gt 0 ]; then
  echo "installing ${need[*]} with apt-get"
  $sudo apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $sudo apt-get install -y -qq "${need[@]}" >/dev/null
fi
cd "$here"
# The versions of package-lock.json exactly (committed; `npm ci` refuses a stale one).
npm ci --no-audit --no-fund --silent >/dev/null
store="${2:-}"
tf="${3:-$here/../../../docs/examples/phantom-u16.tf}"
tmp=""
if [ -z "$store" ]; then
  tmp="$(mktemp -d)"
  trap 'rm -rf "$tmp"' EXIT
  store="$tmp/phantom.bcs"
  "$bin" generate -o "$store" --dims 192,192,160 --dtype u16 >/dev/null
fi
# A second store of two channels (noise, 64³ u8 each): the page's channel rows.
[ -n "$tmp" ] || { tmp="$(mktemp -d)"; trap 'rm -rf "$tmp"' EXIT; }
head -c 262144 /dev/urandom > "$tmp/c0.raw"
head -c 262144 /dev/urandom > "$tmp/c1.raw"
"$bin" convert "$tmp/c0.raw" "$tmp/c1.raw" --dims 64,64,64 --dtype u8 -o "$tmp/two.bcs" >/dev/null
BRICKCAST="$bin" STORE="$store" STORE2="$tmp/two.bcs" TF="$tf" CHROMIUM="$(command -v chromium)" node test.mjs
