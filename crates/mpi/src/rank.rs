//! One rank's part of a distributed frame, without MPI: open the store, split the frame's
//! level among the ranks ([`Split`]), render this rank's region with the crop path and cut
//! its partial image to the region's footprint.
//!
//! Every rank computes the same [`Split`] from the same store and request (nothing about it
//! is communicated; [`Split::fingerprint`] lets the ranks check they agree). A region is
//! rendered as the frame with its crop narrowed to the region's exact sample box
//! ([`crate::region`]), so each sample of the frame is taken by exactly one rank, at the same
//! position and with the same value as in one process, and a rank reads only bricks in which
//! its samples are based (the data- and program-driven modes read on demand; occlusion does
//! not cross regions, so a rank may read bricks behind matter that another rank holds).

use std::path::Path;
use std::time::Instant;

use brickcast_exec::{sample_factor, CancelToken, FrameRequest, RenderStats, Renderer};
use brickcast_render::{Classifier, Image, SampleGrid, View};
use brickcast_store::{BrickGrid, MmapChoice, WriteOptions, DEFAULT_HALO};

use crate::composite::Partial;
use crate::error::MpiError;
use crate::footprint::footprint;
use crate::job::Job;
use crate::kdtree::KdTree;
use crate::layout::Layout;
use crate::rect::Rect;
use crate::region::{threshold, Region};

/// A rank's renderer of one input and the frame it renders now, built as one process builds
/// it (the automatic range from the store).
pub struct Opened {
    pub renderer: Renderer,
    pub frame: FrameRequest,
    input: std::path::PathBuf,
    raw: brickcast_request::InputOptions,
    /// The store's automatic range, once a frame needed it.
    auto: std::sync::OnceLock<[f64; 2]>,
}

/// Opens `job`'s input with its session (mapped by `mmap`, the caller's promise) and builds
/// its frame.
pub fn open(job: &Job, mmap: MmapChoice) -> Result<Opened, MpiError> {
    let mut o = open_input(job, &job.input, mmap)?;
    o.frame = o.frame_for(&job.frame)?;
    Ok(o)
}

/// Opens one of `job`'s inputs with its session; its frame is `job.frame` built without the
/// store (set [`Opened::frame`] from [`Opened::frame_for`] before rendering).
pub fn open_input(job: &Job, input: &Path, mmap: MmapChoice) -> Result<Opened, MpiError> {
    let frame = job.frame.build()?;
    let write = WriteOptions {
        brick: job.brick,
        // As the CLI bricks a volume file: the halo shading needs.
        halo: if frame.shading.is_some() {
            brickcast_exec::MIN_SHADING_HALO
        } else {
            DEFAULT_HALO
        },
        ..WriteOptions::default()
    };
    let raw = job.image.options();
    let (store, _) =
        brickcast_request::open_input(input, &raw, write, &job.session.io_options(mmap))?;
    let renderer = Renderer::new(store, job.session.session(input))?;
    Ok(Opened {
        renderer,
        frame,
        input: input.to_path_buf(),
        raw,
        auto: std::sync::OnceLock::new(),
    })
}

impl Opened {
    /// `spec` built for this store: an automatic range becomes the store's (computed once per
    /// input, as one process computes it at open).
    pub fn frame_for(&self, spec: &brickcast_request::FrameSpec) -> Result<FrameRequest, MpiError> {
        let (frame, origin) = spec.build_parts()?;
        if origin != brickcast_request::RangeOrigin::Auto {
            return Ok(frame);
        }
        let auto = match self.auto.get() {
            Some(a) => *a,
            None => {
                let hints = brickcast_request::range_hints(&self.input, &self.raw);
                let defaults = brickcast_request::StoreDefaults::of(self.renderer.store(), &hints)?;
                *self.auto.get_or_init(|| defaults.tf_range())
            }
        };
        Ok(spec.build_for(auto)?)
    }
}

/// How a frame's level is split among the ranks, and what each rank renders.
pub struct Split {
    pub ranks: usize,
    pub level: u32,
    pub grid: BrickGrid,
    sample_grid: SampleGrid,
    pub view: View,
    pub layout: Layout,
    pub tree: KdTree,
    /// Per brick of the level: bytes the frame reads (0 for bricks it skips).
    pub work: Vec<u64>,
    /// The isosurface: how far (grid voxels per axis) each region's sample box reaches past
    /// its inner faces, so that a hit's sample before it is in the rank's box too.
    iso_margin: Option<[f32; 3]>,
}

