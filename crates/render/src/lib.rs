//! The brickcast ray caster.
//!
//! Roles, in the order the modules build on each other (imports run one way, down this list):
//!
//! * **camera and rays** — [`Camera`] fixes the rays of an image; [`View`] is a camera fixed
//!   to a volume and gives each pixel's voxel-space [`Ray`], whose samples sit where
//!   [`Ray::fixed`] says (`ray.rs`, `camera.rs`);
//! * **classification** — [`TransferFunction`], [`ValueRange`] and [`Compositing`] say what a
//!   sample contributes (`transfer.rs`); [`Lut`] tabulates a transfer function (`lut.rs`);
//!   [`Classifier`] prepares them for the kernels as one case of the closed set
//!   [`Classification`] (`classifier.rs`), optionally with gradient shading:
//!   [`BlinnPhong`] coefficients prepared as [`GradientShading`] (`shading.rs`);
//! * **kernels** — [`march`] advances one ray through one resident brick (the scalar kernel,
//!   `scalar.rs`); [`march_group`] marches many rays through one brick in SIMD packets
//!   (`packet/`, one file per instruction set); [`Simd`] and [`KernelOptions`] choose which
//!   runs (`simd.rs`, `kernel_options.rs`) — every kernel gives the same bits;
//! * **traversal** — [`BrickSet`] is what is resident and which bricks are transparent
//!   (`brick_set.rs`); [`advance_all`] moves rays brick by brick through resident bricks,
//!   past transparent bricks and empty cells, handing each brick its rays (`traversal.rs`);
//! * **images** — [`render_resident`] renders a whole image from resident bricks on the
//!   threads of the current rayon pool (`resident.rs`); [`Image`] and its PNG / `.npy`
//!   writers (`image.rs`); [`AnimationWriter`] writes frames of one size as a directory of
//!   PNG frames, a GIF, an APNG or (through `ffmpeg`) an MP4 (`animation.rs`).
//!
//! With the `variants` feature, `variant.rs` adds the benchmark-only kernel ablations of the
//! paper's Table 1 (`KernelVariant`).
//!
//! The semantics are those of `docs/rendering.md`. Every type here is a plain value: the
//! crate holds no global state, and everything it shares between threads is read-only.
//!
//! ```
//! use brickcast_store::*;
//! use brickcast_render::*;
//!
//! // A 16³ ramp along x, bricked with K = 8.
//! let meta = VolumeMeta { dims: [16; 3], voxel_type: VoxelType::U8, spacing: [1.0; 3], origin: [0.0; 3] };
//! let voxels: Vec<u8> = (0..16 * 16 * 16).map(|i| (i % 16 * 16) as u8).collect();
//! let store = store_in_memory("ramp".as_ref(), &mut MemSource::new(meta, voxels),
//!                             WriteOptions { brick: 8, halo: 1, ..WriteOptions::default() }).unwrap();
//! let bricks: Vec<Option<Brick>> =
//!     (0..store.grid().brick_count()).map(|i| store.read_brick(i).ok()).collect();
//!
//! let h = store.header();
//! let view = Camera { width: 32, height: 32, ..Camera::default() }.view(h.dims, h.spacing).unwrap();
//! let range = ValueRange::default_for(h.value_min, h.value_max);
//! let classifier = Classifier::new(&TransferFunction::Linear, range,
//!                                  Compositing::EmissionAbsorption, 1.0, h.voxel_type).unwrap();
//! let (image, counters, missing) =
//!     render_resident(&view, store.grid(), &bricks, &classifier, &KernelOptions::default());
//! assert!(missing.is_empty());
//! assert!(counters.samples > 0);
//! // Brighter towards +x, which runs to the left of the image for the default view
//! // (looking along +z with +y up; see docs/rendering.md).
//! let row = &image.data[16 * 32..17 * 32];
//! assert!(row[10] > row[22] && row[22] > 0.0);
//! ```

mod animation;
mod brick_set;
mod camera;
mod classifier;
mod composite;
mod error;
mod exp;
mod fixed_point;
mod geometry;
mod image;
mod interp;
mod iso;
mod kernel_options;
mod lut;
mod multi_channel;
mod packet;
mod ray;
mod resident;
mod scalar;
mod shading;
mod simd;
mod transfer;
mod traversal;
#[cfg(feature = "variants")]
mod variant;

pub use animation::{
    apng_delay, frame_file_name, gif_delay, AnimationError, AnimationFormat, AnimationWriter,
    FrameShape, GIF_QUANTISE_SPEED, MAX_FPS, MIN_FPS,
};
pub use brick_set::{
    owner_index, skip_box, skip_brick, BrickSet, Leaping, Skipping, TransparentRuns,
};
pub use camera::{Camera, Projection, SampleGrid, View};
pub use classifier::{
    ChannelProjection, ChannelSet, Classification, Classifier, IsoSurface, MAX_PROJECTED,
};
pub use error::RenderError;
pub use fixed_point::value_shift;
pub use image::{encode_png, png_encoder, to_u8, Image};
pub use kernel_options::KernelOptions;
pub use lut::{corrected_opacity, Lut, LUT_SIZE};
pub use multi_channel::{
    channel_transfer, colour_ramp, default_channel_colour, march_any, march_channels,
    CHANNEL_COLOURS,
};
pub use packet::march_group;
pub use ray::Tracked;
pub use ray::{Ray, RayState, POS_BITS, POS_ONE, TERMINATION_ALPHA};
pub use resident::{
    covered_tiles, projected_tiles, render_resident, render_resident_cancellable, store_pixel,
    RenderCounters, TILE,
};
pub use scalar::{march, Exit};
pub use shading::{BlinnPhong, GradientShading};
pub use simd::Simd;
pub use transfer::{
    Compositing, ControlPoint, TransferFunction, ValueRange, DEFAULT_ATTENUATION, MAX_ATTENUATION,
    MAX_TF_FILE_BYTES, NAMED_MAPS,
};
pub use traversal::{advance, advance_all, Scratch};
#[cfg(feature = "variants")]
pub use variant::{advance_variant, march_variant, render_resident_variant, KernelVariant};
