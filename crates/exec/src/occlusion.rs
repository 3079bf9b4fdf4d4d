//! Occlusion that skips I/O: bricks that no live ray can still reach are never read.
//!
//! A ray that has terminated (`A > 1 − 1/512`) needs no more bricks. For every brick we keep
//! its **reach**: the number of rays of the image (all ray groups) whose path of samples enters
//! the brick and that have not terminated early. Rays that finish by leaving the volume are not
//! subtracted (they have already passed, and so read, every brick on their path), so the reach
//! over-estimates the live rays that still need a brick, never under-estimates it: a reach of
//! zero means that no unfinished ray will ever ask for the brick. Transparent bricks (never
//! read) are not counted.
//!
//! **Paths, exactly.** Sample `k`'s base voxel is `Ray::fixed(k) >> 8`; each coordinate is
//! monotone in `k` (see `order.rs`), so the samples whose base voxel lies in one brick form one
//! contiguous run of `k`, and the path is the sequence of owner bricks of these runs. `walk`
//! (the reference, in the tests) visits it brick by brick: from the first sample of a run it estimates, in f64 from the slab
//! of the brick, the first sample outside, then corrects the estimate with exact
//! [`Ray::fixed`] evaluations (a galloping, then binary, search on the monotone predicate "the
//! base voxel has left the brick"). That costs a few position evaluations per brick instead of
//! one per sample, and gives exactly the bricks the kernel asks for (`tests` below compares it
//! with stepping every sample). The scheduler counts with [`walk_opaque`], which crosses runs of
//! transparent bricks (not counted) a cube at a time, as the rays themselves do.
//!
//! **When.** The reach of every ray is computed once, in parallel, by the scheduler after the
//! first batch in which some ray terminated early (before that no brick on a ray's path can
//! have lost its last reader; the readers meanwhile read the start of the order, which is
//! needed anyway: nothing is skipped until the reach exists) — and not at all if the readers
//! have by then reached the end of the order, as they do on fast storage, where there is
//! nothing left to skip, or if no ray terminates early. When the scheduler finishes a ray that
//! terminated early, it walks the ray's path again and subtracts it ([`Occlusion::update`],
//! parallel over the rays finished in a batch).
//! Between batches ([`Occlusion::sync`], under the fetcher's lock) bricks whose reach reached
//! zero are marked unreachable in the fetcher's state — a reader skips an unreachable brick of
//! the order at the moment it would read it — and released at once if resident. Once the
//! readers have passed the end of the order there is nothing left to skip, and the counting
//! stops (at local disk speed that is early, and the re-walks cost nothing).
//!
//! **Safety net.** Correctness never depends on the reach being exact: a brick a ray waits on
//! is never skipped, and one skipped earlier is read on demand (counted as a miss in the stats;
//! the tests require none). Off with `RenderOptions::skip_occluded = false` (`--no-occlusion`),
//! and for maximum-intensity projection, where rays never terminate.

use std::sync::atomic::Ordering;
use std::time::{Duration, Instant};

use brickcast_render::{owner_index, Ray, RayState, TransparentRuns, TERMINATION_ALPHA};
use brickcast_store::{BrickGrid, Storage};
use rayon::prelude::*;

use crate::fetcher::{FetchHandle, FetchState, Status};
use crate::overlapped::Plan;
use crate::residency::Residency;

/// Calls `f` with each brick whose core holds the base voxel of some sample `k` of `ray` with
/// `from ≤ k < ray.k_end`, in sample order, each once (a ray never returns to a brick).
#[cfg(test)]
pub fn walk(ray: &Ray, grid: &BrickGrid, from: u32, mut f: impl FnMut(u64)) {
    let inv = inverse_steps(ray);
    let mut k = from;
    while k < ray.k_end {
        let (b, next) = leave_brick(ray, grid, &inv, k);
        f(b);
        k = next;
    }
}