impl Split {
    /// Splits `o`'s frame among `ranks` ranks.
    pub fn new(o: &Opened, ranks: usize) -> Result<Split, MpiError> {
        let store = o.renderer.store();
        let frame = &o.frame;
        let level = o.renderer.resolve_level(frame)?;
        let level_store = store.level(level)?;
        let info = level_store.level_info();
        let sample_grid = SampleGrid {
            dims: info.dims,
            spacing: info.spacing,
            origin: info.offset,
            factor: sample_factor(&store.levels()[0], info),
        };
        let h0 = store.header();
        let view = frame.camera.view_of(h0.dims, h0.spacing, &sample_grid)?;
        // The renderer's own classifier (channels included), so that the split's transparent
        // bricks and the partials' layout are those of the region frames' images.
        let classifier: Classifier =
            brickcast_exec::classifier(frame, &level_store, sample_grid.factor)?;
        let float = level_store.header().voxel_type == brickcast_store::VoxelType::F32;
        let layout = Layout::of(frame, &classifier, float)?;
        let skipped = frame.skipped_bricks(&level_store, &classifier, &view);
        let work: Vec<u64> = level_store
            .index()
            .iter()
            .zip(&skipped)
            .map(|(e, &s)| if s { 0 } else { e.length })
            .collect();
        let grid = level_store.grid().clone();
        let tree = KdTree::build(grid.counts, &work, ranks);
        // A sample lies at most `Δ / spacing` voxels from the one before it on each axis.
        let iso_margin = (frame.compositing == brickcast_render::Compositing::Iso)
            .then(|| std::array::from_fn(|a| (view.delta / view.spacing[a]).ceil() as f32 + 1.0));
        Ok(Split {
            ranks,
            level,
            grid,
            sample_grid,
            view,
            layout,
            tree,
            work,
            iso_margin,
        })
    }

    /// The ranks front to back for this view: at a split at brick `at` of an axis, the lower
    /// half first when the rays run towards +axis (orthographic) or the eye lies below the
    /// plane (perspective; the plane is the exact f32 threshold the samples are split at).
    pub fn order(&self) -> Vec<usize> {
        // Every ray of a view shares its voxel-space step (orthographic) or origin (the eye).
        let ray = self.view.ray(0, 0);
        let k = self.grid.brick as u64;
        let eye = self.view.eye.is_some();
        self.tree.visibility_order(|axis, at| {
            if eye {
                ray.o[axis] < threshold(at * k)
            } else {
                ray.d[axis] >= 0.0
            }
        })
    }

    /// The closed box of sample positions rank `rank` takes (its region's, within the view's
    /// own sample box: the volume or the frame's crop), or `None` when it takes none.
    ///
    /// For the isosurface the box reaches a margin of voxels past the region's inner faces
    /// that rays enter it through: a rank then also takes the samples just in front of its
    /// region, so that the sample before a hit lies in its box and the crossing is one
    /// process's. Those samples are taken twice; that is exact for an isosurface, whose first
    /// hit is opaque: a hit in the margin is the front neighbour's hit too, at the same sample
    /// with the same crossing, and the neighbour's partial comes first in visibility order and
    /// covers this one (docs/rendering.md § Distributed rendering).
    pub fn sample_box(&self, rank: usize) -> Option<([f32; 3], [f32; 3])> {
        let region = self.tree.regions()[rank];
        let (mut lo, mut hi) = region.sample_box(&self.grid)?;
        if let Some(m) = self.iso_margin {
            // Rays enter the region through an inner face from its front side only: the side
            // the rays come from (orthographic), or the eye's side of the face's plane
            // (perspective; the planes the samples are split at, as in `order`).
            let ray = self.view.ray(0, 0);
            let eye = self.view.eye.is_some();
            let k = self.grid.brick as u64;
            for a in 0..3 {
                if region.lo[a] > 0 {
                    let plane = threshold(region.lo[a] * k);
                    if (eye && ray.o[a] < plane) || (!eye && ray.d[a] > 0.0) {
                        lo[a] -= m[a];
                    }
                }
                if region.hi[a] < self.grid.counts[a] {
                    let plane = threshold(region.hi[a] * k);
                    if (eye && ray.o[a] >= plane) || (!eye && ray.d[a] < 0.0) {
                        hi[a] += m[a];
                    }
                }
            }
        }
        let lo: [f32; 3] = std::array::from_fn(|a| lo[a].max(self.view.sample_lo[a]));
        let hi: [f32; 3] = std::array::from_fn(|a| hi[a].min(self.view.sample_hi[a]));
        (0..3).all(|a| lo[a] <= hi[a]).then_some((lo, hi))
    }

