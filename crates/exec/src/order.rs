//! Prefetch orders: the sequence in which the prefetcher reads bricks (paper §3.2 and §4).
//!
//! * [`PrefetchOrder::FrontToBack`] — a *visibility order* of the brick grid for the view
//!   ([`front_to_back`]): every ray of the image meets its bricks in increasing position of the
//!   order. That is what makes a FIFO replacement policy exact (paper §4: "the closer a
//!   macro-voxel is, the earlier it should be brought into memory").
//! * [`PrefetchOrder::Rays`] — the paper's prefetch traversal (§3.2): sparse rays, at most half
//!   a brick apart on the image plane, are marched in lockstep at unit steps and every brick is
//!   recorded when a sparse ray first enters it ([`first_touch`] over [`sparse_rays`]); bricks
//!   no sparse ray reaches follow in front-to-back order. (Computed ray by ray from brick
//!   boundary to brick boundary, with exactly the lockstep loop's result; see [`first_touch`].)
//!
//! Costs (2048³ voxels, K = 32, 262144 bricks, 512² image, test profile, one thread): about
//! 5–25 ms for front-to-back, 35–75 ms for rays (`tests/order.rs`, `timing_2048_cubed`).
//!
//! Both return every brick index of the grid exactly once.
//!
//! # Why the front-to-back order is a visibility order
//!
//! Sample `k` of a ray has the fixed-point position `P_a(k) = trunc(fl(fl(256·p_a(k)) + 0.5))`
//! with `p_a(k) = fl(o_a + fl(k·d_a))` (`docs/rendering.md`, [`Ray::fixed`]). Every operation
//! is a correctly rounded, hence monotone, function of its varying argument, so `P_a(k)` is
//! non-decreasing in `k` when `d_a ≥ 0` and non-increasing when `d_a ≤ 0`; so is the brick
//! coordinate `c_a(k) = floor(P_a(k) / 256K)` of the brick owning the sample's base voxel. A
//! ray therefore visits a sequence of distinct bricks `B_1, B_2, …` in which each coordinate
//! moves monotonically, and from `B_i` to `B_{i+1}` at least one coordinate changes. (This also
//! shows that a ray never returns to a brick it has left.) Any total order that places `B_{i+1}`
//! after `B_i` for all such moves of all rays is a visibility order.
//!
//! * **Orthographic** (`view.eye == None`): all rays share one voxel-space direction `d`, so all
//!   moves go in the same sign pattern `σ_a = sign(d_a)`. The key is the distance of the brick
//!   centre along the world view direction (the distance to the image plane), which no move
//!   decreases; ties are broken by `Σ σ_a·c_a`, which every move increases strictly, and then
//!   by index.
//! * **Perspective** (`view.eye == Some(e)`): all rays start at the same voxel-space origin
//!   `o = f32(e/s)` (sample 0 is at `o` exactly). For a ray with `d_a > 0`, `p_a(k) ≥ o_a`, so
//!   `P_a(k) ≥ Q_a := trunc(fl(fl(256·o_a) + 0.5))` and `c_a(k) ≥ E_a := floor(Q_a / 256K)`;
//!   symmetrically `c_a(k) ≤ E_a` for `d_a < 0`, and `c_a(k) = E_a` for `d_a = 0`. `E` is the
//!   *eye brick* (possibly outside the grid), computed with the kernel's own rounding so that it
//!   is consistent with the samples even when the eye sits within 1/512 voxel of a brick
//!   boundary (where `floor(e_a / (K·s_a))` could be off by one). So along every ray and on
//!   every axis the per-axis slab distance `δ_a = |c_a − E_a|` is non-decreasing, strictly on
//!   the axes that change, and each axis stays on one side of `E_a`. The key is the Euclidean
//!   world distance from the eye to the brick's nearest point, computed per axis from `δ_a`
//!   (a non-decreasing function of `δ_a` on either side of `E_a`), tie-broken by `Σ δ_a` (strictly
//!   increasing per move) and then by index. Rays that start inside the eye's slab on some axis
//!   are covered: they have `δ_a = 0` there until they leave it, and never come back.
//!
//! The floating-point keys are evaluated so that they stay monotone too (sums and products of
//! correctly rounded operations on monotone per-axis terms), so ties from rounding are only ever
//! ties, which the integer tie-breaks resolve.