/// Per axis: 1/d in f64 (0 for d = 0, which never crosses a face).
fn inverse_steps(ray: &Ray) -> [f64; 3] {
    std::array::from_fn(|a| {
        let d = ray.d[a] as f64;
        if d == 0.0 {
            0.0
        } else {
            1.0 / d
        }
    })
}

/// The brick holding the base voxel of sample `k` (< `ray.k_end`), and the first sample after
/// `k` whose base voxel lies outside it (or `ray.k_end`).
#[inline]
fn leave_brick(ray: &Ray, grid: &BrickGrid, inv: &[f64; 3], k: u32) -> (u64, u32) {
    let kb = grid.brick as i32;
    let end = ray.k_end;
    let p = ray.fixed(k);
    let c = [(p[0] >> 8) / kb, (p[1] >> 8) / kb, (p[2] >> 8) / kb];
    let b = grid.index([c[0] as u64, c[1] as u64, c[2] as u64]);
    // The brick's core in fixed point: base voxel in [lo, hi) ⇔ P in [256·lo, 256·hi).
    let lo = c.map(|v| (v * kb) << 8);
    let hi = c.map(|v| ((v + 1) * kb) << 8);
    // Estimate the first sample outside: per axis, where the fixed-point base voxel crosses
    // the face in the direction of travel (`P ≥ 256·hi` ⇔ `p ≥ hi − 1/512`;
    // `P < 256·lo` ⇔ `p < lo − 1/512`), in f64.
    // (Truncation instead of `ceil`, which is a libm call without SSE4.1: the search below
    // corrects any estimate, and one sample off costs one evaluation.)
    let mut guess = end as i64;
    for a in 0..3 {
        if inv[a] == 0.0 {
            continue;
        }
        let face = if inv[a] > 0.0 { hi[a] } else { lo[a] } as f64 / 256.0 - 1.0 / 512.0;
        // Saturating conversion: an infinite or huge estimate becomes `end` below.
        guess = guess.min(((face - ray.o[a] as f64) * inv[a]) as i64 + 1);
    }
    let out = |j: u32| {
        if j >= end {
            return true;
        }
        let q = ray.fixed(j);
        (q[0] < lo[0] || q[0] >= hi[0])
            | (q[1] < lo[1] || q[1] >= hi[1])
            | (q[2] < lo[2] || q[2] >= hi[2])
    };
    let g = guess.clamp(k as i64 + 1, end as i64) as u32;
    (b, first_true(k, end, g, out))
}

/// Calls `f` with each brick that is not transparent in `runs` and whose core holds the base
/// voxel of some sample `k` of `ray` with `from ≤ k < ray.k_end`, in sample order, each once:
/// `walk` without the transparent bricks, whose runs it crosses a cube at a time
/// ([`TransparentRuns::transparent_box`], exact [`Ray::leave_box`]) — on sparse volumes most
/// of a ray's path.
pub fn walk_opaque(
    ray: &Ray,
    grid: &BrickGrid,
    runs: &TransparentRuns,
    from: u32,
    mut f: impl FnMut(u64),
) {
    let inv = inverse_steps(ray);
    let mut k = from;
    while k < ray.k_end {
        let p = ray.fixed(k);
        let b = owner_index(grid, [p[0] >> 8, p[1] >> 8, p[2] >> 8]);
        match runs.transparent_box(b, &ray.d) {
            Some((lo, hi)) => k = ray.leave_box(k, lo, hi),
            None => {
                f(b);
                k = leave_brick(ray, grid, &inv, k).1;
            }
        }
    }
}

