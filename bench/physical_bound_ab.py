#!/usr/bin/env python3
"""Two brickcast binaries against the physical bound, in interleaved rounds (issue 23, item 4).

For each case (data-driven with skipping on, and off), runs `brickcast render STORE
--stats-json --physical-bound --out-npy` with binary A then B (B then A every other round),
RUNS rounds, and prints per binary the median (min–max) of the frame's total time, its
physical bound and their ratio, and the per-round ratio B/A of the total times. The images
(`.npy`) of A and B must be equal byte for byte in every run, or the script fails. Run it
under bench/quiet.py on a shared machine.

Usage: physical_bound_ab.py BIN_A BIN_B STORE [RUNS] [-- extra render options]
"""
import hashlib, json, os, statistics, subprocess, sys, tempfile


def med(v):
    v = sorted(v)
    return f'{statistics.median(v):.4f} ({v[0]:.4f}–{v[-1]:.4f})'


def main():
    args = sys.argv[1:]
    extra = []
    if '--' in args:
        i = args.index('--')
        args, extra = args[:i], args[i + 1:]
    if len(args) < 3:
        sys.exit(__doc__)
    bins = {'A': args[0], 'B': args[1]}
    store = args[2]
    runs = int(args[3]) if len(args) > 3 else 7
    cases = [('skipping on', ['--mode', 'data']),
             ('skipping off', ['--mode', 'data', '--no-skip'])]
    print(f'A = {bins["A"]}, B = {bins["B"]}; store {store}; {runs} interleaved rounds; '
          f'options: {" ".join(extra) or "(none)"}')
    with tempfile.TemporaryDirectory() as d:
        for name, opts in cases:
            rows = {'A': [], 'B': []}
            digest = None
            for r in range(runs):
                for k in ('A', 'B') if r % 2 == 0 else ('B', 'A'):
                    js, npy = os.path.join(d, 's.json'), os.path.join(d, 'x.npy')
                    subprocess.run([bins[k], 'render', store, '-o', os.path.join(d, 'x.png'),
                                    '--out-npy', npy, '--stats-json', js, '--physical-bound',
                                    *opts, *extra], check=True, stderr=subprocess.DEVNULL)
                    with open(npy, 'rb') as f:
                        h = hashlib.sha256(f.read()).hexdigest()
                    if digest is None:
                        digest = h
                    elif h != digest:
                        sys.exit(f'{name}: the image of {bins[k]} differs ({h} != {digest})')
                    with open(js) as f:
                        rows[k].append(json.load(f))
            print(f'{name}: images equal in all {2 * runs} runs (sha256 {digest[:16]})')
            for k in ('A', 'B'):
                v = rows[k]
                print(f'  {k}: total {med([x["total_s"] for x in v])} s, bound '
                      f'{med([x["physical_bound_s"] for x in v])} s, total/bound '
                      f'{med([x["total_s"] / x["physical_bound_s"] for x in v])}, first brick '
                      f'{med([x["first_brick_s"] for x in v])} s, render busy '
                      f'{med([x["render_busy_s"] for x in v])} s, warm frame/resident '
                      f'{med([x["warm_frame_s"] / x["resident_render_s"] for x in v])}')
            pair = [b['total_s'] / a['total_s'] for a, b in zip(rows['A'], rows['B'])]
            print(f'  B/A total, per round: {med(pair)}')


if __name__ == '__main__':
    main()