use std::str::FromStr;

use brickcast_render::{Ray, View, POS_ONE};
use brickcast_store::BrickGrid;

/// The order in which the prefetcher reads bricks.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum PrefetchOrder {
    /// The paper's prefetch traversal: sparse rays in lockstep, first touch (§3.2), then the
    /// bricks they missed in front-to-back order.
    Rays,
    /// A visibility order: every ray meets its bricks in order (§4), so FIFO eviction is exact.
    FrontToBack,
}

impl PrefetchOrder {
    /// Every order, for help texts and sweeps.
    pub const ALL: [PrefetchOrder; 2] = [PrefetchOrder::Rays, PrefetchOrder::FrontToBack];

    /// The name used on the command line and in reports.
    pub fn name(self) -> &'static str {
        match self {
            PrefetchOrder::Rays => "rays",
            PrefetchOrder::FrontToBack => "front-to-back",
        }
    }
}

impl std::fmt::Display for PrefetchOrder {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for PrefetchOrder {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "rays" => Ok(PrefetchOrder::Rays),
            "front-to-back" => Ok(PrefetchOrder::FrontToBack),
            o => Err(format!(
                "unknown prefetch order `{o}` (expected rays or front-to-back)"
            )),
        }
    }
}

/// Every brick index of the grid exactly once, in the order the prefetcher should read them.
///
/// * [`PrefetchOrder::FrontToBack`]: [`front_to_back`] — for every ray of `view`, the bricks
///   its samples visit appear in strictly increasing position.
/// * [`PrefetchOrder::Rays`]: [`first_touch`] of the [`sparse_rays`], followed by every other
///   brick in front-to-back order.
///
/// `view` must have been made for `grid.dims`.
pub fn prefetch_order(order: PrefetchOrder, grid: &BrickGrid, view: &View) -> Vec<u64> {
    match order {
        PrefetchOrder::FrontToBack => front_to_back(grid, view),
        PrefetchOrder::Rays => rays_order(grid, view),
    }
}

/// The visibility order of the brick grid for `view` (see the module documentation for the
/// proof).
///
/// Guarantee: for every ray `view.ray(px, py)` of the image, the bricks
/// `owner_index(grid, ray.fixed(k) >> 8)` for `k` in `k_begin..k_end`, with consecutive
/// repeats collapsed, appear at strictly increasing positions of the returned order. (The
/// guarantee holds for any pixel position on the image plane and any eye position, not only
/// the image's pixels.) Among the many such orders, this one follows the distance to the image
/// plane (orthographic) or to the eye (perspective). O(n log n) in the number of bricks.
pub fn front_to_back(grid: &BrickGrid, view: &View) -> Vec<u64> {
    sort_front_to_back(grid, view, (0..grid.brick_count()).collect())
}

/// Sorts brick indices front to back (the order of [`front_to_back`] restricted to `bricks`).
fn sort_front_to_back(grid: &BrickGrid, view: &View, bricks: Vec<u64>) -> Vec<u64> {
    let key = VisibilityKey::new(grid, view);
    let mut keyed: Vec<(u64, i64, u64)> = bricks
        .into_iter()
        .map(|i| {
            let c = grid.coord(i);
            let (p, s) = key.of(c);
            (p, s, i)
        })
        .collect();
    keyed.sort_unstable();
    keyed.into_iter().map(|(_, _, i)| i).collect()
}

/// A separable sort key: primary `t_x[bx] + t_y[by] + t_z[bz]` (f64, as orderable bits),
/// secondary `s_x[bx] + s_y[by] + s_z[bz]` (integer).
struct VisibilityKey {
    primary: [Vec<f64>; 3],
    secondary: [Vec<i64>; 3],
}

