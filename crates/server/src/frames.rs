//! [`FrameService`]: who renders a server's frames when not each store's own renderer — the
//! ranks of an MPI job (`mpirun -n N brickcast serve`), which rank 0's server hands every
//! request to.

use std::sync::Arc;

use brickcast_exec::{CancelToken, RenderStats};
use brickcast_render::Image;
use brickcast_request::FrameSpec;

/// Why a [`FrameService`] gave no frame.
#[derive(Clone, Debug, PartialEq)]
pub enum ServiceError {
    /// `cancel` was set before the image was complete.
    Cancelled,
    /// The frame failed; the one-line reason the client is told.
    Failed(String),
}

/// Renders frames of the served stores in place of their renderers: `render(store, spec)`
/// gives the image the store's renderer gives for `spec.build()` (bit for bit, or as the
/// service states: over MPI within ±1 grey level, docs/rendering.md § Distributed rendering).
/// Called on blocking threads, one call per frame and possibly several at once (one per
/// client); an implementation may serialise them. The statistics the frame's header reports
/// come from the returned [`RenderStats`] (`total_s`, `level`, `bytes_read`, `bricks`,
/// `bricks_read`, `cache_hits`, `bricks_skipped`).
pub trait FrameService: Send + Sync {
    fn render(
        &self,
        store: usize,
        spec: &FrameSpec,
        cancel: &CancelToken,
    ) -> Result<(Image, RenderStats), ServiceError>;
}

/// A [`FrameService`] in [`crate::ServeOptions`] (cloneable and printable).
#[derive(Clone)]
pub struct Service(pub Arc<dyn FrameService>);

impl std::fmt::Debug for Service {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("Service(..)")
    }
}
