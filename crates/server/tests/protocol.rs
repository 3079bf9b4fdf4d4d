//! The viewer's protocol through a real socket (tokio-tungstenite as the client): the token
//! on every request, hostile and malformed messages, cancellation under a flood, several
//! clients at once, limits, and shutdown.

use std::path::PathBuf;
use std::sync::atomic::AtomicBool;
use std::time::Duration;

use brickcast_exec::{CancelToken, Renderer, SessionOptions};
use brickcast_server::{
    check, presets, Limits, RenderMessage, ServeOptions, Server, StoreFacts, Token,
};
use brickcast_store::{write_store_file, Phantom, Store, VoxelType, WriteOptions};
use futures_util::{SinkExt, StreamExt};
use tokio::io::{AsyncReadExt, AsyncWriteExt};
use tokio_tungstenite::tungstenite::{self, Message};

const TOKEN: &str = "0123456789abcdef0123456789abcdef";
type Ws =
    tokio_tungstenite::WebSocketStream<tokio_tungstenite::MaybeTlsStream<tokio::net::TcpStream>>;

fn make_store(dir: &std::path::Path, name: &str, dims: [u64; 3], halo: u32) -> PathBuf {
    let path = dir.join(name);
    write_store_file(
        &path,
        &mut Phantom::new(dims, VoxelType::U16, 5),
        WriteOptions {
            brick: 16,
            halo,
            ..WriteOptions::default()
        },
        &mut |_, _| {},
        &AtomicBool::new(false),
    )
    .unwrap();
    path
}

async fn start(stores: Vec<PathBuf>, limits: Limits) -> Server {
    Server::start(ServeOptions {
        stores,
        limits,
        token: Some(Token::from_hex(TOKEN)),
        session: SessionOptions {
            threads: 2,
            ..SessionOptions::default()
        },
        ..ServeOptions::default()
    })
    .await
    .unwrap()
}

/// The status code and body of a plain GET.
async fn get(server: &Server, path: &str) -> (u16, String) {
    let mut s = tokio::net::TcpStream::connect(server.addr()).await.unwrap();
    let req = format!(
        "GET {path} HTTP/1.1\r\nHost: {}\r\nConnection: close\r\n\r\n",
        server.addr()
    );
    s.write_all(req.as_bytes()).await.unwrap();
    let mut text = String::new();
    s.read_to_string(&mut text).await.unwrap();
    let code = text[9..12].parse().unwrap();
    let body = text
        .split_once("\r\n\r\n")
        .map(|x| x.1.to_string())
        .unwrap_or_default();
    (code, body)
}

async fn connect(server: &Server) -> Ws {
    let url = format!("ws://{}/ws?token={TOKEN}", server.addr());
    let (mut ws, _) = tokio_tungstenite::connect_async(url).await.unwrap();
    let hello = next_text(&mut ws).await;
    assert_eq!(hello["type"], "hello");
    ws
}

async fn next(ws: &mut Ws) -> Message {
    loop {
        let m = tokio::time::timeout(Duration::from_secs(20), ws.next())
            .await
            .expect("a reply within 20 s")
            .expect("the connection is open")
            .expect("no protocol error");
        if !matches!(m, Message::Ping(_) | Message::Pong(_)) {
            return m;
        }
    }
}

async fn next_text(ws: &mut Ws) -> serde_json::Value {
    match next(ws).await {
        Message::Text(t) => serde_json::from_str(t.as_str()).unwrap(),
        m => panic!("expected text, got {m:?}"),
    }
}

/// A reply: a frame's header and image, or a text reply.
enum Reply {
    Frame(serde_json::Value, Vec<u8>),
    Text(serde_json::Value),
}

async fn reply(ws: &mut Ws) -> Reply {
    match next(ws).await {
        Message::Text(t) => Reply::Text(serde_json::from_str(t.as_str()).unwrap()),
        Message::Binary(b) => {
            let n = u32::from_le_bytes(b[..4].try_into().unwrap()) as usize;
            let head = serde_json::from_slice(&b[4..4 + n]).unwrap();
            Reply::Frame(head, b[4 + n..].to_vec())
        }
        m => panic!("unexpected {m:?}"),
    }
}

