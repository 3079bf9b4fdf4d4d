//! What one frame renders: plain data, so the CLI, the Python binding and the viewer fill it
//! alike.

use brickcast_render::{
    channel_transfer, default_channel_colour, BlinnPhong, Camera, ChannelSet, Classifier,
    Compositing, GradientShading, KernelOptions, RenderError, Simd, TransferFunction, ValueRange,
    View,
};
use brickcast_store::Header;

use crate::error::{ExecError, ImageMemory};
use crate::mode::Mode;
use crate::order::PrefetchOrder;

/// What one frame renders: the camera, the classification, the level and how bricks get to
/// the kernel. Everything that can change from one frame to the next of a long-lived
/// [`crate::Renderer`]; what stays for its lifetime is in [`crate::SessionOptions`]. A plain
/// value: build it, change it, send it between threads.
/// The smallest halo a store needs for gradient shading: a sample's trilinear gradient reads
/// central differences at its eight corners, i.e. voxels −1..=2 around its base voxel.
pub const MIN_SHADING_HALO: u32 = 2;

#[derive(Clone, Debug, PartialEq)]
pub struct FrameRequest {
    pub camera: Camera,
    pub transfer: TransferFunction,
    /// Value range mapped to `s ∈ [0, 1]`; `None` gives `[min(0, vmin), vmax]` from the header.
    pub range: Option<ValueRange>,
    pub compositing: Compositing,
    /// The attenuation of [`Compositing::AttenuatedMip`] (default
    /// [`brickcast_render::DEFAULT_ATTENUATION`]; other compositings ignore it).
    pub attenuation: f64,
    /// The threshold of [`Compositing::Iso`] in data units; `None`: the middle of the value
    /// range (other compositings ignore it).
    pub iso_threshold: Option<f64>,
    pub mode: Mode,
    /// Prefetch order of the data- and program-driven modes.
    pub prefetch: PrefetchOrder,
    /// Ray groups: the image is split into `group × group` tiles rendered one after another
    /// (1 = the whole image is one group).
    pub group: u32,
    /// Skip bricks whose every sample is fully transparent (from the index's min/max): rays
    /// move past them and the overlapped modes never read them; and inside resident bricks,
    /// rays leap over empty 8³ cells. Exact: images are identical with and without.
    pub skip_empty: bool,
    /// Which kernel marches rays: scalar, or SIMD packets of 8 (AVX2) or 16 (AVX-512) rays.
    /// Images are bit-identical whichever runs; `Auto` picks the widest the CPU supports.
    pub simd: Simd,
    /// Gradient shading (Blinn–Phong with a headlight, `docs/rendering.md` § Shading), or
    /// `None`. Needs emission–absorption compositing and a store with a halo of at least 2
    /// ([`MIN_SHADING_HALO`]).
    pub shading: Option<BlinnPhong>,
    /// Skip bricks that no live ray can still reach (occlusion: every ray whose path enters
    /// them has terminated early): the overlapped modes never read them. Exact: images are
    /// identical with and without. The conventional mode reads every brick regardless.
    pub skip_occluded: bool,
    /// Composite the image over this colour (RGB in [0, 1]; emission–absorption only), or
    /// `None` for today's premultiplied, transparent-black images.
    pub background: Option<[f64; 3]>,
    /// Which level of a multiresolution store to render (`docs/rendering.md` § Levels).
    pub level: LevelChoice,
    /// The channels of a store of several channels to show, each with its own transfer
    /// function and range (`docs/rendering.md` § Channels); `None`: every channel in its
    /// default colour over its own range. For a store of one channel, a list naming channel 0
    /// gives its function and range.
    pub channels: Option<Vec<ChannelTransfer>>,
}

/// One channel of a frame: which channel of the store, its transfer function (a colour ramp
/// or a named map), its value range (`None`: `[min(0, vmin), vmax]` of the channel's own
/// range) and whether it is shown.
#[derive(Clone, Debug, PartialEq)]
pub struct ChannelTransfer {
    pub channel: u32,
    pub transfer: TransferFunction,
    pub range: Option<ValueRange>,
    pub on: bool,
}

impl ChannelTransfer {
    /// Channel `c` with its default colour ([`default_channel_colour`]), its own range, shown.
    pub fn default_for(c: u32) -> ChannelTransfer {
        ChannelTransfer {
            channel: c,
            transfer: channel_transfer(default_channel_colour(c)).expect("a known colour"),
            range: None,
            on: true,
        }
    }
}

