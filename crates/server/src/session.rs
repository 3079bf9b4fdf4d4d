//! One WebSocket client: reads its requests, keeps the newest, renders one at a time on the
//! store's renderer (through `spawn_blocking`), and sends each request's one reply.
//!
//! Newest wins: a request waiting to render is replaced by a newer one (the older is answered
//! `cancelled`); a running frame is cancelled by a newer request unless both are interactive
//! (a coarse frame takes tens of milliseconds: cancelling it for the next would leave a drag
//! without frames). With the page's limit of two requests in flight, at most one frame renders
//! and one waits per client.
//!
//! Every reply names its request: the id is read from the text (cheaply, without building a
//! tree) before the rate limit or any other check, so that a dropped or refused request is
//! answered with its own id (`null` only when the text holds none), and a client can always
//! tell which of its requests is settled.

use std::sync::{Arc, Mutex};
use std::time::Instant;

use axum::extract::ws::{CloseFrame, Message, WebSocket};
use brickcast_exec::{CancelToken, ExecError, FrameRequest, LevelChoice};
use futures_util::{SinkExt, StreamExt};
use tokio::sync::{mpsc, Notify, OwnedSemaphorePermit};

use serde::de::{Deserializer, IgnoredAny, MapAccess, Visitor};
use serde::Deserialize;

use crate::app::App;
use crate::encode::{jpeg, png};
use crate::frames::{Service, ServiceError};
use crate::protocol::{check, Checked, FrameHeader, FrameStats, RenderMessage};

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

/// Why a client's message is refused (its `error` reply, and one strike).
#[derive(Debug, thiserror::Error)]
enum Refused {
    #[error("binary messages are not part of the protocol")]
    Binary,
    /// Over the client's rate; a token is due in `retry_ms`.
    #[error("rate limit: request dropped")]
    RateLimited { retry_ms: u64 },
    #[error("not JSON")]
    NotJson,
    #[error("not a request of this protocol: {0}")]
    NotARequest(serde_json::Error),
    /// Out of range or inconsistent with the store (the check's own words).
    #[error("{0}")]
    Invalid(String),
}

impl Refused {
    fn reply(&self, id: Option<u64>) -> Message {
        let mut v = serde_json::json!({ "type": "error", "id": id, "message": self.to_string() });
        if let Refused::RateLimited { retry_ms } = self {
            v["retry_ms"] = (*retry_ms).into();
        }
        Message::Text(v.to_string().into())
    }
}

/// The `id` of a text message, read without building the message: the top level must be a
/// JSON object whose `id` is an unsigned integer; anything else (malformed JSON included) has
/// none. Other values are skipped unparsed, so this costs one scan of the (size-limited) text.
fn request_id(text: &str) -> Option<u64> {
    serde_json::from_str::<RequestId>(text).ok()?.0
}

struct RequestId(Option<u64>);

impl<'de> Deserialize<'de> for RequestId {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        d.deserialize_map(IdVisitor)
    }
}

struct IdVisitor;

impl<'de> Visitor<'de> for IdVisitor {
    type Value = RequestId;

    fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
        f.write_str("a JSON object")
    }

    fn visit_map<A: MapAccess<'de>>(self, mut map: A) -> Result<RequestId, A::Error> {
        let mut id = None;
        while let Some(key) = map.next_key::<Key>()? {
            match key {
                // The first `id` counts (a repeated one makes the request malformed anyway).
                Key::Id if id.is_none() => {
                    id = Some(map.next_value::<serde_json::Value>()?.as_u64());
                }
                _ => {
                    map.next_value::<IgnoredAny>()?;
                }
            }
        }
        Ok(RequestId(id.flatten()))
    }
}

/// A key of the top-level object: `id` or another.
enum Key {
    Id,
    Other,
}

