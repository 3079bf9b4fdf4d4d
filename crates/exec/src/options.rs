//! The options of a one-frame job (a session and its frame) as the
//! `render` command and the one-shot [`crate::render`] take them.

use crate::frame::FrameRequest;
use crate::session::SessionOptions;

/// A one-frame job: a session that renders one frame. What [`crate::render`] takes; a
/// long-lived [`crate::Renderer`] takes the two parts separately.
#[derive(Clone, Debug, PartialEq, Default)]
pub struct RenderOptions {
    pub frame: FrameRequest,
    pub session: SessionOptions,
}