/// The smallest `j` in `(lo, hi]` with `pred(j)`, for a predicate that is false at `lo`, true at
/// `hi` and monotone in between, searched from `guess` (in `(lo, hi]`) by galloping away from
/// it and then bisecting.
fn first_true(lo: u32, hi: u32, guess: u32, pred: impl Fn(u32) -> bool) -> u32 {
    // Invariant: pred(f) is false (or f == lo), pred(t) is true (or t == hi).
    let (mut f, mut t);
    if pred(guess) {
        t = guess;
        f = lo;
        let mut step = 1;
        while t - lo > step {
            let c = t - step;
            if pred(c) {
                t = c;
                step *= 2;
            } else {
                f = c;
                break;
            }
        }
    } else {
        f = guess;
        t = hi;
        let mut step = 1;
        while hi - f > step {
            let c = f + step;
            if pred(c) {
                t = c;
                break;
            }
            f = c;
            step *= 2;
        }
    }
    while t - f > 1 {
        let m = f + (t - f) / 2;
        if pred(m) {
            t = m;
        } else {
            f = m;
        }
    }
    t
}

/// The scheduler's reach bookkeeping (see the module comment). Disabled, it does nothing and
/// costs nothing.
pub(crate) struct Occlusion {
    enabled: bool,
    /// Whether the reach has been computed.
    started: bool,
    /// Per brick: rays whose path enters it and that have not terminated early.
    reach: Vec<u32>,
    /// Rays that terminated early and are not yet subtracted.
    pending: Vec<Ray>,
    /// Bricks whose reach reached zero, not yet marked in the fetcher (or still in flight).
    zeroed: Vec<u64>,
    /// Time spent computing and updating reach counts.
    pub time: Duration,
}

impl Occlusion {
    /// Bookkeeping for `plan`; the reach is computed at the first [`Occlusion::update`].
    pub fn new<S: Storage>(plan: &Plan<'_, S>) -> Occlusion {
        Occlusion {
            enabled: plan.occlusion,
            started: false,
            reach: Vec::new(),
            pending: Vec::new(),
            zeroed: Vec::new(),
            time: Duration::ZERO,
        }
    }

    /// The reach of every ray of the image (all ray groups), walked in parallel.
    fn compute<S: Storage>(&mut self, plan: &Plan<'_, S>) {
        let grid = plan.store.grid();
        let n = grid.brick_count() as usize;
        let pixels = plan.view.width * plan.view.height;
        // A few chunks per thread, each counting into its own array (no shared counters).
        let chunk = pixels
            .div_ceil(4 * rayon::current_num_threads() as u32)
            .max(1024);
        let cancel = plan.ctx.cancel;
        let chunks: Vec<u32> = (0..pixels).step_by(chunk as usize).collect();
        let reach = chunks
            .par_iter()
            .map(|&p0| {
                let mut local = vec![0u32; n];
                for p in p0..(p0 + chunk).min(pixels) {
                    // A cancelled frame stops within a few hundred rays.
                    if p % 256 == 0 && cancel.load(Ordering::Relaxed) {
                        break;
                    }
                    if !plan.covers(p) {
                        // Its ray meets transparent bricks only: it counts nowhere.
                        continue;
                    }
                    let r = plan.ray(p);
                    walk_opaque(&r, grid, &plan.runs, r.k_begin, |b| local[b as usize] += 1);
                }
                local
            })
            .reduce_with(|mut a, b| {
                for (x, y) in a.iter_mut().zip(b) {
                    *x += y;
                }
                a
            })
            .unwrap_or_else(|| vec![0; n]);
        if cancel.load(Ordering::Relaxed) {
            // The counts are incomplete: skip nothing (the frame is stopping anyway).
            self.enabled = false;
            self.pending = Vec::new();
            return;
        }
        // Bricks on no ray's path are unreachable from the start.
        let transparent = &plan.transparent;
        self.zeroed = (0..n as u64)
            .filter(|&b| reach[b as usize] == 0 && !transparent[b as usize])
            .collect();
        self.reach = reach;
        self.started = true;
    }

    /// Notes a finished ray: if it terminated early, its path is subtracted at the next
    /// [`Occlusion::update`].
    #[inline]
    /// Turns counting off at once if the readers are already past the end of the order
    /// (then nothing is left to skip; saves recording the rays a batch finishes).
    pub fn check_order(&mut self, h: &FetchHandle<'_>) {
        if self.enabled && !self.started && h.lock().order_done() {
            self.enabled = false;
            self.pending = Vec::new();
        }
    }

