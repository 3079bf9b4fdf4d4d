//! [`MpiError`]: what stops a distributed frame.

/// Why a distributed frame failed on one rank, or for the whole job.
#[derive(Debug, thiserror::Error)]
pub enum MpiError {
    /// The request or store (checked the way one process checks it).
    #[error("{0}")]
    Request(#[from] brickcast_request::RequestError),
    /// Opening the store or rendering the rank's region.
    #[error("{0}")]
    Exec(#[from] brickcast_exec::ExecError),
    #[error("{0}")]
    Render(#[from] brickcast_render::RenderError),
    #[error("{0}")]
    Store(#[from] brickcast_store::StoreError),
    /// Something the distributed renderer does not do (yet).
    #[error("not supported over MPI: {0}")]
    Unsupported(String),
    /// Rank 0 refused its command line before the job began (the message is its own).
    #[error("{0}")]
    Refused(String),
    /// The request rank 0 broadcast could not be read (a different build on some rank).
    #[error("the request from rank 0 cannot be read: {0}")]
    Job(String),
    /// Rank `rank` of `size` failed; its message follows.
    #[error("rank {rank} of {size}: {message}")]
    Rank {
        rank: usize,
        size: usize,
        message: String,
    },
    /// A frame cancelled before its image was complete (a newer request superseded it, or
    /// Ctrl-C): every rank stopped it.
    #[error("cancelled")]
    Cancelled,
    /// The job failed and rank 0 has printed why (every rank exits without a message of its
    /// own).
    #[error("another rank failed")]
    Quiet,
    /// A bug: a check that holds by construction did not.
    #[error("internal error: {0}")]
    Internal(String),
}
