//! Rendering when the bricks a ray needs are resident: rays traced to completion, in tiles,
//! spread over the threads of the current rayon pool.

use std::sync::atomic::{AtomicBool, Ordering};

use brickcast_store::{Brick, BrickGrid};
use rayon::prelude::*;

use crate::camera::View;
use crate::image::Image;
use crate::kernel::{march, Exit};
use crate::packet::{advance_all, Scratch, Tracked};
use crate::ray::{Ray, RayState};
use crate::shader::Shader;

/// Side of a square tile of rays handed to one thread at a time.
pub const TILE: u32 = 16;

/// Resident bricks, by linear brick index.
pub trait BrickSet: Sync {
    fn brick(&self, index: u64) -> Option<&Brick>;
    /// Whether every sample in brick `index` is fully transparent under the current shader
    /// ([`Shader::transparent`]): rays then move past it without reading it.
    fn transparent(&self, _index: u64) -> bool {
        false
    }
}

/// Resident bricks plus the set of transparent ones to skip.
pub struct Skipping<'a, B: BrickSet + ?Sized> {
    pub bricks: &'a B,
    pub transparent: &'a [bool],
}

impl<B: BrickSet + ?Sized> BrickSet for Skipping<'_, B> {
    #[inline]
    fn brick(&self, index: u64) -> Option<&Brick> {
        self.bricks.brick(index)
    }
    #[inline]
    fn transparent(&self, index: u64) -> bool {
        self.transparent[index as usize]
    }
}

/// Moves `st` past the samples whose base voxel lies in brick `index`, without taking them
/// (exact when the brick is transparent: such samples add exactly zero). Returns the brick the
/// ray needs next, or `None` if it has no samples left.
pub fn skip_brick(ray: &Ray, st: &mut RayState, grid: &BrickGrid, index: u64) -> Option<u64> {
    let bb = grid.brick_box(index);
    let lo = bb.core_origin.map(|v| v as i32);
    let hi: [i32; 3] = std::array::from_fn(|a| (bb.core_origin[a] + bb.core[a]) as i32);
    if st.k >= ray.k_end {
        return None;
    }
    let k = ray.leave_box(st.k, lo, hi);
    st.k = k;
    (k < ray.k_end).then(|| {
        let p = ray.fixed(k);
        owner_index(grid, [p[0] >> 8, p[1] >> 8, p[2] >> 8])
    })
}

impl BrickSet for [Option<Brick>] {
    fn brick(&self, index: u64) -> Option<&Brick> {
        self.get(index as usize).and_then(|b| b.as_ref())
    }
}

impl BrickSet for Vec<Option<Brick>> {
    fn brick(&self, index: u64) -> Option<&Brick> {
        self.as_slice().brick(index)
    }
}

/// Counters of one render.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct RenderCounters {
    pub rays: u64,
    pub samples: u64,
}

/// Brick index owning base voxel `b` (which lies inside the volume).
#[inline]
pub fn owner_index(grid: &BrickGrid, b: [i32; 3]) -> u64 {
    grid.index(grid.owner([b[0] as u64, b[1] as u64, b[2] as u64]))
}

/// Advances a ray through resident bricks until it finishes or needs a brick that is not
/// resident; returns that brick's index.
pub fn advance(
    ray: &Ray,
    st: &mut RayState,
    grid: &BrickGrid,
    bricks: &(impl BrickSet + ?Sized),
    shader: &Shader,
) -> Option<u64> {
    if st.finished(ray) {
        return None;
    }
    let mut next = {
        let p = ray.fixed(st.k);
        owner_index(grid, [p[0] >> 8, p[1] >> 8, p[2] >> 8])
    };
    loop {
        if bricks.transparent(next) {
            next = skip_brick(ray, st, grid, next)?;
            continue;
        }
        let Some(b) = bricks.brick(next) else {
            return Some(next);
        };
        match march(ray, st, b, shader) {
            Exit::Finished => return None,
            Exit::Leave(v) => next = owner_index(grid, v),
        }
    }
}

