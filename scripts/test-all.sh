#!/usr/bin/env bash
# Every test of brickcast, on a fresh clone: the Rust workspace, then the suites that need more
# than cargo (each installs what it needs). The README's test command; `.ci/run` calls it.
set -euo pipefail
cd "$(dirname "$0")/.."
if ! command -v cargo >/dev/null 2>&1; then
  [ -f "$HOME/.cargo/env" ] && . "$HOME/.cargo/env"
fi

# ffmpeg: the MP4 output of `orbit` is tested with it (and must be under CI).
if ! command -v ffmpeg >/dev/null 2>&1; then
  sudo=""
  [ "$(id -u)" = 0 ] || sudo="sudo"
  if command -v apt-get >/dev/null 2>&1; then
    echo "installing ffmpeg with apt-get"
    $sudo apt-get update -qq && DEBIAN_FRONTEND=noninteractive $sudo apt-get install -y -qq ffmpeg >/dev/null \
      || echo "could not install ffmpeg: the MP4 test will say so"
  fi
fi

# What a test could not check on this machine (a kernel the CPU lacks, ffmpeg, O_DIRECT) is
# collected here by brickcast_testkit::not_tested and printed at the end.
untested="${CARGO_TARGET_DIR:-target}/not-tested.txt"
mkdir -p "$(dirname "$untested")"
: > "$untested"

# --all-features: the `bench` subcommands too (the shipped binary leaves them out), and the
# `mpi` feature, which needs an MPI library and libclang to build.
bash scripts/install-mpi.sh
echo "== Rust: cargo test --workspace --all-features"
cargo test --workspace --all-features

# >>> mpi suite >>>
echo "== MPI: mpirun -n 1, 2, 3, 4 and 8 (oversubscribed) brickcast render against one process,"
echo "   a failing rank, a killed rank, a refused command line, orbit over 1-3 ranks, serve over"
echo "   2 ranks, an OME-Zarr image of two channels in place"
echo "   (crates/cli/tests/mpi.rs; issue 22)"
cargo test -p brickcast --all-features --test mpi -- --ignored
# <<< mpi suite <<<

echo "== Python: pip install ./python into a fresh venv, then pytest (compares with the CLI binary"
echo "   that cargo test just built)"
target="${CARGO_TARGET_DIR:-target}"
BRICKCAST_CLI="$(realpath "$target/debug/brickcast" 2>/dev/null || true)"
[ -n "$BRICKCAST_CLI" ] && export BRICKCAST_CLI
bash python/run_tests.sh

# >>> conformance suite (conformance/README.md; issue 19) >>>
echo "== Conformance: the peers' shipped test files (nibabel, pydicom, pydicom-data, dipy,"
echo "   scikit-image, ITK examples, MRIcron templates) and files the peers' writers make,"
echo "   converted by the CLI and compared with the peers' readings (docs/conformance.md)"
[ -x "$target/debug/brickcast" ] || cargo build -p brickcast --all-features
BRICKCAST_CLI="$(realpath "$target/debug/brickcast")" bash conformance/run.sh
# <<< conformance suite <<<

echo "== Browser: the viewer in Debian's chromium (installed with apt-get when missing), driven by"
echo "   puppeteer-core against brickcast serve on a small generated store (docs/viewer.md)"
[ -x "$target/debug/brickcast" ] || cargo build -p brickcast --all-features
bash crates/server/browser-test/run.sh "$target/debug/brickcast"

echo "== Not tested on this machine"
if [ -s "$untested" ]; then sort -u "$untested"; else echo "(nothing: every capability was tested)"; fi
# The AVX-512 kernel cannot run on most development machines (AMD Zen 3, laptops): say so where
# nobody can miss it, since its bit-identity to the scalar kernel is then unchecked.
if grep -q avx512 "$untested" 2>/dev/null; then
  echo "################################################################################"
  echo "## WARNING: the AVX-512 packet kernel was NOT tested: this CPU lacks AVX-512F.  ##"
  echo "## Its bit-identity tests (crates/render/tests/packet.rs, exec/tests/exactness) ##"
  echo "## run only where AVX-512 exists: run them there before trusting a change to   ##"
  echo "## crates/render/src/packet/.                                                  ##"
  echo "################################################################################"
fi
