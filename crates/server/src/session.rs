//! One WebSocket client: reads its requests, keeps the newest, renders one at a time on the
//! store's renderer (through `spawn_blocking`), and sends each request's one reply.
//!
//! Newest wins: a request waiting to render is replaced by a newer one (the older is answered
//! `cancelled`); a running frame is cancelled by a newer request unless both are interactive
//! (a coarse frame takes tens of milliseconds: cancelling it for the next would leave a drag
//! without frames). With the page's limit of two requests in flight, at most one frame renders
//! and one waits per client.

use std::sync::{Arc, Mutex};
use std::time::Instant;

use axum::extract::ws::{CloseFrame, Message, WebSocket};
use brickcast_exec::{CancelToken, ExecError, FrameRequest, LevelChoice};
use futures_util::{SinkExt, StreamExt};
use tokio::sync::{mpsc, Notify, OwnedSemaphorePermit};

use crate::encode::{jpeg, png};
use crate::protocol::{check, Checked, FrameHeader, FrameStats, RenderMessage};
use crate::server::App;

/// JPEG quality of coarse frames.
const JPEG_QUALITY: u8 = 80;
/// A coarse frame slower than this makes the next one a level coarser …
const COARSE_SLOW_MS: f64 = 45.0;
/// … and one faster than this a level finer.
const COARSE_FAST_MS: f64 = 10.0;

#[derive(Default)]
struct Slot {
    pending: Option<Checked>,
    /// Whether the running frame is interactive, and its cancel token.
    running: Option<(bool, CancelToken)>,
    closed: bool,
}

struct Shared {
    slot: Mutex<Slot>,
    wake: Notify,
}

impl Shared {
    fn lock(&self) -> std::sync::MutexGuard<'_, Slot> {
        self.slot.lock().unwrap_or_else(|p| p.into_inner())
    }
}

fn reply(kind: &str, id: Option<u64>, message: Option<&str>) -> Message {
    let mut v = serde_json::json!({ "type": kind, "id": id });
    if let Some(m) = message {
        v["message"] = m.into();
    }
    Message::Text(v.to_string().into())
}

fn close(code: u16, reason: &'static str) -> Message {
    Message::Close(Some(CloseFrame {
        code,
        reason: reason.into(),
    }))
}

/// A token bucket: `rate` per second, `burst` at once.
struct Bucket {
    level: f64,
    rate: f64,
    burst: f64,
    at: Instant,
}

impl Bucket {
    fn take(&mut self) -> bool {
        let now = Instant::now();
        self.level =
            (self.level + now.duration_since(self.at).as_secs_f64() * self.rate).min(self.burst);
        self.at = now;
        if self.level >= 1.0 {
            self.level -= 1.0;
            true
        } else {
            false
        }
    }
}

/// Serves one client until it leaves, breaks the protocol too often, or the server stops.
pub(crate) async fn session(socket: WebSocket, app: Arc<App>, permit: OwnedSemaphorePermit) {
    let (mut sink, mut stream) = socket.split();
    let (out, mut queue) = mpsc::channel::<Message>(16);
    let writer = tokio::spawn(async move {
        while let Some(m) = queue.recv().await {
            let last = matches!(m, Message::Close(_));
            if sink.send(m).await.is_err() || last {
                break;
            }
        }
        let _ = sink.close().await;
    });
    let shared = Arc::new(Shared {
        slot: Mutex::new(Slot::default()),
        wake: Notify::new(),
    });
    let worker = tokio::spawn(worker(app.clone(), shared.clone(), out.clone()));
    let _ = out.send(Message::Text(app.hello.clone().into())).await;
    let limits = &app.limits;
    let mut bucket = Bucket {
        level: limits.burst,
        rate: limits.rate,
        burst: limits.burst,
        at: Instant::now(),
    };
    let mut strikes = 0u32;
    let mut shutdown = app.shutdown.clone();
    loop {
        let msg = tokio::select! {
            _ = shutdown.wait_for(|s| *s) => None,
            m = stream.next() => Some(m),
        };
        let Some(msg) = msg else {
            let _ = out.send(close(1001, "server shutting down")).await;
            break;
        };
        let problem = match msg {
            // Gone, or broke the WebSocket protocol (an oversized message included).
            None | Some(Err(_)) | Some(Ok(Message::Close(_))) => break,
            Some(Ok(Message::Ping(_) | Message::Pong(_))) => continue,
            Some(Ok(Message::Binary(_))) => Some((
                None,
                "binary messages are not part of the protocol".to_string(),
            )),
            Some(Ok(Message::Text(text))) => {
                if !bucket.take() {
                    Some((None, "rate limit: request dropped".to_string()))
                } else {
                    match parse(&text, &app) {
                        Ok(c) => {
                            submit(&shared, c, &out).await;
                            None
                        }
                        Err(e) => Some(e),
                    }
                }
            }
        };
        if let Some((id, why)) = problem {
            strikes += 1;
            if strikes > limits.max_strikes {
                let _ = out.send(close(1008, "too many bad messages")).await;
                break;
            }
            let _ = out.send(reply("error", id, Some(&why))).await;
        }
    }
    {
        let mut s = shared.lock();
        s.closed = true;
        if let Some((_, c)) = &s.running {
            c.cancel();
        }
    }
    shared.wake.notify_one();
    let _ = worker.await;
    drop(out);
    let _ = writer.await;
    drop(permit);
}

