#!/usr/bin/env bash
# Every test of brickcast, on a fresh clone: the Rust workspace, then the suites that need more
# than cargo (each installs what it needs). The README's test command; `.ci/run` calls it.
set -euo pipefail
cd "$(dirname "$0")/.."
if ! command -v cargo >/dev/null 2>&1; then
  [ -f "$HOME/.cargo/env" ] && . "$HOME/.cargo/env"
fi

echo "== Rust: cargo test --workspace"
cargo test --workspace

echo "== Python: pip install ./python into a fresh venv, then pytest (compares with the CLI binary"
echo "   that cargo test just built)"
bash python/run_tests.sh

echo "== Browser: the viewer in Debian's chromium (installed with apt-get when missing), driven by"
echo "   puppeteer-core against brickcast serve on a small generated store (docs/viewer.md)"
[ -x target/debug/brickcast ] || cargo build -p brickcast
bash crates/server/browser-test/run.sh target/debug/brickcast