impl VisibilityKey {
    fn new(grid: &BrickGrid, view: &View) -> VisibilityKey {
        let k = grid.brick as f64;
        let world = |a: usize| k * view.spacing[a];
        let counts = grid.counts;
        let mut primary: [Vec<f64>; 3] = Default::default();
        let mut secondary: [Vec<i64>; 3] = Default::default();
        // The real rays' voxel-space origin and direction (pixel 0,0 stands for all: in
        // orthographic views every ray has this direction, in perspective views this origin).
        let probe = view.ray(0, 0);
        match view.eye {
            None => {
                for a in 0..3 {
                    let sigma = sign(probe.d[a]);
                    // Zero where the rays never move on this axis (then the axis is free).
                    let da = if sigma == 0 { 0.0 } else { view.d[a] };
                    let wa = world(a);
                    primary[a] = (0..counts[a])
                        .map(|b| ((b as f64 + 0.5) * wa) * da)
                        .collect();
                    secondary[a] = (0..counts[a]).map(|b| sigma * b as i64).collect();
                }
            }
            Some(_) => {
                let kk = 256 * grid.brick as i64;
                for a in 0..3 {
                    let o = probe.o[a];
                    let q = ((o * 256.0) + 0.5) as i64;
                    let e = q.div_euclid(kk);
                    // Where the eye sits in its slab (only shapes the key, never its order).
                    let u = (o as f64 / k - e as f64).clamp(0.0, 1.0);
                    let wa = world(a);
                    primary[a] = (0..counts[a] as i64)
                        .map(|b| {
                            let g = if b > e {
                                ((b - e) as f64 - u) * wa
                            } else if b < e {
                                ((e - b - 1) as f64 + u) * wa
                            } else {
                                0.0
                            };
                            g * g
                        })
                        .collect();
                    secondary[a] = (0..counts[a] as i64).map(|b| (b - e).abs()).collect();
                }
            }
        }
        VisibilityKey { primary, secondary }
    }

    #[inline]
    fn of(&self, c: [u64; 3]) -> (u64, i64) {
        let [x, y, z] = c.map(|v| v as usize);
        let p = (self.primary[0][x] + self.primary[1][y]) + self.primary[2][z];
        let s = self.secondary[0][x] + self.secondary[1][y] + self.secondary[2][z];
        (orderable(p + 0.0), s)
    }
}

fn sign(v: f32) -> i64 {
    if v > 0.0 {
        1
    } else if v < 0.0 {
        -1
    } else {
        0
    }
}

/// Maps an f64 (not NaN, not −0) to a u64 with the same order.
#[inline]
fn orderable(v: f64) -> u64 {
    let b = v.to_bits();
    if b >> 63 == 1 {
        !b
    } else {
        b | (1 << 63)
    }
}

/// The sparse prefetch rays of a view (paper §3.2).
#[derive(Clone, Debug)]
pub struct SparseRays {
    /// Distance between neighbouring rays on the image plane, in image pixels (at least 1):
    /// at most half the brick size `B` in pixels (see [`sparse_rays`]).
    pub spacing: f64,
    /// Brick size B in image pixels.
    pub brick_pixels: f64,
    /// Rays per image row and column.
    pub columns: u32,
    pub rows: u32,
    /// Image-plane position of each ray, in pixel coordinates (the image spans `[0, W] × [0, H]`;
    /// pixel `(px, py)`'s ray is at `(px + 0.5, py + 0.5)`), in the order of `rays`.
    pub positions: Vec<[f64; 2]>,
    /// The rays, in voxel space, sampling at unit steps (one voxel of the smallest spacing):
    /// nearest the image centre first (the order in which a lockstep step visits them).
    pub rays: Vec<Ray>,
}

