//! Errors of a benchmark run.

use std::path::PathBuf;

/// Why a benchmark could not run or could not write its results.
#[derive(Debug, thiserror::Error)]
pub enum BenchError {
    /// A render, a load or opening a store failed.
    #[error(transparent)]
    Exec(#[from] brickcast_exec::ExecError),
    /// A store could not be opened or read.
    #[error(transparent)]
    Store(#[from] brickcast_store::StoreError),
    /// A volume of the shared data could not be read.
    #[error(transparent)]
    Input(#[from] brickcast_store::InputError),
    /// A benchmark store could not be written.
    #[error(transparent)]
    Write(#[from] brickcast_store::WriteError),
    /// A camera or shader could not be built.
    #[error(transparent)]
    Render(#[from] brickcast_render::RenderError),
    /// Reading or writing a file (results, report, plots, a directory) failed.
    #[error("{}: {source}", path.display())]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
    /// Printing the results failed (e.g. a closed pipe).
    #[error("cannot print the results: {0}")]
    Print(std::io::Error),
    /// An output's directory is missing, or the output is a directory.
    #[error("{}: cannot write the {what}: {why}", path.display())]
    Output {
        path: PathBuf,
        what: &'static str,
        why: String,
    },
    /// A volume from the shared data was asked for, but no data directory was found.
    #[error(
        "{volume}: the shared data was not found (no ../shared/data/volumes.json; give --data)"
    )]
    NoData { volume: String },
    /// A data directory was given that holds no `volumes.json`.
    #[error("{}: not a data directory (it has no volumes.json)", path.display())]
    NotDataDir { path: PathBuf },
    /// `volumes.json` is malformed, or an entry of it is.
    #[error("{}: {what}", path.display())]
    Volumes { path: PathBuf, what: String },
    /// A benchmark volume name that is neither `phantomN[-type]` nor in `volumes.json`.
    #[error("unknown benchmark volume `{name}` ({expected})")]
    UnknownVolume { name: String, expected: String },
    /// A benchmark volume whose geometry the store format cannot hold.
    #[error("{volume}: {source}")]
    Geometry {
        volume: String,
        source: brickcast_store::GeometryError,
    },
    /// A volume to brick in memory that does not fit in memory.
    #[error(
        "{volume}: its {bytes}-byte store does not fit in memory ({available} bytes available)"
    )]
    TooLarge {
        volume: String,
        bytes: u64,
        available: u64,
    },
    /// None of the kernels asked for runs on this CPU.
    #[error("none of the kernels {0} runs on this CPU")]
    NoKernel(String),
    /// A results file (`results.json`) that cannot be read back.
    #[error("{}: {what}", path.display())]
    Results { path: PathBuf, what: String },
    /// A plot could not be drawn.
    #[error("{}: cannot draw the plot: {what}", path.display())]
    Plot { path: PathBuf, what: String },
    /// The caller's cancel flag was set (Ctrl-C); nothing half-written was left behind.
    #[error("interrupted")]
    Interrupted,
}

impl BenchError {
    /// An I/O error on `path`.
    pub(crate) fn io(path: impl Into<PathBuf>) -> impl FnOnce(std::io::Error) -> BenchError {
        let path = path.into();
        move |source| BenchError::Io { path, source }
    }
}

/// Writing a store stops with [`BenchError::Interrupted`] when cancelled.
pub(crate) fn from_write(e: brickcast_store::WriteError) -> BenchError {
    match e {
        brickcast_store::WriteError::Interrupted => BenchError::Interrupted,
        e => BenchError::Write(e),
    }
}