/// Writes a finished ray's pixel.
#[inline]
pub fn store_pixel(out: &mut [f32], st: &RayState, shader: &Shader) {
    match (&shader.shade, out.len()) {
        (crate::shader::Shade::Mip, _) => out[0] = st.max,
        (_, 1) => out[0] = st.c[0],
        _ => {
            out[0] = st.c[0];
            out[1] = st.c[1];
            out[2] = st.c[2];
            out[3] = st.a;
        }
    }
}

/// Renders an image from resident bricks. Every brick a ray reaches must be resident; a missing
/// brick leaves that ray where it stopped (its pixel holds what it had accumulated) and is
/// counted in the returned list of missing brick indices (empty for a complete render).
pub fn render_resident(
    view: &View,
    grid: &BrickGrid,
    bricks: &(impl BrickSet + ?Sized),
    shader: &Shader,
) -> (Image, RenderCounters, Vec<u64>) {
    render_resident_cancellable(view, grid, bricks, shader, &AtomicBool::new(false))
}

/// [`render_resident`] that skips the remaining tiles once `cancel` is set (the image is then
/// incomplete and must be discarded by the caller).
pub fn render_resident_cancellable(
    view: &View,
    grid: &BrickGrid,
    bricks: &(impl BrickSet + ?Sized),
    shader: &Shader,
    cancel: &AtomicBool,
) -> (Image, RenderCounters, Vec<u64>) {
    let ch = shader.channels();
    let (w, h) = (view.width, view.height);
    let tiles_x = w.div_ceil(TILE);
    let tiles_y = h.div_ceil(TILE);
    let tiles: Vec<(u32, u32)> = (0..tiles_y)
        .flat_map(|ty| (0..tiles_x).map(move |tx| (tx, ty)))
        .collect();
    let results: Vec<(Vec<f32>, RenderCounters, Vec<u64>)> = tiles
        .par_iter()
        .map(|&(tx, ty)| {
            let x0 = tx * TILE;
            let y0 = ty * TILE;
            let tw = TILE.min(w - x0);
            let th = TILE.min(h - y0);
            let mut buf = vec![0.0f32; (tw * th) as usize * ch];
            let mut counters = RenderCounters::default();
            let mut missing = Vec::new();
            if cancel.load(Ordering::Relaxed) {
                return (buf, counters, missing);
            }
            let mut items: Vec<Tracked> = (0..th)
                .flat_map(|py| (0..tw).map(move |px| (px, py)))
                .map(|(px, py)| Tracked::new(view.ray(x0 + px, y0 + py)))
                .collect();
            advance_all(&mut items, grid, bricks, shader, &mut Scratch::default());
            for (o, t) in items.iter().enumerate() {
                missing.extend(t.next);
                counters.rays += 1;
                counters.samples += t.st.samples as u64;
                store_pixel(&mut buf[o * ch..(o + 1) * ch], &t.st, shader);
            }
            (buf, counters, missing)
        })
        .collect();
    let mut image = Image::new(w, h, ch);
    let mut total = RenderCounters::default();
    let mut missing = Vec::new();
    for (&(tx, ty), (buf, c, m)) in tiles.iter().zip(results) {
        let x0 = tx * TILE;
        let y0 = ty * TILE;
        let tw = TILE.min(w - x0);
        let th = TILE.min(h - y0);
        for py in 0..th {
            let src = &buf[(py * tw) as usize * ch..((py + 1) * tw) as usize * ch];
            let dst = ((y0 + py) * w + x0) as usize * ch;
            image.data[dst..dst + src.len()].copy_from_slice(src);
        }
        total.rays += c.rays;
        total.samples += c.samples;
        missing.extend(m);
    }
    missing.sort_unstable();
    missing.dedup();
    (image, total, missing)
}