/// The sparse rays the [`PrefetchOrder::Rays`] traversal casts for `view`.
///
/// Geometry: the rays are those of `view` itself, evaluated at non-integer pixel positions:
/// the origin and direction of the ray at image-plane position `(x, y)` are `View::world_ray`'s
/// formulas with `(px + 0.5, py + 0.5)` replaced by `(x, y)` (same centre, frame, pixel size or
/// tangent step, eye), so a sparse ray at a pixel centre *is* that pixel's ray up to the sample
/// distance. (A second `Camera` with a smaller image would change the pixel size and, for
/// images that are not square, the covered region; this keeps the projection identical.) They
/// sample at unit steps: `Δ = min(spacing)`, over at least the view's ray length.
///
/// Spacing: `B = K·min(spacing) / footprint` pixels, where the footprint of a pixel is
/// `view.pixel` (orthographic) or `view.pixel · |centre − eye|` (perspective, at the volume
/// centre); the rays are `S = max(1, B/2)` pixels apart or less: `ceil(W/S) × ceil(H/S)` rays at
/// `((i + ½)·W/columns, (j + ½)·H/rows)`. Hence at most `(2W/B + 1)·(2H/B + 1)` rays (about
/// `4·W·H/B²`), and never more than the image has pixels.
pub fn sparse_rays(grid: &BrickGrid, view: &View) -> SparseRays {
    let min_s = view.spacing[0].min(view.spacing[1]).min(view.spacing[2]);
    let footprint = match view.eye {
        None => view.pixel,
        Some(e) => view.pixel * norm(sub(view.centre, e)).max(min_s),
    };
    let brick_pixels = grid.brick as f64 * min_s / footprint;
    let spacing = (brick_pixels / 2.0).max(1.0);
    let (w, h) = (view.width as f64, view.height as f64);
    let columns = ((w / spacing).ceil() as u32).clamp(1, view.width);
    let rows = ((h / spacing).ceil() as u32).clamp(1, view.height);
    let (cw, ch) = (w / columns as f64, h / rows as f64);
    let delta = min_s;
    // At least the view's ray length, in unit steps.
    let length = (view.k_max as f64 + 1.0) * view.delta;
    let k_max = ((length / delta).ceil()).min((1u64 << 24) as f64) as u32;
    let mut positions: Vec<[f64; 2]> = (0..rows)
        .flat_map(|j| (0..columns).map(move |i| [(i as f64 + 0.5) * cw, (j as f64 + 0.5) * ch]))
        .collect();
    // Nearest the image centre first; ties in row-major order.
    let mut by_centre: Vec<(u64, usize)> = positions
        .iter()
        .enumerate()
        .map(|(i, p)| {
            let d = (p[0] - w / 2.0).powi(2) + (p[1] - h / 2.0).powi(2);
            (d.to_bits(), i)
        })
        .collect();
    by_centre.sort_unstable();
    positions = by_centre.into_iter().map(|(_, i)| positions[i]).collect();
    let rays = positions
        .iter()
        .map(|&[x, y]| {
            let (o, dir) = view.world_ray_at(x, y);
            view.voxel_ray(o, dir, delta, k_max)
        })
        .collect();
    SparseRays {
        spacing,
        brick_pixels,
        columns,
        rows,
        positions,
        rays,
    }
}

