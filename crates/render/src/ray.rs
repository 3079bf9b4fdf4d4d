//! Rays in voxel space, and the one function that places their samples.
//!
//! Sample k of a ray sits at voxel-space position `p = o + k·d`, evaluated in f32 exactly as
//! written (no fused multiply-add, no accumulation), then rounded to 24.8 fixed point:
//! `P = trunc(p·256 + 0.5)`. The base voxel is `P >> 8` and the interpolation weight
//! `P & 255`. Every execution mode calls [`Ray::fixed`], so sample positions depend on the ray
//! alone, never on bricks, threads or arrival order.

/// Fractional bits of a fixed-point sample position.
pub const POS_BITS: u32 = 8;
/// One voxel in fixed point.
pub const POS_ONE: i32 = 1 << POS_BITS;

/// A ray in voxel space: origin `o` (voxels), per-sample step `d` (voxels), and the contiguous
/// range `k_begin..k_end` of sample indices inside the volume box.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Ray {
    pub o: [f32; 3],
    pub d: [f32; 3],
    pub k_begin: u32,
    pub k_end: u32,
}

impl Ray {
    /// A ray without samples (`k_begin == k_end == 0`): it finishes at once as
    /// [`RayState::UNTOUCHED`].
    pub const EMPTY: Ray = Ray {
        o: [0.0; 3],
        d: [0.0; 3],
        k_begin: 0,
        k_end: 0,
    };

    /// Builds the ray from world origin `o`, unit direction `dir`, sample distance `delta`
    /// (world units); samples k = 0..=k_max, of which those inside the volume box
    /// `0 ≤ p ≤ n − 1` count.
    pub fn new(
        o: [f64; 3],
        dir: [f64; 3],
        delta: f64,
        spacing: [f64; 3],
        dims: [u64; 3],
        k_max: u32,
    ) -> Ray {
        let hi: [f32; 3] = std::array::from_fn(|a| (dims[a] - 1) as f32);
        Ray::new_in(o, dir, delta, spacing, [0.0; 3], hi, k_max)
    }

    /// [`Ray::new`] whose samples count inside the voxel-space box `lo ≤ p ≤ hi` (closed, per
    /// axis, compared in f32 as [`Ray::inside_box`] does): the volume box, or a crop of it.
    pub fn new_in(
        o: [f64; 3],
        dir: [f64; 3],
        delta: f64,
        spacing: [f64; 3],
        lo: [f32; 3],
        hi: [f32; 3],
        k_max: u32,
    ) -> Ray {
        let ov: [f64; 3] = std::array::from_fn(|a| o[a] / spacing[a]);
        let d = voxel_step(dir, delta, spacing);
        let ray = Ray {
            o: ov.map(|v| v as f32),
            d,
            k_begin: 0,
            k_end: 0,
        };
        ray.in_box(lo, hi, k_max, reciprocals(d))
    }

    /// This ray (`k_begin`, `k_end` ignored) with its run of samples `k ≤ k_max` inside the
    /// box `lo ≤ p ≤ hi`, as [`Ray::new_in`] finds it; `inv_d` holds `1 / d` per axis (f64,
    /// [`reciprocals`]): the slab estimate multiplies by it instead of dividing by `d` (an
    /// estimate only — the exact f32 predicate decides the run, so the run is the same
    /// whatever the estimate's last bits).
    #[inline]
    pub(crate) fn in_box(mut self, lo: [f32; 3], hi: [f32; 3], k_max: u32, inv_d: [f64; 3]) -> Ray {
        (self.k_begin, self.k_end) = (0, 0);
        let mut ray = self;
        // An empty box (or a NaN bound) has no samples.
        if (0..3).any(|a| lo[a].partial_cmp(&hi[a]).is_none_or(|o| o.is_gt())) {
            return ray;
        }
        let inside = |r: &Ray, k: u32| r.inside_box(k, lo, hi);
        // Slab intersection in f64 gives an estimate; the exact f32 predicate decides.
        let mut t0 = 0.0f64;
        let mut t1 = k_max as f64;
        #[allow(clippy::needless_range_loop)]
        for a in 0..3 {
            let (o32, d32) = (ray.o[a] as f64, ray.d[a] as f64);
            let (l, h) = (lo[a] as f64, hi[a] as f64);
            if d32 == 0.0 {
                if !(o32 >= l && o32 <= h) {
                    return ray;
                }
            } else {
                let ta = (l - o32) * inv_d[a];
                let tb = (h - o32) * inv_d[a];
                t0 = t0.max(ta.min(tb));
                t1 = t1.min(ta.max(tb));
            }
        }
        if t0 > t1 + 2.0 {
            return ray;
        }
        // The samples inside the box are one contiguous run (each coordinate is monotone in
        // k), and the f64 estimate is within a sample of its ends: start there and correct
        // with the exact f32 predicate.
        let lo_est = (floor(t0) as i64 - 2).max(0) as u32;
        let hi_est = ((ceil(t1) as i64 + 2).min(k_max as i64)).max(0) as u32;
        let guess = (ceil(t0).max(lo_est as f64) as u32).min(hi_est);
        let mut first = guess;
        if inside(&ray, first) {
            while first > 0 && inside(&ray, first - 1) {
                first -= 1;
            }
        } else {
            // Not inside at the guess: the run starts later, or (rounding) ended just before.
            while first <= hi_est && !inside(&ray, first) {
                first += 1;
            }
            if first > hi_est {
                let Some(k) = (lo_est..guess).rev().find(|&k| inside(&ray, k)) else {
                    return ray;
                };
                first = k;
                while first > 0 && inside(&ray, first - 1) {
                    first -= 1;
                }
            }
        }
        let mut last = (floor(t1).max(first as f64) as u32).min(k_max);
        if inside(&ray, last) {
            while last < k_max && inside(&ray, last + 1) {
                last += 1;
            }
        } else {
            while last > first && !inside(&ray, last) {
                last -= 1;
            }
        }
        ray.k_begin = first;
        ray.k_end = last + 1;
        ray
    }

