//! Errors of a render job.

/// Why a render could not complete.
#[derive(Debug, thiserror::Error)]
pub enum ExecError {
    #[error(transparent)]
    Store(#[from] brickcast_store::StoreError),
    #[error(transparent)]
    Input(#[from] brickcast_store::InputError),
    #[error(transparent)]
    Write(#[from] brickcast_store::WriteError),
    #[error(transparent)]
    Render(#[from] brickcast_render::RenderError),
    #[error("{0}")]
    Invalid(String),
    #[error(
        "{}: shading needs a store with a halo of at least 2 voxels, this one has {halo}; \
         re-convert it with `brickcast convert --halo 2`",
        path.display()
    )]
    ShadingHalo { path: std::path::PathBuf, halo: u32 },
    /// The image would need more memory than `MAX_IMAGE_MEMORY` allows.
    #[error("{0}")]
    ImageMemory(crate::frame::ImageMemory),
    #[error("could not start {threads} render threads: {what}")]
    Threads { threads: usize, what: String },
    #[error("interrupted")]
    Interrupted,
    #[error("internal error: the brick readers stopped before the render finished")]
    ReadersStopped,
    #[error("internal error: bricks {0:?} were needed but never loaded")]
    Incomplete(Vec<u64>),
}