    pub fn finished(&mut self, ray: &Ray, st: &RayState) {
        if self.enabled && st.a > TERMINATION_ALPHA {
            self.pending.push(*ray);
        }
    }

    /// After a batch, without the fetcher's lock: the first call computes the reach — unless
    /// the readers are already past the end of the order (fast storage), in which case there
    /// is nothing left to skip and occlusion turns itself off for this render; every call
    /// subtracts the paths of the rays that terminated since the last (walked in parallel).
    pub fn update<S: Storage>(&mut self, plan: &Plan<'_, S>, h: &FetchHandle<'_>) {
        if !self.enabled {
            return;
        }
        let t = Instant::now();
        if !self.started {
            if h.lock().order_done() {
                self.enabled = false;
                self.pending = Vec::new();
                return;
            }
            if self.pending.is_empty() {
                // No ray has terminated early yet, so no brick on a ray's path can have lost
                // its last reader: the walk waits for the first that does (on volumes where
                // none does, it never costs anything).
                return;
            }
            self.compute(plan);
        }
        if !self.pending.is_empty() {
            self.retire(plan);
        }
        self.time += t.elapsed();
    }

    fn retire<S: Storage>(&mut self, plan: &Plan<'_, S>) {
        let grid = plan.store.grid();
        let cancel = plan.ctx.cancel;
        let bricks: Vec<u32> = self
            .pending
            .par_iter()
            .with_min_len(64)
            .fold(Vec::new, |mut v, r| {
                if cancel.load(Ordering::Relaxed) {
                    return v;
                }
                walk_opaque(r, grid, &plan.runs, r.k_begin, |b| v.push(b as u32));
                v
            })
            .reduce(Vec::new, |mut a, mut b| {
                a.append(&mut b);
                a
            });
        self.pending.clear();
        if cancel.load(Ordering::Relaxed) {
            // Some paths were not subtracted: keep every count as it was (too high is safe).
            return;
        }
        for b in bricks {
            let r = &mut self.reach[b as usize];
            debug_assert!(*r > 0, "reach of brick {b} below zero");
            *r = r.saturating_sub(1);
            if *r == 0 {
                self.zeroed.push(b as u64);
            }
        }
    }

