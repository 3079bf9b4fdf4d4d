#!/usr/bin/env bash
# 1 → 2 threads on a memory-resident render (issue 14, item 4): the conventional mode's
# render_s, N interleaved pairs of --threads 1 and --threads 2, per view; prints the medians,
# min–max and the speed-up of the medians and of the minima. Run it under bench/quiet.py.
# Usage: bench/scaling.sh BRICKCAST STORE [N] [-- extra render options]
set -euo pipefail
exe=$1; store=$2; shift 2
n=9
if [[ $# -gt 0 && $1 != -- ]]; then n=$1; shift; fi
[[ $# -gt 0 && $1 == -- ]] && shift
out=$(mktemp -d); trap 'rm -rf "$out"' EXIT
for v in 0,0,1 1,1,1; do
  a=""; b=""
  for _ in $(seq "$n"); do
    a+=" $("$exe" render "$store" -o "$out/x.png" --mode conventional --threads 1 --view $v "$@" --stats | awk '/^render time/{print $3}')"
    b+=" $("$exe" render "$store" -o "$out/x.png" --mode conventional --threads 2 --view $v "$@" --stats | awk '/^render time/{print $3}')"
  done
  python3 - "$store $* view $v" "$a" "$b" <<'PY'
import statistics, sys
name, a, b = sys.argv[1], sorted(map(float, sys.argv[2].split())), sorted(map(float, sys.argv[3].split()))
ma, mb = statistics.median(a), statistics.median(b)
print(f'{name}: 1 thread {ma:.4f} ({a[0]:.4f}–{a[-1]:.4f}) s, 2 threads {mb:.4f} ({b[0]:.4f}–{b[-1]:.4f}) s, '
      f'speed-up {ma / mb:.2f} (medians), {a[0] / b[0]:.2f} (minima)')
PY
done