/// The paper's prefetch traversal over `rays`: all rays advanced in lockstep (sample `k` of
/// every ray, then `k + 1`, …; within one step, in the order of `rays`), recording each brick
/// the first time a sample of any ray falls in it (a ray's first sample inside the volume
/// counts as entering its brick).
///
/// Guarantee: the result lists exactly the bricks that some sample `k_begin..k_end` of some ray
/// falls in (by `owner_index(grid, ray.fixed(k) >> 8)`), each once, ordered by the first step
/// `k` at which any ray reaches it, ties by the position in `rays` of the first ray to reach it
/// at that step. That is exactly the order in which the sample-by-sample lockstep loop records
/// them.
///
/// How: the lockstep loop records brick `b` at its smallest `(k, ray)` pair, so it suffices to
/// find that pair for every brick and sort by it — which can be done ray by ray, each ray's
/// walk staying in registers. A ray jumps from one brick boundary to the next: on each axis its
/// brick coordinate is monotone in `k` (see the module documentation), so the sample at which
/// it next changes is found exactly by a guess from the line equation and a short monotone
/// search on the fixed-point positions. Cost: proportional to the bricks entered, summed over
/// the rays (not to the samples), plus a sort of the bricks touched.
pub fn first_touch(grid: &BrickGrid, rays: &[Ray]) -> Vec<u64> {
    let kb = grid.brick;
    let n = grid.brick_count() as usize;
    assert!(rays.len() < u32::MAX as usize, "too many rays");
    // Per brick: (step << 32) | ray of its first touch, u64::MAX if none.
    let mut first = vec![u64::MAX; n];
    let mut record = |w: &Walker| {
        let idx = grid.index(w.c.map(|v| v as u64)) as usize;
        let key = (w.k as u64) << 32 | w.id as u64;
        if key < first[idx] {
            first[idx] = key;
        }
    };
    // A few rays walk side by side: each walk is one long chain of dependent operations, and
    // interleaving independent chains lets the processor overlap them.
    const LANES: usize = 4;
    let mut pending = rays
        .iter()
        .enumerate()
        .filter_map(|(i, r)| Walker::new(r, i as u32, kb));
    let mut lanes: Vec<Walker> = pending.by_ref().take(LANES).collect();
    while !lanes.is_empty() {
        let mut j = 0;
        while j < lanes.len() {
            record(&lanes[j]);
            if lanes[j].advance() {
                j += 1;
            } else if let Some(w) = pending.next() {
                lanes[j] = w;
                j += 1;
            } else {
                lanes.swap_remove(j);
            }
        }
    }
    // Sort the touched bricks by key: counting sort on the step, then by ray within a step.
    let steps = first
        .iter()
        .filter(|&&key| key != u64::MAX)
        .map(|&key| (key >> 32) as usize + 1)
        .max()
        .unwrap_or(0);
    let mut start = vec![0usize; steps + 1];
    for &key in &first {
        if key != u64::MAX {
            start[(key >> 32) as usize + 1] += 1;
        }
    }
    for s in 1..start.len() {
        start[s] += start[s - 1];
    }
    let mut fill = start.clone();
    let mut touched = vec![(0u32, 0u64); start[steps]];
    for (b, &key) in first.iter().enumerate() {
        if key != u64::MAX {
            let s = (key >> 32) as usize;
            touched[fill[s]] = (key as u32, b as u64);
            fill[s] += 1;
        }
    }
    for s in 0..steps {
        touched[start[s]..start[s + 1]].sort_unstable();
    }
    touched.into_iter().map(|(_, b)| b).collect()
}

/// A ray walking from brick to brick: its samples `k_begin..k_end`, by the first sample in
/// each brick entered.
struct Walker<'r> {
    ray: &'r Ray,
    /// The ray's position in the list (ties in [`first_touch`]).
    id: u32,
    kb: u32,
    /// `ceil(2^40 / K)`: division by K as a multiply, exact for every voxel coordinate below
    /// 2^20 (MAX_DIM) because the error `v·(m·K − 2^40)/(2^40·K) < 2^-20` is below `1/K`.
    m: u64,
    axes: [Axis; 3],
    /// The current sample (the first in the current brick) and its brick coordinates.
    k: u32,
    c: [u32; 3],
    /// Per axis, the next sample at which the brick coordinate changes (`u32::MAX`: none).
    next: [u32; 3],
}

