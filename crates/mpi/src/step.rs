//! [`Step`]: what rank 0 broadcasts before each frame of a session, and at its end.

use brickcast_request::FrameSpec;
use serde::{Deserialize, Serialize};

/// The next thing every rank of a session does.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub enum Step {
    /// Render `frame` of input `input` (an index into [`crate::Job::inputs`]); every rank
    /// builds the same [`brickcast_exec::FrameRequest`] from it (the automatic range from its
    /// own copy of the store, which every rank opened from the same file).
    Frame { input: usize, frame: Box<FrameSpec> },
    /// The session is over; `failed`: rank 0 has printed why, and every rank exits with a
    /// non-zero status.
    End { failed: bool },
}