fn request(id: u64, interactive: bool, zoom: f64) -> String {
    serde_json::json!({
        "type": "render", "id": id, "store": 0, "interactive": interactive,
        "camera": {"view": [0.3, 0.5, 1.0], "up": [0, 1, 0], "width": 64, "height": 64,
                   "zoom": zoom, "step": 1},
        "tf": {"preset": "bone", "range": [0, 4095], "opacity": 0.8},
        "compositing": "ea", "shading": false, "level": 0,
    })
    .to_string()
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn every_request_needs_the_token() {
    let dir = tempfile::tempdir().unwrap();
    let server = start(
        vec![make_store(dir.path(), "a.bcs", [40, 40, 40], 1)],
        Limits::default(),
    )
    .await;
    for path in ["/", "/app.js", "/style.css", "/ws", "/nothing"] {
        assert_eq!(get(&server, path).await, (401, String::new()), "{path}");
        let wrong = format!("{path}?token=0123456789abcdef0123456789abcdee");
        assert_eq!(get(&server, &wrong).await, (403, String::new()), "{path}");
        let short = format!("{path}?token=0123");
        assert_eq!(get(&server, &short).await.0, 403, "{path}");
    }
    let (code, body) = get(&server, &format!("/?token={TOKEN}")).await;
    assert_eq!(code, 200);
    assert!(body.contains(&format!("app.js?token={TOKEN}")), "{body}");
    assert_eq!(get(&server, &format!("/app.js?token={TOKEN}")).await.0, 200);
    // No path reaches the file system: unknown paths are 404 even with the token.
    for p in ["/../../etc/passwd", "/a.bcs", "/assets/app.js"] {
        assert_eq!(
            get(&server, &format!("{p}?token={TOKEN}")).await.0,
            404,
            "{p}"
        );
    }
    // The WebSocket upgrade is refused likewise.
    for (q, code) in [("", 401), ("?token=ffffffffffffffffffffffffffffffff", 403)] {
        let url = format!("ws://{}/ws{q}", server.addr());
        match tokio_tungstenite::connect_async(url).await {
            Err(tungstenite::Error::Http(r)) => assert_eq!(r.status().as_u16(), code),
            other => panic!("expected HTTP {code}, got {:?}", other.map(|_| ())),
        }
    }
    server.shutdown(Duration::from_secs(5)).await.unwrap();
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn frames_are_the_renderers_exact_png_and_coarse_jpeg() {
    let dir = tempfile::tempdir().unwrap();
    let path = make_store(dir.path(), "a.bcs", [40, 40, 40], 1);
    let server = start(vec![path.clone()], Limits::default()).await;
    let mut ws = connect(&server).await;
    ws.send(Message::text(request(1, false, 1.25)))
        .await
        .unwrap();
    let Reply::Frame(head, png) = reply(&mut ws).await else {
        panic!("no frame")
    };
    assert_eq!(
        (head["id"].as_u64(), head["exact"].as_bool()),
        (Some(1), Some(true))
    );
    assert_eq!(head["format"], "png");
    let command = head["command"].as_str().unwrap();
    assert!(
        command.contains("--zoom 1.25") && command.contains("cat > brickcast-view.tf"),
        "{command}"
    );
    // The same request through a renderer of its own gives the same PNG, byte for byte.
    let m: RenderMessage = serde_json::from_str(&request(1, false, 1.25)).unwrap();
    let store = Store::open(&path).unwrap();
    let facts = [StoreFacts {
        path: path.display().to_string(),
        levels: store.level_count(),
        halo: 1,
        channels: 1,
    }];
    let c = check(&m, &facts, &presets(&[]).unwrap()).unwrap();
    let r = Renderer::new(store, SessionOptions::default()).unwrap();
    let (image, _) = r.render(&c.frame, &CancelToken::new()).unwrap();
    assert_eq!(png, brickcast_server::png(&image).unwrap());
    // An interactive frame: half the size, a coarser level, JPEG.
    ws.send(Message::text(request(2, true, 1.25)))
        .await
        .unwrap();
    let Reply::Frame(head, jpeg) = reply(&mut ws).await else {
        panic!("no frame")
    };
    assert_eq!(
        (head["width"].as_u64(), head["exact"].as_bool()),
        (Some(32), Some(false))
    );
    assert!(head["level"].as_u64().unwrap() >= 1, "{head}");
    assert_eq!(&jpeg[..2], &[0xff, 0xd8]);
    assert!(head.get("command").is_none());
    server.shutdown(Duration::from_secs(5)).await.unwrap();
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn malformed_and_hostile_messages_get_errors_and_the_server_keeps_serving() {
    let dir = tempfile::tempdir().unwrap();
    let server = start(
        vec![make_store(dir.path(), "a.bcs", [40, 40, 40], 1)],
        Limits::default(),
    )
    .await;
    let mut ws = connect(&server).await;
    let good = request(9, false, 1.0);
    let hostile = [
        ("garbage".to_string(), None),
        ("{}".to_string(), None),
        ("[1,2,3]".to_string(), None),
        (good.replace("\"store\":0", "\"store\":1"), Some(9)),
        (good.replace("\"store\":0", "\"store\":-1"), Some(9)),
        (good.replace("\"bone\"", "\"/etc/passwd\""), Some(9)),
        (good.replace("\"width\":64", "\"width\":1000000"), Some(9)),
        (good.replace("\"zoom\":1.0", "\"zoom\":1e999"), Some(9)),
        (good.replace("\"level\":0", "\"level\":99"), Some(9)),
        (
            good.replace("\"shading\":false", "\"shading\":true"),
            Some(9),
        ),
        (good.replace("\"step\":1", "\"step\":1e-9"), Some(9)),
        (
            good.replace("\"type\":\"render\"", "\"type\":\"exec\""),
            Some(9),
        ),
        (
            good.replace("\"level\":0", "\"level\":0,\"store_path\":\"/\""),
            Some(9),
        ),
        ("{\"id\":".repeat(2000), None),
    ];
    for (text, id) in &hostile {
        ws.send(Message::text(text.clone())).await.unwrap();
        let Reply::Text(v) = reply(&mut ws).await else {
            panic!("a frame for {text}")
        };
        assert_eq!(v["type"], "error", "{text}");
        assert_eq!(v["id"].as_u64(), *id, "{text}");
        assert!(!v["message"].as_str().unwrap().is_empty());
    }
    ws.send(Message::binary(vec![0u8; 100])).await.unwrap();
    let Reply::Text(v) = reply(&mut ws).await else {
        panic!()
    };
    assert_eq!(v["type"], "error");
    // Still serving this client …
    ws.send(Message::text(good.clone())).await.unwrap();
    assert!(matches!(reply(&mut ws).await, Reply::Frame(..)));
    // … and a message above the size limit closes only its own connection.
    let mut other = connect(&server).await;
    ws.send(Message::text("x".repeat(64 << 10))).await.ok();
    let closed = tokio::time::timeout(Duration::from_secs(10), async {
        loop {
            match ws.next().await {
                None | Some(Err(_)) | Some(Ok(Message::Close(_))) => break,
                _ => {}
            }
        }
    });
    closed
        .await
        .expect("the oversized message closes the connection");
    other.send(Message::text(good)).await.unwrap();
    assert!(matches!(reply(&mut other).await, Reply::Frame(..)));
    server.shutdown(Duration::from_secs(5)).await.unwrap();
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn too_many_bad_messages_close_the_connection_with_1008() {
    let dir = tempfile::tempdir().unwrap();
    let limits = Limits {
        max_strikes: 5,
        ..Limits::default()
    };
    let server = start(
        vec![make_store(dir.path(), "a.bcs", [24, 24, 24], 1)],
        limits,
    )
    .await;
    let mut ws = connect(&server).await;
    for _ in 0..6 {
        ws.send(Message::text("nope")).await.unwrap();
    }
    let mut errors = 0;
    loop {
        match next(&mut ws).await {
            Message::Text(_) => errors += 1,
            Message::Close(Some(f)) => {
                assert_eq!(u16::from(f.code), 1008);
                break;
            }
            m => panic!("unexpected {m:?}"),
        }
    }
    assert_eq!(errors, 5);
    server.shutdown(Duration::from_secs(5)).await.unwrap();
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_flood_of_requests_is_cancelled_down_to_the_newest() {
    let dir = tempfile::tempdir().unwrap();
    let server = start(
        vec![make_store(dir.path(), "big.bcs", [96, 96, 96], 1)],
        Limits::default(),
    )
    .await;
    let mut ws = connect(&server).await;
    let n = 60u64;
    for id in 1..=n {
        let mut r: serde_json::Value =
            serde_json::from_str(&request(id, false, 1.0 + id as f64 * 0.01)).unwrap();
        r["camera"]["width"] = 256.into();
        r["camera"]["height"] = 256.into();
        ws.send(Message::text(r.to_string())).await.unwrap();
    }
    let (mut frames, mut cancelled) = (Vec::new(), 0);
    let mut seen = std::collections::HashSet::new();
    while seen.len() < n as usize {
        match reply(&mut ws).await {
            Reply::Frame(h, _) => {
                let id = h["id"].as_u64().unwrap();
                assert!(seen.insert(id));
                frames.push(id);
            }
            Reply::Text(v) => {
                assert_eq!(v["type"], "cancelled", "{v}");
                assert!(seen.insert(v["id"].as_u64().unwrap()));
                cancelled += 1;
            }
        }
    }
    // Every request got exactly one reply, the newest is rendered, and most were cancelled.
    assert_eq!(frames.len() + cancelled, n as usize);
    assert_eq!(frames.last(), Some(&n));
    assert!(
        frames.len() <= n as usize / 2,
        "{} frames of {n}",
        frames.len()
    );
    server.shutdown(Duration::from_secs(5)).await.unwrap();
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_rate_is_limited_per_client() {
    let dir = tempfile::tempdir().unwrap();
    let limits = Limits {
        rate: 1.0,
        burst: 3.0,
        ..Limits::default()
    };
    let server = start(
        vec![make_store(dir.path(), "a.bcs", [24, 24, 24], 1)],
        limits,
    )
    .await;
    let mut ws = connect(&server).await;
    for id in 1..=8 {
        ws.send(Message::text(request(id, true, 1.0)))
            .await
            .unwrap();
    }
    let (mut limited, mut answered) = (0, 0);
    while answered + limited < 8 {
        match reply(&mut ws).await {
            Reply::Text(v)
                if v["message"]
                    .as_str()
                    .is_some_and(|m| m.starts_with("rate limit")) =>
            {
                limited += 1
            }
            _ => answered += 1,
        }
    }
    assert_eq!((answered, limited), (3, 5));
    server.shutdown(Duration::from_secs(5)).await.unwrap();
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn several_clients_share_the_renderers_and_extra_clients_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    let stores = vec![
        make_store(dir.path(), "a.bcs", [40, 40, 40], 1),
        make_store(dir.path(), "b.bcs", [32, 48, 24], 2),
    ];
    let limits = Limits {
        max_clients: 4,
        ..Limits::default()
    };
    let server = start(stores, limits).await;
    let mut clients = Vec::new();
    for _ in 0..4 {
        clients.push(connect(&server).await);
    }
    let url = format!("ws://{}/ws?token={TOKEN}", server.addr());
    match tokio_tungstenite::connect_async(url).await {
        Err(tungstenite::Error::Http(r)) => assert_eq!(r.status().as_u16(), 503),
        other => panic!("a fifth client was let in: {:?}", other.map(|_| ())),
    }
    let tasks: Vec<_> = clients
        .into_iter()
        .enumerate()
        .map(|(i, mut ws)| {
            tokio::spawn(async move {
                let store = i % 2;
                for id in 1..=3u64 {
                    let mut r: serde_json::Value =
                        serde_json::from_str(&request(id, id < 3, 1.0 + i as f64)).unwrap();
                    r["store"] = store.into();
                    if store == 1 {
                        r["shading"] = true.into();
                    }
                    ws.send(Message::text(r.to_string())).await.unwrap();
                    let Reply::Frame(h, _) = reply(&mut ws).await else {
                        panic!("client {i}: no frame")
                    };
                    assert_eq!(
                        (h["id"].as_u64(), h["store"].as_u64()),
                        (Some(id), Some(store as u64))
                    );
                }
                ws
            })
        })
        .collect();
    for t in tasks {
        t.await.unwrap();
    }
    server.shutdown(Duration::from_secs(5)).await.unwrap();
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn shutdown_closes_every_client_with_1001_and_stops_listening() {
    let dir = tempfile::tempdir().unwrap();
    let server = start(
        vec![make_store(dir.path(), "a.bcs", [96, 96, 96], 1)],
        Limits::default(),
    )
    .await;
    let addr = server.addr();
    let mut a = connect(&server).await;
    let mut b = connect(&server).await;
    // A frame renders while the server goes down.
    let mut r: serde_json::Value = serde_json::from_str(&request(1, false, 1.0)).unwrap();
    r["camera"]["width"] = 512.into();
    r["camera"]["height"] = 512.into();
    a.send(Message::text(r.to_string())).await.unwrap();
    let started = std::time::Instant::now();
    server.shutdown(Duration::from_secs(5)).await.unwrap();
    assert!(started.elapsed() < Duration::from_secs(5));
    for ws in [&mut a, &mut b] {
        let code = loop {
            match ws.next().await {
                Some(Ok(Message::Close(Some(f)))) => break u16::from(f.code),
                Some(Ok(_)) => {}
                other => panic!("no close frame: {other:?}"),
            }
        };
        assert_eq!(code, 1001);
    }
    assert!(tokio::net::TcpStream::connect(addr).await.is_err());
}

/// A request for an exact frame of `level`.
fn level_request(id: u64, level: u32) -> String {
    request(id, false, 1.0).replace("\"level\":0", &format!("\"level\":{level}"))
}

/// A store file changed in place (same inode) while the server has it open — truncated, or
/// rewritten with other bytes — never takes the server down (it reads with `pread` unless
/// `--mmap`): the next frame that needs its bricks is either exact or a one-line error with
/// the request's id, and the server goes on serving.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_store_changed_in_place_gives_exact_frames_or_errors_and_the_server_stays_up() {
    let dir = tempfile::tempdir().unwrap();
    let other = make_store(dir.path(), "other.bcs", [56, 40, 24], 1);
    let other_bytes = std::fs::read(&other).unwrap();
    let pristine = make_store(dir.path(), "pristine.bcs", [48, 48, 40], 1);
    let pristine_bytes = std::fs::read(&pristine).unwrap();
    // The exact frame of level 0, from a renderer of its own on an untouched copy.
    let want = {
        let store = Store::open(&pristine).unwrap();
        let facts = [StoreFacts {
            path: pristine.display().to_string(),
            levels: store.level_count(),
            halo: 1,
            channels: 1,
        }];
        let m: RenderMessage = serde_json::from_str(&level_request(1, 0)).unwrap();
        let c = check(&m, &facts, &presets(&[]).unwrap()).unwrap();
        let r = Renderer::new(store, SessionOptions::default()).unwrap();
        brickcast_server::png(&r.render(&c.frame, &CancelToken::new()).unwrap().0).unwrap()
    };
    let coarsest = Store::open(&pristine).unwrap().level_count() - 1;
    assert!(coarsest >= 1);
    let mut flipped = pristine_bytes.clone();
    let mid = flipped.len() / 2;
    for b in &mut flipped[mid..mid + 4096] {
        *b ^= 0x5a;
    }
    let cases: Vec<(&str, Vec<u8>)> = vec![
        (
            "truncated to half",
            pristine_bytes[..pristine_bytes.len() / 2].to_vec(),
        ),
        ("truncated to nothing", Vec::new()),
        ("rewritten with another store", other_bytes),
        ("bricks overwritten", flipped),
        ("rewritten with the same bytes", pristine_bytes.clone()),
    ];
    let (mut exact, mut refused) = (0, 0);
    for (case, bytes) in cases {
        let path = dir.path().join("served.bcs");
        std::fs::write(&path, &pristine_bytes).unwrap();
        let server = start(vec![path.clone()], Limits::default()).await;
        let mut ws = connect(&server).await;
        // Only the coarsest level's bricks are read (and cached) before the change.
        ws.send(Message::text(level_request(1, coarsest)))
            .await
            .unwrap();
        let Reply::Frame(..) = reply(&mut ws).await else {
            panic!("{case}: no first frame")
        };
        {
            use std::io::{Seek, SeekFrom, Write};
            // The same file, changed in place: not a new file renamed over it.
            let mut f = std::fs::OpenOptions::new().write(true).open(&path).unwrap();
            f.set_len(0).unwrap();
            f.seek(SeekFrom::Start(0)).unwrap();
            f.write_all(&bytes).unwrap();
            f.sync_all().unwrap();
        }
        // Level 0 needs bricks the server has never read: exact, or one line with the id.
        for id in [2, 3] {
            ws.send(Message::text(level_request(id, 0))).await.unwrap();
            match reply(&mut ws).await {
                Reply::Frame(head, png) => {
                    assert_eq!(head["id"].as_u64(), Some(id), "{case}");
                    assert!(png == want, "{case}: a frame that is not the exact image");
                    exact += 1;
                }
                Reply::Text(v) => {
                    assert_eq!(
                        (v["type"].as_str(), v["id"].as_u64()),
                        (Some("error"), Some(id))
                    );
                    let msg = v["message"].as_str().unwrap();
                    assert!(
                        !msg.contains('\n') && msg.contains("served.bcs"),
                        "{case}: {msg}"
                    );
                    refused += 1;
                }
            }
        }
        // The server is up: the cached level still renders, and a new client connects.
        ws.send(Message::text(level_request(4, coarsest)))
            .await
            .unwrap();
        assert!(
            matches!(reply(&mut ws).await, Reply::Frame(..)),
            "{case}: the cached level no longer renders"
        );
        let mut again = connect(&server).await;
        again
            .send(Message::text(level_request(5, coarsest)))
            .await
            .unwrap();
        assert!(
            matches!(reply(&mut again).await, Reply::Frame(..)),
            "{case}"
        );
        server.shutdown(Duration::from_secs(5)).await.unwrap();
    }
    // Both outcomes occur: the same bytes give the exact frame, changed ones an error.
    assert!(
        exact >= 2 && refused >= 2,
        "exact {exact}, refused {refused}"
    );
}

/// An OME-Zarr image is served in place: the hello lists it with its own levels, and its
/// exact frames are the PNGs of the store it was exported from (the range is given, as an
/// image without an index has the coarsest level's range by default).
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn an_ome_zarr_image_is_served_in_place() {
    use brickcast_formats::export::{export_store, ExportCodec, ExportOptions};
    let dir = tempfile::tempdir().unwrap();
    let path = make_store(dir.path(), "a.bcs", [40, 36, 30], 2);
    let zarr = dir.path().join("a.ome.zarr");
    export_store(
        &Store::open(&path).unwrap(),
        &zarr,
        ExportOptions {
            codec: ExportCodec::Zstd(3),
            chunk: Some(16),
        },
        &mut |_, _| {},
        &AtomicBool::new(false),
    )
    .unwrap();
    let both = start(vec![path.clone(), zarr.clone()], Limits::default()).await;
    let url = format!("ws://{}/ws?token={TOKEN}", both.addr());
    let (mut ws, _) = tokio_tungstenite::connect_async(url).await.unwrap();
    let hello = next_text(&mut ws).await;
    let stores = hello["stores"].as_array().expect("stores listed");
    assert_eq!(stores.len(), 2, "{hello}");
    assert_eq!(stores[0]["levels"], stores[1]["levels"], "{hello}");
    // Every store announces its automatic range (what the sliders start at), inside the
    // histogram's range, with its preset.
    for s in stores {
        let (a, h) = (&s["auto_range"], &s["histogram_range"]);
        let (lo, hi) = (a[0].as_f64().unwrap(), a[1].as_f64().unwrap());
        assert!(lo < hi && lo >= h[0].as_f64().unwrap(), "{s}");
        assert!(
            s["auto_preset"].is_string() && s["auto_reason"].is_string(),
            "{s}"
        );
    }
    let mut pngs = Vec::new();
    for store in 0..2 {
        let mut m: serde_json::Value =
            serde_json::from_str(&request(1 + store, false, 1.0)).unwrap();
        m["store"] = store.into();
        ws.send(Message::text(m.to_string())).await.unwrap();
        let Reply::Frame(head, png) = reply(&mut ws).await else {
            panic!("no frame")
        };
        assert_eq!(head["exact"].as_bool(), Some(true), "{head}");
        pngs.push(png);
    }
    assert_eq!(pngs[0], pngs[1], "the image in place renders as its store");
    both.shutdown(Duration::from_secs(5)).await.unwrap();
}