impl<'r> Walker<'r> {
    /// At the ray's first sample inside the volume; `None` if it has none.
    fn new(ray: &'r Ray, id: u32, kb: u32) -> Option<Walker<'r>> {
        if ray.k_begin >= ray.k_end {
            return None;
        }
        let m = (1u64 << 40).div_ceil(kb as u64);
        let axes: [Axis; 3] = std::array::from_fn(|a| Axis::new(ray, a, kb));
        let k = ray.k_begin;
        let p = ray.fixed(k);
        let c: [u32; 3] = std::array::from_fn(|a| Self::brick_of(p[a], m));
        let next = std::array::from_fn(|a| axes[a].next_change(ray, a, k, c[a], kb));
        Some(Walker {
            ray,
            id,
            kb,
            m,
            axes,
            k,
            c,
            next,
        })
    }

    #[inline(always)]
    fn brick_of(p: i32, m: u64) -> u32 {
        (((p >> 8) as u64 * m) >> 40) as u32
    }

    /// Moves to the next brick; false when the ray has left the volume.
    #[inline]
    fn advance(&mut self) -> bool {
        let k = self.next[0].min(self.next[1]).min(self.next[2]);
        if k >= self.ray.k_end {
            return false;
        }
        self.k = k;
        for a in 0..3 {
            if self.next[a] == k {
                self.c[a] = if self.axes[a].unit {
                    // A step moves less than a brick, so the coordinate moves by one.
                    self.c[a].wrapping_add(self.axes[a].sigma as u32)
                } else {
                    Self::brick_of(self.ray.fixed(k)[a], self.m)
                };
                self.next[a] = self.axes[a].next_change(self.ray, a, k, self.c[a], self.kb);
            }
        }
        true
    }
}

/// One axis of a ray, for [`Walker`].
struct Axis {
    /// Sign of the ray's step on this axis.
    sigma: i32,
    /// `1 / d`, for guesses.
    inv: f64,
    /// Whether one step moves the position by less than a brick, so that the brick
    /// coordinate changes by at most one per step: `|d| ≤ K/2 − 1` voxels, and f32 rounding
    /// adds less than half a voxel per step below 2^20 voxels (a few ulps of at most 1/8), so
    /// the fixed-point step stays below `256·K`.
    unit: bool,
}

impl Axis {
    fn new(ray: &Ray, a: usize, kb: u32) -> Axis {
        let d = ray.d[a];
        Axis {
            sigma: if d > 0.0 {
                1
            } else if d < 0.0 {
                -1
            } else {
                0
            },
            inv: 1.0 / d as f64,
            unit: (d.abs() as f64) <= kb as f64 / 2.0 - 1.0,
        }
    }

