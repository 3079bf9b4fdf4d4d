//! Long segments: a long-lived renderer's conventional frames march bricks fused from the
//! level's bricks ([`brickcast_store::fuse_bricks`]) when that pays (`docs/performance.md`
//! § Long segments).
//!
//! **When.** Every brick of the level is resident for the frame (a conventional frame without
//! a crop that leaves bricks out), the view is oblique in voxel space (no axis within
//! [`AXIAL_COSINE`] of the ray direction: along an axis a 32³ brick stays in the core's
//! caches while packets walk it and the fused brick does not, which costs more than the
//! shorter segments), and the level twice over fits the frame's budget. The copy is built on
//! the second such frame of a level (a one-shot render never pays for it) and kept for the
//! frames after, until a frame of another level, or one the budget no longer allows, drops it.
//!
//! **Exact.** The fused bricks hold the same voxels (`fused.rs` in the store), so the samples,
//! and the images, are the same bit for bit; which bricks are skipped as transparent changes
//! (a fused brick is transparent when all its bricks are), which never changes an image.

use std::sync::Arc;

use brickcast_render::View;
use brickcast_store::{fuse_bricks, fused_grid, Brick, BrickGrid, FusedBricks};

/// Core voxels per axis of a fused brick (or the largest multiple of the level's brick below
/// it): 128³ measured best from oblique views (`docs/performance.md` § Long segments).
pub const FUSED_BRICK: u32 = 128;

/// A view is oblique when every axis's cosine with the voxel-space ray direction is below
/// this (about 26° off every axis).
pub const AXIAL_COSINE: f64 = 0.9;

/// A renderer's fused copy of one level, behind its frame lock.
#[derive(Debug, Default)]
pub(crate) struct LongSegments {
    fused: Option<(u32, Arc<FusedBricks>)>,
    /// The level whose oblique frames were counted, and how many.
    seen: Option<(u32, u32)>,
}

impl LongSegments {
    /// Bytes of the fused copy held (counted against the session's budget: the renderer
    /// trims its brick cache to the rest).
    pub fn bytes(&self) -> u64 {
        self.fused.as_ref().map_or(0, |(_, f)| f.bytes)
    }

    /// The fused bricks for a conventional frame of `level` (`grid`, its `bricks`) from
    /// `view`, within `budget` bytes for the frame, or `None` to march the level's bricks.
    pub fn for_frame(
        &mut self,
        level: u32,
        grid: &BrickGrid,
        bricks: &[Option<Arc<Brick>>],
        view: &View,
        budget: u64,
    ) -> Option<Arc<FusedBricks>> {
        if self.fused.as_ref().is_some_and(|(l, _)| *l != level) {
            self.fused = None;
        }
        let factor = FUSED_BRICK / grid.brick;
        let level_bytes: u64 = bricks
            .iter()
            .flatten()
            .map(|b| b.data().bytes() as u64)
            .sum();
        let all = bricks.iter().all(|b| b.is_some());
        let fits = level_bytes.saturating_mul(2) <= budget;
        if !(factor >= 2 && all && fits && fused_grid(grid, factor).is_ok()) {
            self.fused = None;
            return None;
        }
        if !oblique(view) {
            return None;
        }
        if let Some((_, f)) = &self.fused {
            return Some(f.clone());
        }
        let seen = match self.seen {
            Some((l, n)) if l == level => n + 1,
            _ => 1,
        };
        self.seen = Some((level, seen));
        if seen < 2 {
            return None;
        }
        let f = Arc::new(fuse_bricks(grid, bricks, factor)?);
        self.fused = Some((level, f.clone()));
        Some(f)
    }
}

/// Whether no axis is within [`AXIAL_COSINE`] of `view`'s direction in voxel space.
pub fn oblique(view: &View) -> bool {
    let d: Vec<f64> = (0..3).map(|a| view.d[a] / view.spacing[a]).collect();
    let n = d.iter().map(|x| x * x).sum::<f64>().sqrt();
    n > 0.0 && d.iter().all(|x| x.abs() / n < AXIAL_COSINE)
}