    /// Voxel-space position of sample k (f32, exactly `o + k·d` per component).
    #[inline(always)]
    pub fn position(&self, k: u32) -> [f32; 3] {
        let kf = k as f32;
        [
            self.o[0] + kf * self.d[0],
            self.o[1] + kf * self.d[1],
            self.o[2] + kf * self.d[2],
        ]
    }

    /// Whether sample k lies in the box `0 ≤ p ≤ n−1` on every axis.
    #[inline]
    pub fn inside(&self, k: u32, dims: [u64; 3]) -> bool {
        let p = self.position(k);
        (0..3).all(|a| p[a] >= 0.0 && p[a] <= (dims[a] - 1) as f32)
    }

    /// Whether sample k lies in the box `lo ≤ p ≤ hi` on every axis (f32 comparisons).
    #[inline]
    pub fn inside_box(&self, k: u32, lo: [f32; 3], hi: [f32; 3]) -> bool {
        let p = self.position(k);
        (0..3).all(|a| p[a] >= lo[a] && p[a] <= hi[a])
    }

    /// 24.8 fixed-point position of sample k: `trunc(p·256 + 0.5)` per axis, evaluated in f32
    /// exactly as [`Ray::position`] and then scaled (meaningful for samples inside the box;
    /// outside it the value is unspecified but never undefined behaviour).
    #[inline(always)]
    pub fn fixed(&self, k: u32) -> [i32; 3] {
        #[cfg(target_arch = "x86_64")]
        {
            // The same IEEE operations per lane as the scalar form (SSE2 is baseline on x86_64,
            // and vector mul/add round exactly like scalar ones); the truncating conversion
            // needs no saturation checks, which in scalar Rust cost more than the arithmetic.
            use std::arch::x86_64::*;
            let mut out = [0i32; 4];
            // SAFETY: SSE2 is part of the x86_64 baseline, so these intrinsics are available on
            // every x86_64 CPU; `out` is 16 bytes and the store is unaligned.
            unsafe {
                let kf = _mm_set1_ps(k as f32);
                let o = _mm_setr_ps(self.o[0], self.o[1], self.o[2], 0.0);
                let d = _mm_setr_ps(self.d[0], self.d[1], self.d[2], 0.0);
                let p = _mm_add_ps(o, _mm_mul_ps(kf, d));
                let q = _mm_add_ps(_mm_mul_ps(p, _mm_set1_ps(POS_ONE as f32)), _mm_set1_ps(0.5));
                _mm_storeu_si128(out.as_mut_ptr().cast(), _mm_cvttps_epi32(q));
            }
            [out[0], out[1], out[2]]
        }
        #[cfg(not(target_arch = "x86_64"))]
        {
            let p = self.position(k);
            [to_fixed(p[0]), to_fixed(p[1]), to_fixed(p[2])]
        }
    }

    /// Whether sample k's base voxel (`fixed(k) >> 8`) lies in the voxel box `lo ≤ b < hi`.
    #[inline]
    pub fn base_in(&self, k: u32, lo: [i32; 3], hi: [i32; 3]) -> bool {
        let p = self.fixed(k);
        (0..3).all(|a| {
            let b = p[a] >> POS_BITS;
            b >= lo[a] && b < hi[a]
        })
    }

