//! [`App`]: what every request handler and client session shares — the served stores with
//! their renderers, the presets, the limits, the token and the shutdown signal. Its own file
//! so that `server` (routes) and `session` (one client) both use it and neither the other.

use std::sync::Arc;

use brickcast_exec::Renderer;
use brickcast_store::Storage;
use tokio::sync::{watch, Semaphore};

use crate::frames::Service;
use crate::presets::Preset;
use crate::protocol::StoreFacts;
use crate::token::Token;

/// Limits on what clients may ask of the server.
#[derive(Clone, Debug, PartialEq)]
pub struct Limits {
    /// Largest WebSocket message (and frame) a client may send, in bytes.
    pub max_message: usize,
    /// WebSocket clients connected at once; more are refused with 503.
    pub max_clients: usize,
    /// Requests per second a client may send on average …
    pub rate: f64,
    /// … and in one burst.
    pub burst: f64,
    /// Malformed or hostile messages after which a client is disconnected (close code 1008);
    /// requests dropped at the rate limit do not count.
    pub max_strikes: u32,
}

impl Default for Limits {
    fn default() -> Self {
        Limits {
            max_message: 16 << 10,
            max_clients: 8,
            rate: 120.0,
            burst: 240.0,
            max_strikes: 50,
        }
    }
}

/// One served store.
pub(crate) struct Served {
    pub renderer: Renderer<Box<dyn Storage>>,
    pub facts: StoreFacts,
    /// Its entry in the hello message.
    pub info: serde_json::Value,
}

/// What every request handler shares.
pub(crate) struct App {
    pub token: Token,
    pub stores: Vec<Served>,
    pub presets: Vec<Preset>,
    pub facts: Vec<StoreFacts>,
    pub limits: Limits,
    pub clients: Arc<Semaphore>,
    pub shutdown: watch::Receiver<bool>,
    /// The hello message, sent to every client on connecting.
    pub hello: String,
    /// Renders the frames instead of the stores' renderers (see [`crate::ServeOptions`]).
    pub service: Option<Service>,
}
