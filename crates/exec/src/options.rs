//! What to render and how: plain data, so the CLI and later the Python bindings fill it alike.

use brickcast_render::{
    BlinnPhong, Camera, Classifier, Compositing, GradientShading, KernelOptions, RenderError, Simd,
    TransferFunction, ValueRange,
};
use brickcast_store::Header;

use crate::error::ExecError;
use crate::order::PrefetchOrder;

/// The closed set of execution modes.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum Mode {
    /// Load every brick with large sequential reads, then render (the paper's baseline).
    Conventional,
    /// Data-driven: rays wait on the brick they need next and are advanced when it arrives,
    /// while the prefetcher reads ahead (paper §3.2, the default).
    #[default]
    Data,
    /// Program-driven: the renderer sweeps its rays, advancing those whose next brick is
    /// resident, and waits when a whole sweep makes no progress (paper §3.2, for comparison).
    Program,
}

impl Mode {
    pub fn name(self) -> &'static str {
        match self {
            Mode::Conventional => "conventional",
            Mode::Data => "data",
            Mode::Program => "program",
        }
    }
}

impl std::str::FromStr for Mode {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "conventional" => Ok(Mode::Conventional),
            "data" => Ok(Mode::Data),
            "program" => Ok(Mode::Program),
            o => Err(format!(
                "unknown mode `{o}` (expected data, program or conventional)"
            )),
        }
    }
}

/// A render request.
#[derive(Clone, Debug, PartialEq)]
pub struct RenderOptions {
    pub camera: Camera,
    pub transfer: TransferFunction,
    /// Value range mapped to `s ∈ [0, 1]`; `None` gives `[min(0, vmin), vmax]` from the header.
    pub range: Option<ValueRange>,
    pub compositing: Compositing,
    /// Render threads; 0 uses every core.
    pub threads: usize,
    pub mode: Mode,
    /// Prefetch order of the data- and program-driven modes.
    pub prefetch: PrefetchOrder,
    /// Ray groups: the image is split into `group × group` tiles rendered one after another
    /// (1 = the whole image is one group).
    pub group: u32,
    /// Bytes that resident bricks may occupy (`None`: unbounded).
    pub memory: Option<u64>,
    /// Reader threads of the prefetcher.
    pub readers: usize,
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
}

/// The smallest halo a store needs for gradient shading: a sample's trilinear gradient reads
/// central differences at its eight corners, i.e. voxels −1..=2 around its base voxel.
pub const MIN_SHADING_HALO: u32 = 2;

/// Reader threads used when none are given: enough to keep a few reads in flight.
pub const DEFAULT_READERS: usize = 4;

impl Default for RenderOptions {
    fn default() -> Self {
        RenderOptions {
            camera: Camera::default(),
            transfer: TransferFunction::Linear,
            range: None,
            compositing: Compositing::EmissionAbsorption,
            threads: 0,
            mode: Mode::Data,
            prefetch: PrefetchOrder::FrontToBack,
            group: 1,
            memory: None,
            readers: DEFAULT_READERS,
            skip_empty: true,
            simd: Simd::Auto,
            shading: None,
            skip_occluded: true,
        }
    }
}

impl RenderOptions {
    /// The value range for a store with this header.
    pub fn range_for(&self, h: &Header) -> ValueRange {
        self.range
            .unwrap_or_else(|| ValueRange::default_for(h.value_min, h.value_max))
    }

    /// The kernels' classifier for a store with this header (the store's halo is checked by
    /// [`RenderOptions::check_store`]).
    pub fn classifier_for(&self, h: &Header) -> Result<Classifier, RenderError> {
        let shading = self
            .shading
            .map(|s| GradientShading::new(&s, h.spacing))
            .transpose()?;
        Classifier::new(
            &self.transfer,
            self.range_for(h),
            self.compositing,
            self.camera.step,
            h.voxel_type,
        )?
        .with_shading(shading)
    }

    /// Which kernel marches rays, and whether it leaps empty cells.
    pub fn kernel_options(&self) -> KernelOptions {
        KernelOptions {
            simd: self.simd,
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
        if self.shading.is_some() && halo < MIN_SHADING_HALO {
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
        let ty = store.header().voxel_type;
        store
            .index()
            .iter()
            // A brick without a finite voxel is transparent whatever the transfer function:
            // every sample based in it reads only non-finite voxels (docs/rendering.md).
            .map(|e| {
                self.skip_empty && (!e.has_finite() || classifier.transparent(e.min, e.max, ty))
            })
            .collect()
    }

    /// Threads to use: `threads`, or every available core for 0.
    pub fn thread_count(&self) -> usize {
        if self.threads > 0 {
            self.threads
        } else {
            std::thread::available_parallelism().map_or(1, |n| n.get())
        }
    }
}
