#!/usr/bin/env python3
"""Data-driven frames against their physical bound (issue 14, item 2).

For each case, runs `brickcast render STORE --stats-json --physical-bound` RUNS times and
prints the median (min–max) of total time, the physical bound (max of the memory-resident
render of the same frame and bytes read ÷ the file's sequential bandwidth, both measured in
the same run) and their ratio; and the frame rendered again from the renderer's cache (the
long-lived renderer's second frame) against the memory-resident render. Run it under
bench/quiet.py on a shared machine.

Usage: physical_bound.py BRICKCAST STORE [RUNS] [-- extra render options]
"""
import json, os, statistics, subprocess, sys, tempfile

def main():
    args = sys.argv[1:]
    extra = []
    if '--' in args:
        i = args.index('--')
        args, extra = args[:i], args[i + 1:]
    if len(args) < 2:
        sys.exit(__doc__)
    exe, store = args[0], args[1]
    runs = int(args[2]) if len(args) > 2 else 5
    cases = [
        ('data, skipping on', ['--mode', 'data']),
        ('data, skipping off', ['--mode', 'data', '--no-skip']),
    ]
    print(f'store: {store}; {runs} runs per case; options: {" ".join(extra) or "(none)"}')
    print(f'{"case":<22} {"total s":>22} {"bound s":>22} {"total/bound":>20}  render busy, I/O busy')
    with tempfile.TemporaryDirectory() as d:
        out, js = os.path.join(d, 'x.png'), os.path.join(d, 's.json')
        for name, opts in cases:
            rows = []
            for _ in range(runs):
                subprocess.run([exe, 'render', store, '-o', out, '--stats-json', js,
                                '--physical-bound', *opts, *extra], check=True,
                               stderr=subprocess.DEVNULL)
                rows.append(json.load(open(js)))
            def col(f):
                v = sorted(f(r) for r in rows)
                return f'{statistics.median(v):.3f} ({v[0]:.3f}–{v[-1]:.3f})'
            print(f'{name:<22} {col(lambda r: r["total_s"]):>22} '
                  f'{col(lambda r: r["physical_bound_s"]):>22} '
                  f'{col(lambda r: r["total_s"] / r["physical_bound_s"]):>20}  '
                  f'{statistics.median(r["render_busy_s"] for r in rows):.3f}, '
                  f'{statistics.median(r["io_busy_s"] for r in rows):.3f}')
            r = rows[len(rows) // 2]
            print(f'{"":<22} resident render {r["resident_render_s"]:.3f} s, '
                  f'{r["bytes_read"] / 2**20:.1f} MiB at {r["sequential_bytes_per_s"] / 1e9:.2f} GB/s; '
                  f'again from the cache {col(lambda r: r["warm_frame_s"])} s = '
                  f'{col(lambda r: r["warm_frame_s"] / r["resident_render_s"])}x the resident render')

if __name__ == '__main__':
    main()
