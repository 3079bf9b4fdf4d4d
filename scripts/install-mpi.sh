#!/usr/bin/env bash
# Installs what the cargo feature `mpi` (crates/mpi, `mpirun -n N brickcast render`) needs to
# build and test, when it is missing: an MPI library and launcher (Open MPI), libclang (the
# `mpi` crate's bindgen) and pkgconf (how it finds the library). Debian/Ubuntu's apt-get;
# sudo when not root. `.ci/run` and `scripts/test-all.sh` call it, since `--all-features`
# builds the feature.
set -euo pipefail
have_clang() {
  ldconfig -p 2>/dev/null | grep -q 'libclang' && return 0
  compgen -G "/usr/lib/llvm-*/lib/libclang*.so*" >/dev/null && return 0
  compgen -G "/usr/lib/*/libclang*.so*" >/dev/null
}
if command -v mpicc >/dev/null 2>&1 && command -v mpirun >/dev/null 2>&1 \
  && command -v pkg-config >/dev/null 2>&1 && have_clang; then
  exit 0
fi
if ! command -v apt-get >/dev/null 2>&1; then
  echo "install-mpi.sh: install an MPI library (Open MPI or MPICH), libclang and pkg-config" >&2
  exit 1
fi
sudo=""
[ "$(id -u)" = 0 ] || sudo="sudo"
echo "installing libopenmpi-dev openmpi-bin libclang-dev pkgconf with apt-get"
$sudo apt-get update -qq
DEBIAN_FRONTEND=noninteractive $sudo apt-get install -y -qq \
  libopenmpi-dev openmpi-bin libclang-dev pkgconf >/dev/null