/// Which level of a store a frame renders.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum LevelChoice {
    /// This level (0: full resolution; a level the store lacks is an error).
    Fixed(u32),
    /// The finest level whose voxels are not smaller on screen than `bias` pixels
    /// (`--lod auto[:BIAS]`; `docs/rendering.md` § Levels).
    Auto { bias: f64 },
}

impl Default for LevelChoice {
    fn default() -> Self {
        LevelChoice::Fixed(0)
    }
}

/// The most memory a render may need for its image (`docs/rendering.md` § Limits): the float
/// image, its 8-bit pixels and PNG encoding, and the per-ray state of the data- and
/// program-driven modes, as [`FrameRequest::image_memory`] estimates them. Larger requests
/// are refused before anything is allocated ([`ExecError::ImageMemory`]).
pub const MAX_IMAGE_MEMORY: u64 = 8 << 30;

/// Bytes the data- and program-driven modes keep per ray of the ray group being rendered: the
/// ray's slot (pixel, ray, state and next brick, 80–88 bytes) and its entries in a brick queue
/// and the work list.
pub const RAY_STATE_BYTES: u64 = 96;

/// Bytes per image sample (pixel × channel) that writing the PNG needs besides the float
/// image: the 8-bit pixels and the encoder's filtered and compressed rows (measured: 3–4).
pub const OUTPUT_BYTES_PER_SAMPLE: u64 = 4;

/// Bytes per pixel of the ray-group pixel lists of the data- and program-driven modes.
const GROUP_LIST_BYTES: u64 = 4;

impl Default for FrameRequest {
    fn default() -> Self {
        FrameRequest {
            camera: Camera::default(),
            transfer: TransferFunction::Linear,
            range: None,
            compositing: Compositing::EmissionAbsorption,
            attenuation: brickcast_render::DEFAULT_ATTENUATION,
            iso_threshold: None,
            mode: Mode::Data,
            prefetch: PrefetchOrder::FrontToBack,
            group: 1,
            skip_empty: true,
            simd: Simd::Auto,
            shading: None,
            skip_occluded: true,
            background: None,
            level: LevelChoice::Fixed(0),
            channels: None,
        }
    }
}

impl FrameRequest {
    /// The value range for a store with this header.
    pub fn range_for(&self, h: &Header) -> ValueRange {
        self.range
            .unwrap_or_else(|| ValueRange::default_for(h.value_min, h.value_max))
    }

    /// The kernels' classifier for a store with this header, sampled `factor` times the
    /// camera's step apart (`2^l` at level l: the opacity keeps level 0's unit) — the store's
    /// halo is checked by [`FrameRequest::check_store`].
    pub fn classifier_for(&self, h: &Header, factor: u32) -> Result<Classifier, RenderError> {
        let shading = self
            .shading_model()
            .map(|s| GradientShading::new(&s, h.spacing))
            .transpose()?;
        let c = Classifier::new(
            &self.transfer,
            self.range_for(h),
            self.compositing,
            self.camera.step * factor as f64,
            h.voxel_type,
        )?;
        let c = match self.iso_threshold {
            Some(v) => c.with_iso_threshold(v, h.voxel_type)?,
            None => c,
        };
        c.with_shading(shading)?
            .with_background(self.background)?
            .with_attenuation(self.attenuation)
    }

    /// The shading the kernels apply: [`FrameRequest::shading`], and for an isosurface,
    /// which is always shaded, the default Blinn–Phong when none is given.
    pub fn shading_model(&self) -> Option<BlinnPhong> {
        match (self.compositing, self.shading) {
            (Compositing::Iso, None) => Some(BlinnPhong::default()),
            (_, s) => s,
        }
    }

    /// Which kernel marches rays, and whether it leaps empty cells. The kernel is resolved
    /// against this CPU here, once per frame: resolving `auto` reads CPUID, which a virtual
    /// machine traps (microseconds), too slow to repeat for every group of rays.
    pub fn kernel_options(&self) -> KernelOptions {
        KernelOptions {
            simd: self.simd.resolve(),
            skip_cells: self.skip_empty,
        }
    }

    /// Whether this request can render `store`: shading needs a halo of at least
    /// [`MIN_SHADING_HALO`].
    pub fn check_store<S: brickcast_store::Storage>(
        &self,
        store: &brickcast_store::Store<S>,
    ) -> Result<(), ExecError> {
        let halo = store.header().halo;
        if self.shading_model().is_some() && halo < MIN_SHADING_HALO {
            return Err(ExecError::ShadingHalo {
                path: store.path().to_path_buf(),
                halo,
            });
        }
        Ok(())
    }

