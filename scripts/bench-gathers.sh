#!/bin/bash
# Gathers against scalar loads in the AVX2 kernel (docs/performance.md § Gathers or loads):
# scripts/bench-gathers.sh STORE VIEW [render options...] prints, per kernel, the median and
# min–max CPU time (perf task-clock, ms) of 7 interleaved one-thread 1024² renders.
B=${BRICKCAST:-target/release/brickcast}; S=$1; V=$2; shift 2
for r in 1 2 3 4 5 6 7; do for k in avx2 avx2-loads; do
  t=$(perf stat -x, -e task-clock $B render $S -o ${TMPDIR:-/tmp}/bench-gathers.png --view $V --size 1024x1024 --threads 1 --mode conventional --kernel $k "$@" 2>&1 >/dev/null | grep task-clock | cut -d, -f1)
  echo "$k $t"; done; done | python3 -c "
import sys,statistics as st,collections
d=collections.defaultdict(list)
for l in sys.stdin: k,t=l.split(); d[k].append(float(t))
a,b=d['avx2'],d['avx2-loads']
print('avx2 %.0f (%.0f-%.0f)  loads %.0f (%.0f-%.0f)  gathers/loads median %.3f min %.3f'%(st.median(a),min(a),max(a),st.median(b),min(b),max(b),st.median(a)/st.median(b),min(a)/min(b)))"