    /// The pixels rank `rank`'s partial covers.
    pub fn footprint(&self, rank: usize) -> Rect {
        match self.sample_box(rank) {
            Some((lo, hi)) => footprint(&self.view, lo, hi),
            None => Rect::default(),
        }
    }

    /// Something that differs between ranks whose splits differ (they opened different
    /// stores, or a different build): the regions, the work and the view's size.
    pub fn fingerprint(&self) -> u64 {
        let mut h: u64 = 0xcbf2_9ce4_8422_2325;
        let mut mix = |v: u64| {
            h ^= v;
            h = h.wrapping_mul(0x0100_0000_01b3);
        };
        mix(self.ranks as u64);
        mix(self.level as u64);
        for r in self.tree.regions() {
            r.lo.iter().chain(&r.hi).for_each(|&v| mix(v));
        }
        self.work.iter().for_each(|&w| mix(w));
        mix(self.view.width as u64);
        mix(self.view.height as u64);
        h
    }

    /// `frame` restricted to rank `rank`'s samples: the layout's region frame with the crop
    /// set to the rank's sample box (level-0 voxel coordinates that the camera turns back into
    /// exactly that f32 box, checked), or `None` when the rank takes no sample.
    pub fn region_frame(&self, o: &Opened, rank: usize) -> Result<Option<FrameRequest>, MpiError> {
        let Some((lo, hi)) = self.sample_box(rank) else {
            return Ok(None);
        };
        let mut f = self.layout.region_frame(&o.frame);
        let h0 = o.renderer.store().header();
        let g = &self.sample_grid;
        // Grid voxel coordinate → level-0 voxel coordinate (the camera's `to_grid` inverted).
        let to_level0 = |a: usize, t: f32| (t as f64 * g.spacing[a] + g.origin[a]) / h0.spacing[a];
        let mut crop = [0.0f64; 6];
        for a in 0..3 {
            crop[2 * a] = to_level0(a, lo[a]);
            crop[2 * a + 1] = to_level0(a, hi[a]);
        }
        // The f64 round trip is within an f32 half-ulp; nudge where rounding lands beside it.
        for _ in 0..64 {
            f.camera.crop = Some(crop);
            let v = f.camera.view_of(h0.dims, h0.spacing, g)?;
            let mut exact = true;
            for a in 0..3 {
                for (i, got, want) in [
                    (2 * a, v.sample_lo[a], lo[a]),
                    (2 * a + 1, v.sample_hi[a], hi[a]),
                ] {
                    if got < want {
                        crop[i] = crop[i].next_up();
                        exact = false;
                    } else if got > want {
                        crop[i] = crop[i].next_down();
                        exact = false;
                    }
                }
            }
            if exact {
                return Ok(Some(f));
            }
        }
        Err(MpiError::Internal(format!(
            "rank {rank}: no crop gives the sample box {lo:?}..{hi:?}"
        )))
    }
}

/// What one rank measured.
#[derive(Clone, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct RankStats {
    pub rank: usize,
    /// Its bricks (brick coordinates of the level, `lo ≤ b < hi`).
    pub region: Option<Region>,
    /// Pixels of its partial `[x0, y0, x1, y1]`.
    pub footprint: [u32; 4],
    /// Bytes of its region's bricks that the frame does not skip (the kd-tree's work).
    pub work_bytes: u64,
    pub bytes_read: u64,
    pub bricks_read: u64,
    pub bricks_skipped: u64,
    pub bricks_occluded: u64,
    pub samples: u64,
    /// Opening the store (this rank's).
    pub open_s: f64,
    /// Its region's frame (the renderer's `total_s`).
    pub render_s: f64,
    /// Binary swap and the gather (its own part, waits included).
    pub composite_s: f64,
}