    /// Between batches, under the fetcher's lock: marks bricks whose reach is zero unreachable
    /// (readers then skip them in the order) and releases those that are resident. Bricks in
    /// flight are kept for a later call, to be released once they have arrived.
    pub fn sync(&mut self, h: &FetchHandle<'_>, st: &mut FetchState, res: &mut Residency) {
        if self.enabled && st.order_done() {
            // The readers are past the end of the order: no read is left to skip, so stop
            // counting (bricks already at zero are still released below).
            self.enabled = false;
            self.pending = Vec::new();
        }
        if self.zeroed.is_empty() {
            return;
        }
        let mut keep = Vec::new();
        for b in self.zeroed.drain(..) {
            h.unreachable(st, b);
            if res.is_resident(b) {
                res.release_one(h, st, b);
            } else if st.status[b as usize] == Status::InFlight {
                keep.push(b);
            }
        }
        self.zeroed = keep;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use brickcast_render::owner_index;

    /// The bricks of samples `from..k_end`, one sample at a time.
    fn stepped(ray: &Ray, grid: &BrickGrid, from: u32) -> Vec<u64> {
        let mut out: Vec<u64> = Vec::new();
        for k in from..ray.k_end {
            let p = ray.fixed(k);
            let b = owner_index(grid, [p[0] >> 8, p[1] >> 8, p[2] >> 8]);
            if out.last() != Some(&b) {
                out.push(b);
            }
        }
        out
    }

    #[test]
    fn walk_visits_exactly_the_bricks_of_the_samples() {
        let mut rng = brickcast_testkit::Rng::new(0x0cc1);
        let mut next = move || rng.unit();
        let mut bricks_seen = 0;
        for case in 0..4000 {
            let dims = [
                1 + (next() * 90.0) as u64,
                1 + (next() * 90.0) as u64,
                1 + (next() * 90.0) as u64,
            ];
            let grid = BrickGrid::new(dims, 4 + (next() * 30.0) as u32, 1).unwrap();
            let spacing = [0.5 + next(), 0.5 + next(), 0.5 + next()];
            let ext: [f64; 3] = std::array::from_fn(|a| dims[a] as f64 * spacing[a]);
            let o: [f64; 3] = std::array::from_fn(|a| (next() * 3.0 - 1.0) * ext[a]);
            // Aimed at a random point of the volume.
            let mut dir: [f64; 3] = std::array::from_fn(|a| next() * ext[a] - o[a]);
            // Axis-aligned and nearly axis-aligned rays, which stress the estimate.
            match case % 5 {
                0 => dir[(case / 5) % 3] = 0.0,
                1 => {
                    dir[(case / 5) % 3] = 1e-7;
                    dir[(case / 5 + 1) % 3] = 0.0;
                }
                _ => {}
            }
            let len = dir.iter().map(|x| x * x).sum::<f64>().sqrt().max(1e-12);
            let dir = dir.map(|x| x / len);
            let step = 0.2 + next() * 2.0;
            let ray = Ray::new(o, dir, step, spacing, dims, 4000);
            for from in [ray.k_begin, (ray.k_begin + ray.k_end) / 2] {
                let mut got = Vec::new();
                walk(&ray, &grid, from, |b| got.push(b));
                let want = stepped(&ray, &grid, from);
                assert_eq!(got, want, "case {case}: {ray:?} from {from}, grid {grid:?}");
                // Without the transparent bricks, crossing their runs a cube at a time.
                let transparent: Vec<bool> =
                    (0..grid.brick_count()).map(|_| next() < 0.6).collect();
                let runs = TransparentRuns::new(&grid, transparent.clone());
                let mut opaque = Vec::new();
                walk_opaque(&ray, &grid, &runs, from, |b| opaque.push(b));
                let want: Vec<u64> = want
                    .into_iter()
                    .filter(|&b| !transparent[b as usize])
                    .collect();
                assert_eq!(opaque, want, "case {case}: {ray:?} from {from}, opaque");
                bricks_seen += got.len();
            }
        }
        assert!(bricks_seen > 8000, "rays missed the volumes: {bricks_seen}");
    }

    #[test]
    fn first_true_finds_the_boundary_from_any_guess() {
        for lo in 0..20u32 {
            for hi in lo + 1..40 {
                for b in lo + 1..=hi {
                    for g in lo + 1..=hi {
                        assert_eq!(first_true(lo, hi, g, |j| j >= b), b, "{lo} {hi} {b} {g}");
                    }
                }
            }
        }
    }
}

#[cfg(test)]
mod timing {
    use super::*;

    /// `cargo test --release -p brickcast-exec --lib walk_timing -- --ignored --nocapture`
    #[test]
    #[ignore]
    fn walk_timing() {
        let dims = [256, 256, 113];
        let grid = BrickGrid::new(dims, 32, 1).unwrap();
        for view in [[0.0, 0.0, 1.0], [1.0, 1.0, 1.0]] {
            let cam = brickcast_render::Camera {
                view,
                width: 512,
                height: 512,
                ..Default::default()
            };
            let v = cam.view(dims, [1.0, 1.0, 2.0]).unwrap();
            let rays: Vec<Ray> = (0..512 * 512).map(|p| v.ray(p % 512, p / 512)).collect();
            for _ in 0..3 {
                let t = Instant::now();
                let mut visits = 0u64;
                for r in &rays {
                    walk(r, &grid, r.k_begin, |_| visits += 1);
                }
                let e = t.elapsed();
                eprintln!(
                    "{view:?}: {visits} brick visits in {e:?}: {:.1} ns/visit, {:.0} ns/ray",
                    e.as_nanos() as f64 / visits as f64,
                    e.as_nanos() as f64 / rays.len() as f64
                );
            }
        }
    }
}
