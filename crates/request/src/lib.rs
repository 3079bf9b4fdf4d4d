//! brickcast's request layer: what a front end asks for, in names and numbers, checked once.
//!
//! The CLI, the Python package and the browser viewer each spell requests their own way
//! (flags, keywords, JSON messages). They all build the same two descriptions here and let
//! this crate turn them into the engine's types:
//!
//! * [`FrameSpec`] — one frame: camera, transfer function (a name, a file, a file's text or
//!   control points), range, compositing, shading, background, level, mode and kernel.
//!   [`FrameSpec::build`] validates it and gives the [`brickcast_exec::FrameRequest`]; every
//!   error names the parameter ([`Param`]), and each front end prints that name its own way
//!   ([`Param::flag`] for the CLI, [`Param::name`] for keywords and message fields).
//! * [`SessionSpec`] — a renderer's budget, threads, readers and how its store is read.
//! * `open_input` (feature `formats`, on by default) — a store file, a store over HTTP, or a
//!   volume file bricked in memory.
//! * [`StoreDefaults`] — a store's histogram (its coarsest level) and the automatic
//!   transfer-function range chosen from it ([`auto_range`]): what a frame without a range
//!   renders with ([`FrameSpec::build_for`]).
//! * [`StoreSummary`] — what `brickcast info --json` prints and Python's `Renderer.info()`
//!   returns, with the same keys.
//!
//! Everything here is `serde`-serialisable, so a request can be sent between processes (the
//! MPI renderer broadcasts it) and still build the identical frame.
//!
//! Imports run one way: this crate uses `brickcast-exec`, `-formats`, `-render` and `-store`;
//! none of them uses it.

mod auto_range;
mod channel_spec;
mod checks;
mod defaults;
mod error;
mod frame_spec;
mod histogram;
mod named;
#[cfg(feature = "formats")]
mod open;
mod session_spec;
mod summary;
mod transfer_spec;

pub use auto_range::{
    auto_range, ct_window, smoothing_radius, AutoRange, RangeHints, CT_WINDOWS, PADDING_VALUES,
};
pub use channel_spec::{resolve_channels, ChannelSpec, MAX_CHANNEL_FILE_BYTES};
pub use checks::{
    check_angle, check_attenuation, check_background, check_field_of_view, check_kernel,
    check_lod_bias, check_opacity, check_range, check_shading_params, check_step, check_zoom,
    MAX_ANGLE, MAX_OPACITY_SCALE,
};
pub use defaults::{range_used, DefaultsSummary, StoreDefaults};
pub use error::{Param, RequestError};
pub use frame_spec::{
    scaled_text, CompositingSpec, FrameSpec, RangeOrigin, RangeSpec, TransferSpec,
};
pub use histogram::{store_histogram, Histogram, BINS, FINE_BINS, MAX_VOXELS};
#[cfg(feature = "formats")]
pub use open::{
    default_readers, in_place_halo, is_in_place, open_input, open_store_only, open_zarr_in_place,
    range_hints, Channels, InputOptions, HTTP_READERS,
};
pub use session_spec::{mmap_wanted, IoSpec, SessionSpec};
pub use summary::{LevelSummary, StoreSummary};