/// Renders rank `rank`'s region of `split` and cuts its partial; the stats lack
/// `composite_s` and `open_s`. Also returns the region image's buffer, for reuse.
pub fn render_rank_keeping(
    o: &Opened,
    split: &Split,
    rank: usize,
    cancel: &CancelToken,
) -> Result<(Partial, RankStats, Vec<f32>), MpiError> {
    let region = split.tree.regions()[rank];
    let fp = split.footprint(rank);
    let work_bytes = (0..split.grid.brick_count())
        .filter(|&i| region.contains(split.grid.coord(i)))
        .map(|i| split.work[i as usize])
        .sum();
    let mut stats = RankStats {
        rank,
        region: (!region.is_empty()).then_some(region),
        footprint: [fp.x0, fp.y0, fp.x1, fp.y1],
        work_bytes,
        ..RankStats::default()
    };
    let Some(frame) = split.region_frame(o, rank)? else {
        return Ok((Partial::empty(split.layout.k()), stats, Vec::new()));
    };
    let started = Instant::now();
    let (image, rs): (_, RenderStats) = o.renderer.render_from(&frame, cancel, started)?;
    stats.bytes_read = rs.bytes_read;
    stats.bricks_read = rs.bricks_read;
    stats.bricks_skipped = rs.bricks_skipped;
    stats.bricks_occluded = rs.bricks_occluded;
    stats.samples = rs.samples;
    stats.render_s = rs.total_s;
    // The region's own view (the renderer's, from the same frame), for sample counts.
    let region_view = if split.layout.counts_samples() {
        let h0 = o.renderer.store().header();
        Some(
            frame
                .camera
                .view_of(h0.dims, h0.spacing, &split.sample_grid)?,
        )
    } else {
        None
    };
    let samples = |x: u32, y: u32| {
        region_view
            .as_ref()
            .map_or(0, |v| v.ray(x, y).sample_count())
    };
    // Attenuated MIP: the region's sum of values from a second pass, composited as average.
    let means = match split.layout {
        Layout::Attenuated { .. } => {
            let mut f = frame.clone();
            f.compositing = brickcast_render::Compositing::Average;
            let (m, rs) = o.renderer.render_from(&f, cancel, Instant::now())?;
            stats.bytes_read += rs.bytes_read;
            stats.bricks_read += rs.bricks_read;
            stats.samples += rs.samples;
            stats.render_s += rs.total_s;
            Some(m)
        }
        _ => None,
    };
    let mean = |x: u32, y: u32| {
        means
            .as_ref()
            .map_or(0.0, |m| m.data[(y * m.width + x) as usize])
    };
    let partial = split.layout.partial(&image, fp, samples, mean)?;
    Ok((partial, stats, image.data))
}

/// [`render_rank_keeping`] without the buffer.
pub fn render_rank(
    o: &Opened,
    split: &Split,
    rank: usize,
    cancel: &CancelToken,
) -> Result<(Partial, RankStats), MpiError> {
    render_rank_keeping(o, split, rank, cancel).map(|(p, s, _)| (p, s))
}

/// The frame of `o` rendered by one rank alone: exactly the one-process frame (no crop, no
/// probe background), so that one rank's image is today's bit for bit.
pub fn render_one(o: &Opened, cancel: &CancelToken) -> Result<(Image, RankStats), MpiError> {
    let started = Instant::now();
    let (image, rs) = o.renderer.render_from(&o.frame, cancel, started)?;
    let grid = o.renderer.store().level(rs.level)?.grid().clone();
    let stats = RankStats {
        rank: 0,
        region: Some(Region::whole(&grid)),
        footprint: [0, 0, image.width, image.height],
        work_bytes: rs.bytes_read,
        bytes_read: rs.bytes_read,
        bricks_read: rs.bricks_read,
        bricks_skipped: rs.bricks_skipped,
        bricks_occluded: rs.bricks_occluded,
        samples: rs.samples,
        render_s: rs.total_s,
        ..RankStats::default()
    };
    Ok((image, stats))
}
