//! Errors of a render job.

use crate::mode::Mode;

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
        "{}: shading (and iso, which is always shaded) needs a store with a halo of at least \
         2 voxels, this one has {halo}; re-convert it with `brickcast convert --halo 2`",
        path.display()
    )]
    ShadingHalo { path: std::path::PathBuf, halo: u32 },
    /// The image would need more memory than `MAX_IMAGE_MEMORY` allows.
    #[error("{0}")]
    ImageMemory(ImageMemory),
    #[error("could not start {threads} render threads: {what}")]
    Threads { threads: usize, what: String },
    #[error("interrupted")]
    Interrupted,
    #[error("internal error: the brick readers stopped before the render finished")]
    ReadersStopped,
    #[error("internal error: bricks {0:?} were needed but never loaded")]
    Incomplete(Vec<u64>),
}

/// A render whose image would need more than [`crate::MAX_IMAGE_MEMORY`].
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct ImageMemory {
    pub width: u32,
    pub height: u32,
    pub mode: Mode,
    /// `--group`: the image is split into `group × group` ray groups.
    pub group: u32,
    /// The estimate, in bytes.
    pub needed: u64,
    pub limit: u64,
}

impl std::fmt::Display for ImageMemory {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let human = crate::byte_size::human_bytes;
        write!(
            f,
            "image {}x{} would need about {} ({} mode",
            self.width,
            self.height,
            human(self.needed),
            self.mode.name()
        )?;
        if self.mode != Mode::Conventional {
            write!(f, ", {0}x{0} ray groups", self.group)?;
        }
        write!(
            f,
            "), above the limit of {} (docs/rendering.md § Limits); render a smaller image",
            human(self.limit)
        )?;
        if self.mode != Mode::Conventional {
            f.write_str(" or split its rays into more groups (--group)")?;
        }
        Ok(())
    }
}
