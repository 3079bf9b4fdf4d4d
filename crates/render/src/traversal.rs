//! Rays brick by brick: the driver that moves rays between resident bricks, past transparent
//! bricks and empty cells, and hands each brick the rays that need it (so the packet kernel
//! marches many rays through one brick at once).

use brickcast_store::{Brick, BrickGrid, CELL};

use crate::brick_set::{next_owner, owner_index, skip_box, skip_brick, BrickSet};
use crate::classifier::Classifier;
use crate::kernel_options::KernelOptions;
use crate::multi_channel::{march_any, march_channels};
use crate::packet::march_group;
use crate::ray::Exit;
use crate::ray::{Ray, RayState, Tracked, POS_BITS};
use crate::simd::Simd;

/// What [`route`] does with the empty cells of resident bricks, decided once per call of
/// [`advance_all`].
#[derive(Clone, Copy, PartialEq, Eq)]
enum Cells {
    /// No cell skipping (switched off, or no value classifies as exactly transparent).
    Off,
    /// Compute the cell maxima the packet kernel uses; packets skip loads and leap per lane.
    Mark,
    /// Compute them and leap from cell to cell (the scalar kernel).
    Leap,
}

impl Cells {
    fn of(c: &Classifier, opts: &KernelOptions) -> Cells {
        if !opts.skip_cells || c.zero_max == i32::MIN {
            Cells::Off
        } else if opts.packet_kernel(c) == Simd::Scalar {
            Cells::Leap
        } else {
            Cells::Mark
        }
    }
}

/// Reusable buffers of [`advance_all`] (so a hot loop allocates nothing).
#[derive(Debug, Default)]
pub struct Scratch {
    pending: Vec<u32>,
    rest: Vec<u32>,
    group: Vec<u32>,
    exits: Vec<(u32, Exit)>,
}

/// The brick a ray needs from brick `b` on, moving it past transparent bricks (a run of them
/// at a time where the brick set knows one: [`BrickSet::transparent_box`]); `None` when it
/// has no samples left. Lands on the same sample as [`crate::skip_brick`] brick by brick.
#[inline]
fn resolve(
    t: &mut Tracked,
    grid: &BrickGrid,
    bricks: &(impl BrickSet + ?Sized),
    mut b: u64,
) -> Option<u64> {
    while let Some((lo, hi)) = bricks.transparent_box(grid, b, &t.ray.d) {
        b = skip_box(&t.ray, &mut t.st, grid, lo, hi)?;
    }
    Some(b)
}

/// Moves a ray that is at a sample in brick `b` past the brick's empty cells (cells whose
/// every sample is exactly transparent: [`Brick::cell_max`] at most
/// [`Classifier::zero_max`]), leaping from cell to cell with [`Ray::leave_box`]; the scalar
/// kernel's empty-space skipping. Returns the brick the ray is in afterwards (`b` itself when
/// it stopped at a sample that may contribute), or `None` when it has no samples left.
fn leap_cells(t: &mut Tracked, grid: &BrickGrid, b: &Brick, zero_max: i32) -> Option<u64> {
    let bb = b.bbox();
    let lo = bb.core_origin.map(|v| v as i32);
    let hi: [i32; 3] = std::array::from_fn(|a| (bb.core_origin[a] + bb.core[a]) as i32);
    let n = b.cell_counts();
    let cells = b.cell_max();
    loop {
        if t.st.k >= t.ray.k_end {
            return None;
        }
        let p = t.ray.fixed(t.st.k);
        let v = [p[0] >> POS_BITS, p[1] >> POS_BITS, p[2] >> POS_BITS];
        if (0..3).any(|a| v[a] < lo[a] || v[a] >= hi[a]) {
            return Some(owner_index(grid, v));
        }
        let c: [u64; 3] = std::array::from_fn(|a| (v[a] - lo[a]) as u64 / CELL);
        match cells.get(((c[2] * n[1] + c[1]) * n[0] + c[0]) as usize) {
            Some(&m) if m <= zero_max => {}
            _ => return Some(b.index()),
        }
        let clo: [i32; 3] = std::array::from_fn(|a| lo[a] + (c[a] * CELL) as i32);
        let chi: [i32; 3] = std::array::from_fn(|a| (clo[a] + CELL as i32).min(hi[a]));
        let k = t.ray.leave_box(t.st.k, clo, chi);
        // Leapt samples count as visited, like the samples packets step through.
        t.st.samples += k - t.st.k;
        t.st.k = k;
    }
}