    /// The first sample after `k` whose base voxel leaves the box `lo ≤ b < hi` (or `k_end`),
    /// given that sample k's base voxel is inside it. Exact: every coordinate of `fixed(k)` is
    /// monotone in k (each operation of [`Ray::fixed`] is monotone), so the samples with base
    /// voxels in a box form one contiguous run; an f64 estimate of where the run ends is
    /// corrected with exact evaluations on both sides.
    pub fn leave_box(&self, k: u32, lo: [i32; 3], hi: [i32; 3]) -> u32 {
        let mut est = self.k_end as f64;
        for a in 0..3 {
            let d = self.d[a] as f64;
            // Base voxel b ≥ hi ⇔ p·256 + 0.5 ≥ 256·hi; b < lo ⇔ p·256 + 0.5 < 256·lo.
            let bound = if d > 0.0 {
                hi[a] as f64 - 0.5 / POS_ONE as f64
            } else if d < 0.0 {
                lo[a] as f64 - 0.5 / POS_ONE as f64
            } else {
                continue;
            };
            est = est.min((bound - self.o[a] as f64) / d);
        }
        let first = k + 1;
        let mut j = if est.is_finite() {
            (ceil(est).max(first as f64).min(self.k_end as f64)) as u32
        } else {
            first
        };
        while j > first && !self.base_in(j - 1, lo, hi) {
            j -= 1;
        }
        while j < self.k_end && self.base_in(j, lo, hi) {
            j += 1;
        }
        j
    }

    /// Number of samples inside the box.
    pub fn sample_count(&self) -> u32 {
        self.k_end - self.k_begin
    }
}

/// The per-sample step of a ray along unit `dir` with samples `delta` apart, in voxels of
/// `spacing` (f32, rounded from f64 exactly as every ray's): `delta·dir / spacing` per axis.
#[inline]
pub(crate) fn voxel_step(dir: [f64; 3], delta: f64, spacing: [f64; 3]) -> [f32; 3] {
    std::array::from_fn(|a| (delta * dir[a] / spacing[a]) as f32)
}

/// `1 / d` per axis in f64 (0 where `d` is 0: that axis has no slab), for [`Ray::in_box`].
#[inline]
pub(crate) fn reciprocals(d: [f32; 3]) -> [f64; 3] {
    d.map(|v| if v == 0.0 { 0.0 } else { 1.0 / v as f64 })
}

#[cfg(not(target_arch = "x86_64"))]
#[inline(always)]
fn to_fixed(p: f32) -> i32 {
    (p * POS_ONE as f32 + 0.5) as i32
}

/// `x.floor()` for the estimates above without a libm call (baseline x86-64 has no rounding
/// instruction); values beyond ±2^62 saturate, which the callers clamp anyway.
#[inline]
fn floor(x: f64) -> f64 {
    let i = x as i64 as f64;
    if i > x {
        i - 1.0
    } else {
        i
    }
}

#[inline]
fn ceil(x: f64) -> f64 {
    -floor(-x)
}

/// Why a kernel's march through a brick returned ([`crate::march`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Exit {
    /// The ray has no samples left (it left the volume or became opaque).
    Finished,
    /// The next sample's base voxel lies outside this brick: the voxel it needs.
    Leave([i32; 3]),
}

/// Opacity above which a ray stops: 1 − 1/512.
pub const TERMINATION_ALPHA: f32 = 1.0 - 1.0 / 512.0;

/// Where a ray has got to: the next sample index and what it has accumulated.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RayState {
    /// Next sample to take; `k == ray.k_end` when finished.
    pub k: u32,
    /// Accumulated (premultiplied) colour; grey uses `c[0]`. Average: `c[0]` is the sum of s.
    pub c: [f32; 3],
    /// Accumulated opacity. Average: the number of samples summed (in f32, adding 1).
    pub a: f32,
    /// Largest classified value seen (MIP).
    pub max: f32,
    /// Smallest classified value seen (minimum intensity projection): 1 for a ray with
    /// samples before its first, 0 for a ray without any (what its pixel shows).
    pub min: f32,
    /// Samples taken.
    pub samples: u32,
}

impl RayState {
    /// The state of a ray that takes no sample: nothing accumulated, no sample counted (what
    /// the rays of a tile no opaque brick projects onto finish with).
    pub const UNTOUCHED: RayState = RayState {
        k: 0,
        c: [0.0; 3],
        a: 0.0,
        max: 0.0,
        min: 0.0,
        samples: 0,
    };

