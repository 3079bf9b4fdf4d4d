//! The brickcast ray caster.
//!
//! Roles:
//!
//! * **camera** — [`Camera`] fixes the rays of an image; [`View`] is a camera fixed to a volume
//!   and gives each pixel's voxel-space [`Ray`];
//! * **classification** — [`TransferFunction`], [`ValueRange`] and [`Compositing`] describe
//!   what a sample contributes; [`Shader`] prepares them for the kernel, optionally with
//!   gradient shading ([`Shading`] → [`Lighting`], Blinn–Phong with a headlight);
//! * **kernel** — [`march`] advances one ray through one resident brick, so any scheduler can
//!   render a brick as soon as it arrives; [`advance`] chains bricks while they are resident;
//! * **images** — [`Image`] and its PNG / `.npy` writers; [`render_resident`] renders a whole
//!   image from resident bricks on all threads of the current rayon pool.
//!
//! The semantics are those of `docs/rendering.md`.
//!
//! ```
//! use std::sync::atomic::AtomicBool;
//! use brickcast_store::*;
//! use brickcast_render::*;
//!
//! // A 16³ ramp along x, bricked with K = 8.
//! let meta = VolumeMeta { dims: [16; 3], voxel_type: VoxelType::U8, spacing: [1.0; 3], origin: [0.0; 3] };
//! let voxels: Vec<u8> = (0..16 * 16 * 16).map(|i| (i % 16 * 16) as u8).collect();
//! let mut out = std::io::Cursor::new(Vec::new());
//! write_store(&mut out, "ramp".as_ref(), &mut MemSource::new(meta, voxels),
//!             WriteOptions { brick: 8, halo: 1 }, &mut |_, _| {}, &AtomicBool::new(false)).unwrap();
//! let store = Store::from_storage(MemStorage::new("ramp", out.into_inner())).unwrap();
//! let bricks: Vec<Option<Brick>> =
//!     (0..store.grid().brick_count()).map(|i| store.read_brick(i).ok()).collect();
//!
//! let h = store.header();
//! let view = Camera { width: 32, height: 32, ..Camera::default() }.view(h.dims, h.spacing).unwrap();
//! let range = ValueRange::default_for(h.value_min, h.value_max);
//! let shader = Shader::new(&TransferFunction::Linear, range, Compositing::EmissionAbsorption,
//!                          1.0, h.voxel_type).unwrap();
//! let (image, counters, missing) = render_resident(&view, store.grid(), &bricks, &shader);
//! assert!(missing.is_empty());
//! assert!(counters.samples > 0);
//! // Brighter towards +x, which runs to the left of the image for the default view
//! // (looking along +z with +y up; see docs/rendering.md).
//! let row = &image.data[16 * 32..17 * 32];
//! assert!(row[10] > row[22] && row[22] > 0.0);
//! ```

mod camera;
mod error;
mod image;
mod kernel;
mod packet;
mod ray;
mod resident;
mod shader;
mod transfer;

pub use camera::{Camera, Projection, View};
pub use error::RenderError;
pub use image::{to_u8, Image};
pub use kernel::{
    advance_variant, march, march_variant, render_resident_variant, value_shift, Exit,
    KernelVariant,
};
pub use packet::{advance_all, march_group, Scratch, Simd, Tracked};
pub use ray::{Ray, RayState, POS_BITS, POS_ONE, TERMINATION_ALPHA};
pub use resident::{
    advance, owner_index, render_resident, render_resident_cancellable, skip_brick, store_pixel,
    BrickSet, RenderCounters, Skipping, TILE,
};
pub use shader::{corrected_opacity, Lighting, Lut, Shade, Shader, Shading, LUT_SIZE};
pub use transfer::{
    Compositing, ControlPoint, TransferFunction, ValueRange, MAX_TF_FILE_BYTES, NAMED_MAPS,
};