    /// The smallest sample `j` in `k+1..ray.k_end` whose brick coordinate on axis `a` differs
    /// from `c` (the coordinate at sample `k`), or `u32::MAX` if there is none.
    #[inline]
    fn next_change(&self, ray: &Ray, a: usize, k: u32, c: u32, kb: u32) -> u32 {
        if self.sigma == 0 || k + 1 >= ray.k_end {
            return u32::MAX;
        }
        // Samples inside the box have P ≥ 0, and their brick coordinate is c exactly while
        // 256·K·c ≤ P < 256·K·(c+1); P is monotone in the sample, so one bound matters. The
        // guess solves o + j·d = bound with P = 256·p + 0.5 at the bound.
        let (t, bound) = if self.sigma > 0 {
            ((c as i64 + 1) * kb as i64, ((c + 1) * kb) as f64)
        } else {
            (c as i64 * kb as i64, (c * kb) as f64)
        };
        // (A saturating conversion; the guess need not be exact, the search is.)
        let g = ((bound - 0.5 / 256.0 - ray.o[a] as f64) * self.inv) as i64 + 1;
        let g = g.clamp(k as i64 + 1, ray.k_end as i64) as u32;
        let t = 256 * t;
        let j = if self.sigma > 0 {
            first_true(k, ray.k_end, g, |j| fixed_axis(ray, a, j) as i64 >= t)
        } else {
            first_true(k, ray.k_end, g, |j| (fixed_axis(ray, a, j) as i64) < t)
        };
        if j >= ray.k_end {
            u32::MAX
        } else {
            j
        }
    }
}

/// `ray.fixed(j)[a]`, one axis alone: the same f32 operations (`o + j·d`, `·256`, `+ 0.5`,
/// truncation), so the same value for samples inside the volume (unit test
/// `fixed_axis_is_ray_fixed`).
#[inline(always)]
fn fixed_axis(ray: &Ray, a: usize, j: u32) -> i32 {
    let p = ray.o[a] + j as f32 * ray.d[a];
    (p * POS_ONE as f32 + 0.5) as i32
}

/// The smallest `j` in `lo+1..hi` with `pred(j)`, or `hi` if none, for `pred` monotone
/// (false, then true) on that range; starts from `guess` and gallops, then bisects.
#[inline(always)]
fn first_true(lo: u32, hi: u32, guess: u32, pred: impl Fn(u32) -> bool) -> u32 {
    let test = |j: u32| j >= hi || pred(j);
    let g = guess.clamp(lo + 1, hi);
    // The usual case: the guess is right.
    if test(g) && (g == lo + 1 || !test(g - 1)) {
        return g;
    }
    // f: known false (or lo); t: known true (or hi).
    let (mut f, mut t);
    if test(g) {
        t = g;
        let mut step = 1;
        loop {
            if t - lo <= step {
                f = lo;
                break;
            }
            let j = t - step;
            if test(j) {
                t = j;
                step *= 2;
            } else {
                f = j;
                break;
            }
        }
    } else {
        f = g;
        let mut step = 1;
        loop {
            if hi - f <= step {
                t = hi;
                break;
            }
            let j = f + step;
            if test(j) {
                t = j;
                break;
            }
            f = j;
            step *= 2;
        }
    }
    while t - f > 1 {
        let m = f + (t - f) / 2;
        if test(m) {
            t = m;
        } else {
            f = m;
        }
    }
    t
}

/// The [`PrefetchOrder::Rays`] order: [`first_touch`] of the [`sparse_rays`], then every brick
/// they do not reach (bricks between sparse rays, thin edge bricks, bricks outside the image),
/// in front-to-back order.
pub fn rays_order(grid: &BrickGrid, view: &View) -> Vec<u64> {
    let sparse = sparse_rays(grid, view);
    let mut order = first_touch(grid, &sparse.rays);
    let mut seen = vec![false; grid.brick_count() as usize];
    for &i in &order {
        seen[i as usize] = true;
    }
    let rest: Vec<u64> = (0..grid.brick_count())
        .filter(|&i| !seen[i as usize])
        .collect();
    order.extend(sort_front_to_back(grid, view, rest));
    order
}

type V3 = [f64; 3];
fn sub(a: V3, b: V3) -> V3 {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}
fn norm(a: V3) -> f64 {
    (a[0] * a[0] + a[1] * a[1] + a[2] * a[2]).sqrt()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_round_trip() {
        for o in PrefetchOrder::ALL {
            assert_eq!(o.name().parse::<PrefetchOrder>(), Ok(o));
        }
        assert!("front".parse::<PrefetchOrder>().is_err());
    }

    #[test]
    fn first_true_finds_the_boundary_from_any_guess() {
        for hi in 1..40u32 {
            for lo in 0..hi {
                for b in lo + 1..=hi {
                    for g in 0..hi + 3 {
                        assert_eq!(first_true(lo, hi, g, |j| j >= b), b, "{lo} {hi} {b} {g}");
                    }
                }
            }
        }
    }

    #[test]
    fn fixed_axis_is_ray_fixed() {
        let mut rng = brickcast_testkit::Rng::new(0x9e37_79b9_7f4a_7c15);
        let mut r = move || rng.unit();
        for _ in 0..2000 {
            let dims = [
                1 + (r() * 3000.0) as u64,
                1 + (r() * 3000.0) as u64,
                1 + (r() * 3000.0) as u64,
            ];
            let o = [
                r() * 4000.0 - 500.0,
                r() * 4000.0 - 500.0,
                r() * 4000.0 - 500.0,
            ];
            let dir = [r() - 0.5, r() - 0.5, r() - 0.5];
            let s = [0.3 + r(), 0.3 + r(), 0.3 + r()];
            let ray = Ray::new(o, dir, 0.5 + r(), s, dims, 20000);
            for k in (ray.k_begin..ray.k_end).step_by(7) {
                for a in 0..3 {
                    assert_eq!(fixed_axis(&ray, a, k), ray.fixed(k)[a]);
                }
            }
        }
    }

    #[test]
    fn orderable_keeps_order() {
        let v = [-1e300, -2.5, -1e-300, 0.0, 1e-300, 1.0, 3.0, 1e300];
        for w in v.windows(2) {
            assert!(orderable(w[0]) < orderable(w[1]));
        }
    }
}