/// A text message as a checked request, or its id (when it has one) and what is wrong.
fn parse(text: &str, app: &App) -> Result<Checked, (Option<u64>, String)> {
    let value: serde_json::Value =
        serde_json::from_str(text).map_err(|_| (None, "not JSON".to_string()))?;
    let id = value.get("id").and_then(|v| v.as_u64());
    let m: RenderMessage = serde_json::from_value(value)
        .map_err(|e| (id, format!("not a request of this protocol: {e}")))?;
    check(&m, &app.facts, &app.presets).map_err(|e| (id, e))
}

/// Makes `c` the newest request: it replaces the waiting one and cancels the running one
/// (unless both are interactive).
async fn submit(shared: &Shared, c: Checked, out: &mpsc::Sender<Message>) {
    let replaced = {
        let mut s = shared.lock();
        if let Some((interactive, cancel)) = &s.running {
            if !(*interactive && c.interactive) {
                cancel.cancel();
            }
        }
        s.pending.replace(c).map(|old| old.id)
    };
    shared.wake.notify_one();
    if let Some(id) = replaced {
        let _ = out.send(reply("cancelled", Some(id), None)).await;
    }
}

/// How coarse interactive frames are: levels above the one whose voxels are a pixel of the
/// half-size image, adapted to keep each under [`COARSE_SLOW_MS`].
#[derive(Clone, Copy, Default)]
struct Coarse {
    extra: u32,
}

enum Outcome {
    Frame(Vec<u8>, Coarse),
    Cancelled,
    Failed(String),
}

async fn worker(app: Arc<App>, shared: Arc<Shared>, out: mpsc::Sender<Message>) {
    let mut coarse = Coarse::default();
    loop {
        let job = loop {
            {
                let mut s = shared.lock();
                if s.closed {
                    if let Some(p) = s.pending.take() {
                        let _ = out.try_send(reply("cancelled", Some(p.id), None));
                    }
                    return;
                }
                if let Some(p) = s.pending.take() {
                    let cancel = CancelToken::new();
                    s.running = Some((p.interactive, cancel.clone()));
                    break (p, cancel);
                }
            }
            shared.wake.notified().await;
        };
        let (req, cancel) = job;
        let id = req.id;
        let a = app.clone();
        let outcome = tokio::task::spawn_blocking(move || render(&a, &req, &cancel, coarse))
            .await
            .unwrap_or_else(|_| Outcome::Failed("the render failed".into()));
        shared.lock().running = None;
        let m = match outcome {
            Outcome::Frame(bytes, c) => {
                coarse = c;
                Message::Binary(bytes.into())
            }
            Outcome::Cancelled => reply("cancelled", Some(id), None),
            Outcome::Failed(e) => reply("error", Some(id), Some(&e)),
        };
        if out.send(m).await.is_err() {
            return;
        }
    }
}

/// Renders and encodes one request (on a blocking thread; the renderer's pools do the work).
fn render(app: &App, req: &Checked, cancel: &CancelToken, mut coarse: Coarse) -> Outcome {
    let served = &app.stores[req.store];
    let renderer = &served.renderer;
    let mut frame = req.frame.clone();
    if req.interactive {
        frame.camera.width = frame.camera.width.div_ceil(2);
        frame.camera.height = frame.camera.height.div_ceil(2);
        let auto = FrameRequest {
            level: LevelChoice::Auto { bias: 1.0 },
            ..frame.clone()
        };
        let asked = match frame.level {
            LevelChoice::Fixed(l) => l,
            LevelChoice::Auto { .. } => 0,
        };
        let top = renderer.store().level_count() - 1;
        let base = match renderer.resolve_level(&auto) {
            Ok(l) => l,
            Err(e) => return Outcome::Failed(e.to_string()),
        };
        frame.level = LevelChoice::Fixed((base + coarse.extra).max(asked).min(top));
    }
    let (image, stats) = match renderer.render(&frame, cancel) {
        Ok(r) => r,
        Err(ExecError::Interrupted) => return Outcome::Cancelled,
        Err(e) => return Outcome::Failed(e.to_string()),
    };
    let total_ms = stats.total_s * 1e3;
    if req.interactive {
        let top = renderer.store().level_count() - 1;
        if total_ms > COARSE_SLOW_MS && stats.level < top {
            coarse.extra += 1;
        } else if total_ms < COARSE_FAST_MS {
            coarse.extra = coarse.extra.saturating_sub(1);
        }
    }
    let t = Instant::now();
    let encoded = if req.interactive {
        jpeg(&image, JPEG_QUALITY)
    } else {
        png(&image)
    };
    let bytes = match encoded {
        Ok(b) => b,
        Err(e) => return Outcome::Failed(e),
    };
    let header = FrameHeader {
        kind: "frame",
        id: req.id,
        store: req.store,
        exact: !req.interactive,
        format: if req.interactive { "jpeg" } else { "png" },
        width: image.width,
        height: image.height,
        level: stats.level,
        stats: FrameStats {
            total_ms,
            encode_ms: t.elapsed().as_secs_f64() * 1e3,
            bytes_read: stats.bytes_read,
            bricks: stats.bricks,
            bricks_read: stats.bricks_read,
            cache_hits: stats.cache_hits,
            bricks_skipped: stats.bricks_skipped,
            bytes: bytes.len(),
        },
        command: (!req.interactive).then(|| req.command.clone()),
    };
    let head = match serde_json::to_vec(&header) {
        Ok(h) => h,
        Err(e) => return Outcome::Failed(e.to_string()),
    };
    let mut msg = Vec::with_capacity(4 + head.len() + bytes.len());
    msg.extend_from_slice(&(head.len() as u32).to_le_bytes());
    msg.extend_from_slice(&head);
    msg.extend_from_slice(&bytes);
    Outcome::Frame(msg, coarse)
}
