//! `brickcast serve`: an HTTP + WebSocket server with one long-lived [`Renderer`] per store,
//! shared by every client, and the browser viewer it serves (assets embedded in the binary).
//!
//! The protocol and the security model are in `docs/viewer.md`. In short:
//!
//! * the page sends frame requests (camera and settings, JSON); each gets exactly one reply —
//!   a frame (a binary message: a JSON header, then a JPEG or PNG), `cancelled` or `error`;
//! * newest wins per client: a waiting request is replaced by a newer one, and a running exact
//!   frame is cancelled through its [`brickcast_exec::CancelToken`];
//! * interactive requests render a coarse level at half the size as JPEG; exact requests the
//!   full-resolution frame as the PNG `brickcast render` writes, with that command line;
//! * rendering runs on the renderers' threads (through `spawn_blocking`), never on the
//!   runtime's;
//! * every request carries the random token; limits bound message size, rate and clients.
//!
//! [`Renderer`]: brickcast_exec::Renderer

mod app;
mod encode;
mod error;
mod frames;
mod presets;
mod protocol;
mod server;
mod session;
mod token;

pub use app::Limits;
pub use brickcast_request::BINS;
pub use encode::{jpeg, png};
pub use error::ServerError;
pub use frames::{FrameService, Service, ServiceError};
pub use presets::{presets, shell_quote, Preset, MAX_OPACITY_SCALE};
pub use protocol::{
    check, command_line, frame_spec, CameraMessage, Checked, FrameHeader, FrameStats,
    RenderMessage, StoreFacts, TfMessage, MAX_SIDE, PNG_FILE, TF_FILE,
};
pub use server::{run, ServeOptions, Server};
pub use token::Token;
