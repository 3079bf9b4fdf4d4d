//! brickcast over MPI: sort-last data-parallel rendering of one frame by N ranks.
//!
//! The brick grid of the frame's level is split into one region per rank along brick
//! boundaries by a kd-tree balanced on the frame's work ([`kdtree`]); each rank renders its
//! region with the crop path narrowed to the region's exact samples ([`region`], [`rank`])
//! into a premultiplied partial image of the region's screen footprint ([`footprint`],
//! [`layout`]); the partials are composited in visibility order by binary swap with folding
//! over the footprints only ([`swap`], [`composite`]) and rank 0 finishes the image. The rank
//! protocol over MPI — who sends what, who blocks, why it cannot deadlock, how failures end
//! the job — is written at the top of [`protocol`]. Everything but [`protocol`] is plain Rust
//! and tested without MPI ([`threads`] runs a whole distributed frame in one process).
//! What is guaranteed, and why an image can differ from one process's: docs/rendering.md
//! § Distributed rendering.

pub mod composite;
pub mod error;
pub mod exchange;
pub mod footprint;
pub mod job;
pub mod kdtree;
pub mod launch;
pub mod layout;
pub mod local;
mod mpi_exchange;
pub mod protocol;
pub mod rank;
pub mod rect;
pub mod region;
pub mod step;
pub mod summary;
pub mod swap;
pub mod threads;

pub use error::MpiError;
pub use job::{ImageSpec, Job, JobMessage};
pub use launch::{launched, launched_rank, launched_size};
pub use protocol::{render, session, Driver, Finished};
pub use rank::{open, open_input, Opened, RankStats, Split};
pub use step::Step;
pub use summary::Summary;
pub use threads::render_local;
