//! What can go wrong when the server starts (a frame's own errors go to its client as an
//! `error` reply, see `docs/viewer.md`).

use std::path::PathBuf;

/// Errors of starting or running `brickcast serve`.
#[derive(Debug, thiserror::Error)]
pub enum ServerError {
    /// No store was named.
    #[error("serve needs at least one store")]
    NoStores,
    /// A store could not be opened (the store error names the file).
    #[error("{source}")]
    Store {
        path: PathBuf,
        source: brickcast_store::StoreError,
    },
    /// A path that is a volume (a directory, a volume file) rather than a store.
    #[error("{}: {what}", path.display())]
    NotAStore { path: PathBuf, what: String },
    /// A renderer could not be started on a store (budget below a brick, threads).
    #[error("{}: {source}", path.display())]
    Renderer {
        path: PathBuf,
        source: brickcast_exec::ExecError,
    },
    /// A transfer-function file given with `--tf` is unreadable or malformed.
    #[error("{0}")]
    Transfer(#[from] brickcast_render::RenderError),
    /// The address cannot be bound.
    #[error("cannot listen on {addr}: {source}")]
    Bind {
        addr: std::net::SocketAddr,
        source: std::io::Error,
    },
    /// The operating system's random generator failed.
    #[error("cannot draw a random token: {0}")]
    Random(String),
    /// The async runtime could not start, or the server failed while running.
    #[error("server: {0}")]
    Io(#[from] std::io::Error),
}