    /// Per brick: whether it is transparent under this request's classifier (all false when
    /// skipping is off).
    pub fn transparent_bricks<S: brickcast_store::Storage>(
        &self,
        store: &brickcast_store::Store<S>,
        classifier: &Classifier,
    ) -> Vec<bool> {
        if let Some(set) = classifier.channel_set() {
            return transparent_channel_bricks(self.skip_empty, store, set);
        }
        let ty = store.header().voxel_type;
        (0..store.index().len() as u64)
            // A brick without a finite voxel is transparent whatever the transfer function:
            // every sample based in it reads only non-finite voxels (docs/rendering.md). A
            // brick of an image read in place whose range is not yet known is not skipped.
            .map(|b| {
                self.skip_empty
                    && store
                        .brick_range(b)
                        .is_some_and(|r| !r.finite || classifier.transparent(r.min, r.max, ty))
            })
            .collect()
    }

    /// Channels of the image of a store of one channel, as the classifier decides
    /// ([`Classifier::channels`]): 4 (RGBA) for emission–absorption with a coloured transfer
    /// function, else 1 (grey); with a background 3 (RGB) unless both colours and background
    /// are grey. A store of several channels: [`crate::image_channels`].
    pub fn channels(&self) -> usize {
        self.channels_with(&self.transfer)
    }

    /// [`FrameRequest::channels`] with transfer function `tf`.
    pub(crate) fn channels_with(&self, tf: &TransferFunction) -> usize {
        let grey = self.compositing.always_grey() || tf.is_grey();
        match self.background {
            None if grey => 1,
            None => 4,
            Some(b) if grey && b[0] == b[1] && b[1] == b[2] => 1,
            Some(_) => 3,
        }
    }

    /// An upper estimate, in bytes, of the memory the image of this request needs: the float
    /// image (4 bytes per sample), writing it as PNG ([`OUTPUT_BYTES_PER_SAMPLE`]), and in the
    /// data- and program-driven modes the ray-group pixel lists (4 bytes per pixel) plus
    /// [`RAY_STATE_BYTES`] per ray of the largest ray group. Bricks are not included: they are
    /// bounded by [`crate::SessionOptions::memory`].
    pub fn image_memory(&self) -> u64 {
        self.image_memory_for(self.channels())
    }

    /// [`FrameRequest::image_memory`] of an image of `channels` channels (a store of several
    /// channels: [`crate::image_channels`]).
    pub fn image_memory_for(&self, channels: usize) -> u64 {
        let (w, h) = (self.camera.width as u128, self.camera.height as u128);
        let samples = w * h * channels as u128;
        let mut bytes = samples * (4 + OUTPUT_BYTES_PER_SAMPLE as u128);
        if self.mode != Mode::Conventional {
            let n = self.group.max(1) as u128;
            let (gx, gy) = (n.min(w).max(1), n.min(h).max(1));
            let largest = w.div_ceil(gx) * h.div_ceil(gy);
            bytes += w * h * GROUP_LIST_BYTES as u128 + largest * RAY_STATE_BYTES as u128;
        }
        u64::try_from(bytes).unwrap_or(u64::MAX)
    }

    /// Refuses a request whose [`FrameRequest::image_memory`] exceeds [`MAX_IMAGE_MEMORY`].
    pub fn check_image_memory(&self) -> Result<(), ExecError> {
        self.check_image_memory_for(self.channels())
    }

    /// [`FrameRequest::check_image_memory`] of an image of `channels` channels.
    pub fn check_image_memory_for(&self, channels: usize) -> Result<(), ExecError> {
        let needed = self.image_memory_for(channels);
        if needed > MAX_IMAGE_MEMORY {
            return Err(ExecError::ImageMemory(ImageMemory {
                width: self.camera.width,
                height: self.camera.height,
                mode: self.mode,
                group: self.group.max(1),
                needed,
                limit: MAX_IMAGE_MEMORY,
            }));
        }
        Ok(())
    }

    /// Per brick: whether rays pass it by unread — transparent under this request's
    /// classifier ([`FrameRequest::transparent_bricks`]), or outside the view's sample box
    /// ([`outside_sample_box`]).
    pub fn skipped_bricks<S: brickcast_store::Storage>(
        &self,
        store: &brickcast_store::Store<S>,
        classifier: &Classifier,
        view: &View,
    ) -> Vec<bool> {
        let mut skip = self.transparent_bricks(store, classifier);
        if let Some(out) = outside_sample_box(store.grid(), view) {
            for (s, o) in skip.iter_mut().zip(out) {
                *s |= o;
            }
        }
        skip
    }
}