/// The brick a ray needs from brick `b` on: past transparent bricks and, for the scalar
/// kernel, past the empty cells of resident bricks; `None` when it has no samples left.
///
/// Cell maxima cost a pass over the brick (about 20 µs for 34³ voxels), so they are computed
/// only for bricks whose minimum (from the index) is exactly transparent: bricks inside the
/// object pay nothing. The packet kernel uses the maxima to skip loads and leap per lane.
#[inline(always)]
fn route(
    t: &mut Tracked,
    grid: &BrickGrid,
    bricks: &(impl BrickSet + ?Sized),
    cells: Cells,
    zero_max: i32,
    mut b: u64,
) -> Option<u64> {
    loop {
        b = resolve(t, grid, bricks, b)?;
        let Some(brick) = bricks.brick(b) else {
            return Some(b);
        };
        // Only bricks holding some exactly transparent value can have empty cells.
        if cells == Cells::Off || brick.min() > zero_max as f64 {
            return Some(b);
        }
        // Packets step through empty cells cheaply (loads skipped) and compute the maxima
        // once per group (`packet/mod.rs`), not once per ray here; leaping pays only for the
        // scalar kernel.
        if cells == Cells::Mark {
            return Some(b);
        }
        let nb = leap_cells(t, grid, brick, zero_max)?;
        if nb == b {
            return Some(b);
        }
        b = nb;
    }
}

/// Advances every ray in `items` through resident bricks until it finishes or needs a brick
/// that is not resident (then [`Tracked::next`] names it), brick by brick so that each brick
/// is marched by packets of rays. Bit-identical to [`advance`] on each ray.
pub fn advance_all(
    items: &mut [Tracked],
    grid: &BrickGrid,
    bricks: &(impl BrickSet + ?Sized),
    c: &Classifier,
    opts: &KernelOptions,
    scratch: &mut Scratch,
) {
    let Scratch {
        pending,
        rest,
        group,
        exits,
    } = scratch;
    pending.clear();
    let cells = Cells::of(c, opts);
    for (i, t) in items.iter_mut().enumerate() {
        t.next = if t.st.finished(&t.ray) {
            None
        } else {
            let b = next_owner(&t.ray, &t.st, grid);
            route(t, grid, bricks, cells, c.zero_max, b)
        };
        if let Some(b) = t.next {
            if bricks.brick(b).is_some() {
                pending.push(i as u32);
            }
        }
    }
    while let Some(&first) = pending.first() {
        let Some(b) = items[first as usize].next else {
            unreachable!("pending rays need a brick")
        };
        group.clear();
        rest.clear();
        for &i in pending.iter() {
            if items[i as usize].next == Some(b) {
                group.push(i);
            } else {
                rest.push(i);
            }
        }
        let Some(brick) = bricks.brick(b) else {
            unreachable!("pending rays need a resident brick")
        };
        exits.clear();
        if let Some(set) = c.channel_set() {
            // Bricks of several channels: the multi-channel kernel, ray by ray.
            for &i in group.iter() {
                let t = &mut items[i as usize];
                exits.push((i, march_channels(&t.ray, &mut t.st, brick, set)));
            }
        } else {
            march_group(items, group, brick, c, opts, exits);
        }
        for &(i, e) in exits.iter() {
            let t = &mut items[i as usize];
            t.next = match e {
                Exit::Finished => None,
                Exit::Leave(v) => route(t, grid, bricks, cells, c.zero_max, owner_index(grid, v)),
            };
            if let Some(nb) = t.next {
                if bricks.brick(nb).is_some() {
                    rest.push(i);
                }
            }
        }
        std::mem::swap(pending, rest);
    }
}

/// Advances one ray through resident bricks with the scalar kernel, passing over transparent
/// bricks, until it finishes or needs a brick that is not resident; returns that brick's
/// index. The reference that [`advance_all`] matches bit for bit.
pub fn advance(
    ray: &Ray,
    st: &mut RayState,
    grid: &BrickGrid,
    bricks: &(impl BrickSet + ?Sized),
    c: &Classifier,
) -> Option<u64> {
    if st.finished(ray) {
        return None;
    }
    let mut next = next_owner(ray, st, grid);
    loop {
        if bricks.transparent(next) {
            next = skip_brick(ray, st, grid, next)?;
            continue;
        }
        let Some(b) = bricks.brick(next) else {
            return Some(next);
        };
        match march_any(ray, st, b, c) {
            Exit::Finished => return None,
            Exit::Leave(v) => next = owner_index(grid, v),
        }
    }
}
