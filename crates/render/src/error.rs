//! Errors of the renderer.

use std::path::PathBuf;

/// An error setting up or writing a render.
#[derive(Debug, thiserror::Error)]
pub enum RenderError {
    #[error("camera: {0}")]
    Camera(String),
    #[error("transfer function: {0}")]
    Transfer(String),
    #[error("shading: {0}")]
    Shading(String),
    #[error("{path}: transfer function file: {what}")]
    TransferFile { path: PathBuf, what: String },
    #[error("{path}: {source}")]
    Output {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error("{path}: PNG encoding failed: {what}")]
    Png { path: PathBuf, what: String },
    /// An image's buffer could not be allocated.
    #[error(
        "image {width}x{height} ({channels} channels): cannot allocate {:.1} MiB",
        *bytes as f64 / 1048576.0
    )]
    ImageMemory {
        width: u32,
        height: u32,
        channels: usize,
        bytes: u64,
    },
}