/// Per brick: whether no sample inside the view's sample box (a crop) can be based in it, so
/// that it is never needed; `None` when the box is the whole volume.
pub fn outside_sample_box(grid: &brickcast_store::BrickGrid, view: &View) -> Option<Vec<bool>> {
    let n = grid.dims;
    let whole = (0..3).all(|a| view.sample_lo[a] <= 0.0 && view.sample_hi[a] >= (n[a] - 1) as f32);
    if whole {
        return None;
    }
    // Base voxels of samples in the box, with the kernel's own rounding (`Ray::fixed`:
    // `trunc(p·256 + 0.5) >> 8` in f32, monotone in p): exactly the bricks a sample in the box
    // can be based in, so that boxes split at a brick boundary (brickcast-mpi's regions) read
    // disjoint bricks.
    let base = |p: f32| {
        ((p * brickcast_render::POS_ONE as f32 + 0.5) as i64) >> brickcast_render::POS_BITS
    };
    let span: [(i64, i64); 3] =
        std::array::from_fn(|a| (base(view.sample_lo[a]), base(view.sample_hi[a])));
    Some(
        (0..grid.brick_count())
            .map(|i| {
                let bb = grid.brick_box(i);
                !(0..3).all(|a| {
                    let lo = bb.core_origin[a] as i64;
                    let hi = lo + bb.core[a] as i64 - 1;
                    hi >= span[a].0 && lo <= span[a].1
                })
            })
            .collect(),
    )
}

/// Per brick of a store of several channels: whether it is transparent in every shown channel
/// (from each plane's own index range; a plane without a finite voxel is transparent).
fn transparent_channel_bricks<S: brickcast_store::Storage>(
    skip_empty: bool,
    store: &brickcast_store::Store<S>,
    set: &ChannelSet,
) -> Vec<bool> {
    let ty = store.header().voxel_type;
    (0..store.index().len() as u64)
        .map(|b| {
            skip_empty
                && set.shown().iter().all(|(ch, cl)| {
                    let e = store.channel_entry(b, *ch);
                    !e.has_finite() || cl.transparent(e.min, e.max, ty)
                })
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn opts(w: u32, h: u32, mode: Mode, group: u32, tf: &str) -> FrameRequest {
        let mut o = FrameRequest {
            mode,
            group,
            transfer: TransferFunction::named(tf).unwrap(),
            ..FrameRequest::default()
        };
        o.camera.width = w;
        o.camera.height = h;
        o
    }

    #[test]
    fn the_estimate_counts_image_output_and_per_ray_state() {
        let o = opts(512, 512, Mode::Data, 1, "linear");
        assert_eq!(o.channels(), 1);
        assert_eq!(o.image_memory(), 512 * 512 * (4 + 4 + 4 + 96));
        let o = opts(512, 512, Mode::Conventional, 1, "viridis");
        assert_eq!(o.channels(), 4);
        assert_eq!(o.image_memory(), 512 * 512 * 4 * 8);
        // A 2×2 split of 5×3 pixels: the largest group is 3×2 rays.
        let o = opts(5, 3, Mode::Program, 2, "linear");
        assert_eq!(o.image_memory(), 15 * (8 + 4) + 6 * 96);
        // MIP is grey whatever the map.
        let mut o = opts(4, 4, Mode::Conventional, 1, "viridis");
        o.compositing = Compositing::Mip;
        assert_eq!(o.channels(), 1);
    }

    #[test]
    fn huge_images_are_refused_unless_groups_bound_the_ray_state() {
        let e = opts(20000, 20000, Mode::Data, 1, "linear")
            .check_image_memory()
            .unwrap_err();
        let msg = e.to_string();
        assert!(
            msg.starts_with(
                "image 20000x20000 would need about 40.3GiB (data mode, 1x1 ray groups)"
            ) && msg.contains("limit of 8.0GiB")
                && msg.contains("--group"),
            "{msg}"
        );
        opts(20000, 20000, Mode::Data, 8, "linear")
            .check_image_memory()
            .unwrap();
        opts(20000, 20000, Mode::Conventional, 1, "linear")
            .check_image_memory()
            .unwrap();
        let e = opts(20000, 20000, Mode::Conventional, 1, "hot")
            .check_image_memory()
            .unwrap_err();
        assert!(!e.to_string().contains("--group"), "{e}");
        // The largest image the camera allows does not overflow the estimate.
        let o = opts(32768, 32768, Mode::Program, 1, "bone");
        assert!(o.image_memory() > MAX_IMAGE_MEMORY);
        assert!(opts(u32::MAX, u32::MAX, Mode::Data, 1, "hot").image_memory() == u64::MAX);
    }
}