    pub fn new(ray: &Ray) -> RayState {
        RayState {
            k: ray.k_begin,
            c: [0.0; 3],
            a: 0.0,
            max: 0.0,
            min: if ray.k_begin < ray.k_end { 1.0 } else { 0.0 },
            samples: 0,
        }
    }

    pub fn finished(&self, ray: &Ray) -> bool {
        self.k >= ray.k_end
    }
}

/// A ray being advanced by [`crate::advance_all`] (or a packet kernel): the ray, its state,
/// and the brick it waits on.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Tracked {
    pub ray: Ray,
    pub st: RayState,
    /// After [`crate::advance_all`]: the non-resident brick the ray needs next, or `None` when it has
    /// finished.
    pub next: Option<u64>,
}

impl Tracked {
    /// A ray about to take its first sample.
    pub fn new(ray: Ray) -> Tracked {
        Tracked::resume(ray, RayState::new(&ray))
    }

    /// A ray that continues from `st`.
    pub fn resume(ray: Ray, st: RayState) -> Tracked {
        Tracked {
            ray,
            st,
            next: None,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `Ray::new`'s sample range is exactly the run of samples inside the box, found here by
    /// testing every k (with its f32 predicate); and `leave_box` matches stepping sample by
    /// sample. Random origins and directions, including axis-parallel and grazing rays.
    /// The per-ray state the data- and program-driven modes keep stays within
    /// `brickcast_exec::RAY_STATE_BYTES` (96 bytes with the queue entries): a `Tracked` of 80
    /// bytes, so a slot with a pixel index and a flag is 88.
    #[test]
    fn ray_state_fits_its_budget() {
        assert!(std::mem::size_of::<RayState>() <= 32);
        assert!(std::mem::size_of::<Tracked>() <= 80);
    }

    #[test]
    fn ray_range_and_box_exit_match_brute_force() {
        let mut rng = brickcast_testkit::Rng::new(0x1234_5678_9abc_def0);
        let mut rnd = move || rng.unit();
        for case in 0..20000 {
            let dims = [
                1 + (rnd() * 40.0) as u64,
                1 + (rnd() * 40.0) as u64,
                1 + (rnd() * 40.0) as u64,
            ];
            let spacing = [0.5 + rnd(), 0.5 + rnd(), 0.5 + rnd()];
            let mut dir = [rnd() - 0.5, rnd() - 0.5, rnd() - 0.5];
            if case % 7 == 0 {
                dir[case % 3] = 0.0;
            }
            if case % 11 == 0 {
                dir = [0.0, 0.0, 0.0];
                dir[case % 3] = if rnd() < 0.5 { -1.0 } else { 1.0 };
            }
            let n = (dir[0] * dir[0] + dir[1] * dir[1] + dir[2] * dir[2]).sqrt();
            if n == 0.0 {
                continue;
            }
            let dir = dir.map(|v| v / n);
            let o: [f64; 3] =
                std::array::from_fn(|a| (rnd() * 1.6 - 0.3) * dims[a] as f64 * spacing[a]);
            // Start the ray well outside, like a camera does.
            let o: [f64; 3] = std::array::from_fn(|a| o[a] - dir[a] * 60.0);
            let delta = [1.0, 0.5, 0.37 + rnd()][case % 3];
            let k_max = 400;
            let ray = Ray::new(o, dir, delta, spacing, dims, k_max);
            let inside: Vec<u32> = (0..=k_max).filter(|&k| ray.inside(k, dims)).collect();
            let (b, e) = match (inside.first(), inside.last()) {
                (Some(&f), Some(&l)) => (f, l + 1),
                _ => (0, 0),
            };
            assert_eq!(
                (ray.k_begin, ray.k_end),
                (b, e),
                "case {case}: {ray:?} dims {dims:?}"
            );
            assert_eq!(
                inside.len() as u32,
                e - b,
                "case {case}: run not contiguous"
            );
            if e > b {
                let p = ray.fixed(b);
                let base = [p[0] >> 8, p[1] >> 8, p[2] >> 8];
                let lo = base.map(|v| v - (case % 3) as i32);
                let hi = base.map(|v| v + 1 + (case % 5) as i32);
                let mut k = b;
                while k < e && ray.base_in(k, lo, hi) {
                    k += 1;
                }
                let mut ray2 = ray;
                ray2.k_end = e;
                assert_eq!(ray2.leave_box(b, lo, hi), k, "case {case}: leave_box");
            }
        }
    }
}