impl<'de> Deserialize<'de> for Key {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct K;
        impl Visitor<'_> for K {
            type Value = Key;
            fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
                f.write_str("a key")
            }
            fn visit_str<E: serde::de::Error>(self, s: &str) -> Result<Key, E> {
                Ok(if s == "id" { Key::Id } else { Key::Other })
            }
        }
        d.deserialize_identifier(K)
    }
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
    /// Takes a token, or says in how many milliseconds one is due.
    fn take(&mut self) -> Result<(), u64> {
        let now = Instant::now();
        self.level =
            (self.level + now.duration_since(self.at).as_secs_f64() * self.rate).min(self.burst);
        self.at = now;
        if self.level >= 1.0 {
            self.level -= 1.0;
            Ok(())
        } else {
            let due = (1.0 - self.level) / self.rate * 1e3;
            // At least 1 ms; a (hypothetical) zero rate reports an hour rather than infinity.
            Err(due.ceil().clamp(1.0, 3.6e6) as u64)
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
            Some(Ok(Message::Binary(_))) => Some((None, Refused::Binary)),
            Some(Ok(Message::Text(text))) => {
                // The id first, so that whatever happens next the reply carries it.
                let id = request_id(&text);
                match bucket.take() {
                    Err(retry_ms) => Some((id, Refused::RateLimited { retry_ms })),
                    Ok(()) => match parse(&text, &app) {
                        Ok(c) => {
                            submit(&shared, c, &out).await;
                            None
                        }
                        Err(why) => Some((id, why)),
                    },
                }
            }
        };
        if let Some((id, why)) = problem {
            // A request dropped at the rate limit is well-formed: it is answered (with its id
            // and when to retry) but is no strike, so a page that sends too fast for a moment
            // is slowed down, not disconnected. Each costs the server one scan of at most
            // `max_message` bytes.
            if !matches!(why, Refused::RateLimited { .. }) {
                strikes += 1;
            }
            if strikes > limits.max_strikes {
                let _ = out.send(close(1008, "too many bad messages")).await;
                break;
            }
            let _ = out.send(why.reply(id)).await;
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

/// A text message as a checked request, or what is wrong with it.
fn parse(text: &str, app: &App) -> Result<Checked, Refused> {
    let value: serde_json::Value = serde_json::from_str(text).map_err(|_| Refused::NotJson)?;
    let m: RenderMessage = serde_json::from_value(value).map_err(Refused::NotARequest)?;
    check(&m, &app.facts, &app.presets).map_err(Refused::Invalid)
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
    let rendered = match &app.service {
        None => renderer.render(&frame, cancel).map_err(|e| match e {
            ExecError::Interrupted => ServiceError::Cancelled,
            e => ServiceError::Failed(e.to_string()),
        }),
        // The same frame in the request layer's terms (`spec.build()` gives `frame`).
        Some(Service(service)) => {
            let mut spec = req.spec.clone();
            spec.size = [frame.camera.width, frame.camera.height];
            if let LevelChoice::Fixed(l) = frame.level {
                (spec.level, spec.lod) = (Some(l), None);
            }
            service.render(req.store, &spec, cancel)
        }
    };
    let (image, stats) = match rendered {
        Ok(r) => r,
        Err(ServiceError::Cancelled) => return Outcome::Cancelled,
        Err(ServiceError::Failed(e)) => return Outcome::Failed(e),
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_id_is_read_from_any_object_and_from_nothing_else() {
        assert_eq!(
            request_id(r#"{"type":"render","id":17,"x":[1,{"id":3}]}"#),
            Some(17)
        );
        assert_eq!(request_id(r#"{"camera":{"id":4},"id":5}"#), Some(5));
        // An id is found even when the rest is not a request (or has unparsed numbers).
        assert_eq!(request_id(r#"{"id":9,"zoom":1e999,"bogus":true}"#), Some(9));
        assert_eq!(request_id(r#"{"\u0069d":6}"#), Some(6));
        // The first of repeated ids.
        assert_eq!(request_id(r#"{"id":1,"id":2}"#), Some(1));
        for none in [
            "",
            "garbage",
            "{}",
            "[1,2,3]",
            "[17]",
            "17",
            "null",
            r#"{"id":-1}"#,
            r#"{"id":1.5}"#,
            r#"{"id":"7"}"#,
            r#"{"id":null}"#,
            r#"{"id":7"#,
            r#"{"id":7} trailing"#,
            r#"{"x":1}"#,
        ] {
            assert_eq!(request_id(none), None, "{none}");
        }
        // Deep nesting is an error, not a stack overflow.
        assert_eq!(request_id(&"{\"id\":".repeat(2000)), None);
        assert_eq!(
            request_id(&("{\"a\":".repeat(5000) + "1" + &"}".repeat(5000))),
            None
        );
        let deep = format!(
            r#"{{"id":3,"a":{}1{}}}"#,
            "[".repeat(5000),
            "]".repeat(5000)
        );
        assert_eq!(request_id(&deep), Some(3));
    }

    #[test]
    fn a_rate_limited_reply_says_when_to_retry() {
        let mut b = Bucket {
            level: 1.0,
            rate: 4.0,
            burst: 1.0,
            at: Instant::now(),
        };
        assert_eq!(b.take(), Ok(()));
        let due = b.take().unwrap_err();
        assert!((1..=250).contains(&due), "{due}");
        let Message::Text(t) = (Refused::RateLimited { retry_ms: due }).reply(Some(8)) else {
            panic!()
        };
        let v: serde_json::Value = serde_json::from_str(t.as_str()).unwrap();
        assert_eq!(v["id"], 8);
        assert_eq!(v["retry_ms"], due);
        assert!(v["message"].as_str().unwrap().starts_with("rate limit"));
    }
}
