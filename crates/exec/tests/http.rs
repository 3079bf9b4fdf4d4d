//! Stores over HTTP through the library: `open_store` dispatches on `http://`, and the data-,
//! program-driven and conventional renders of a store (compressed or not) read over HTTP are
//! bit-identical to the renders of the same store file — with the project's test server,
//! which adds latency and fails requests now and then, and with a real static-file server
//! (tower-http's `ServeDir` under axum), whose range replies nobody here wrote.

use std::sync::atomic::Ordering;
use std::time::Instant;

use brickcast_exec::{
    open_store, render, FrameRequest, IoOptions, Mode, RenderOptions, SessionOptions,
};
use brickcast_render::{Camera, Projection};
use brickcast_store::{Compression, Levels, VoxelType, WriteOptions};
use brickcast_testkit::http::RangeServer;
use brickcast_testkit::{Content, RawVolume};

fn options(mode: Mode, memory: Option<u64>) -> RenderOptions {
    RenderOptions {
        frame: FrameRequest {
            camera: Camera {
                projection: Projection::Orthographic,
                view: [0.3, -0.4, 1.0],
                width: 40,
                height: 32,
                ..Camera::default()
            },
            mode,
            ..FrameRequest::default()
        },
        session: SessionOptions {
            threads: 2,
            readers: 4,
            memory,
            ..SessionOptions::default()
        },
    }
}

#[test]
fn renders_over_http_equal_renders_of_the_file_in_every_mode() {
    let dir = tempfile::tempdir().unwrap();
    let vol = RawVolume::random([40, 36, 28], VoxelType::U16, Content::Shapes, 5);
    let mut files = Vec::new();
    for (name, c) in [
        ("plain.bcs", Compression::None),
        ("zstd.bcs", Compression::Zstd(3)),
    ] {
        let bytes = brickcast_testkit::store_bytes(
            name.as_ref(),
            &mut vol.source(),
            WriteOptions {
                brick: 8,
                halo: 1,
                levels: Levels::Auto,
                compression: c,
            },
        );
        std::fs::write(dir.path().join(name), &bytes).unwrap();
        files.push((format!("/{name}"), bytes));
    }
    let srv = RangeServer::start(files);
    srv.faults.latency_us.store(2_000, Ordering::SeqCst);
    let io = IoOptions::default();
    let file = dir.path().join("plain.bcs");
    let (local, _) = open_store(&file, &io).unwrap();
    for name in ["plain.bcs", "zstd.bcs"] {
        let url = srv.url(&format!("/{name}"));
        let (remote, _) = open_store(url.as_ref(), &io).unwrap();
        for mode in [Mode::Data, Mode::Program, Mode::Conventional] {
            for memory in [None, Some(64 << 10)] {
                let o = options(mode, memory);
                let (want, _) = render(&local, &o, Instant::now()).unwrap();
                // A failed request in the middle of the render is retried.
                srv.faults.fail_next.store(1, Ordering::SeqCst);
                let (got, stats) = render(&remote, &o, Instant::now()).unwrap();
                assert!(got.data == want.data, "{name} {mode:?} {memory:?}");
                assert!(stats.bricks_read > 0);
            }
        }
    }
}

#[test]
fn http_errors_name_the_url() {
    let srv = RangeServer::start(vec![]);
    let url = srv.url("/nothing.bcs");
    let err = open_store(url.as_ref(), &IoOptions::default())
        .err()
        .expect("a missing store opened");
    assert_eq!(err.to_string(), format!("{url}: HTTP 404 Not Found"));
    let err = open_store(
        url.as_ref(),
        &IoOptions {
            cold: true,
            ..IoOptions::default()
        },
    )
    .err()
    .expect("--cold over HTTP");
    assert!(err
        .to_string()
        .contains("--cold and --direct apply to local store files"));
}

#[test]
fn renders_from_a_real_static_file_server_equal_renders_of_the_file() {
    let dir = tempfile::tempdir().unwrap();
    let vol = RawVolume::random([36, 30, 26], VoxelType::U8, Content::Shapes, 9);
    for (name, c) in [
        ("plain.bcs", Compression::None),
        ("lz4.bcs", Compression::Lz4),
    ] {
        let bytes = brickcast_testkit::store_bytes(
            name.as_ref(),
            &mut vol.source(),
            WriteOptions {
                brick: 8,
                halo: 1,
                levels: Levels::Auto,
                compression: c,
            },
        );
        std::fs::write(dir.path().join(name), &bytes).unwrap();
    }
    let rt = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(2)
        .enable_all()
        .build()
        .unwrap();
    let listener = rt
        .block_on(tokio::net::TcpListener::bind("127.0.0.1:0"))
        .unwrap();
    let addr = listener.local_addr().unwrap();
    let files = tower_http::services::ServeDir::new(dir.path());
    let app = axum::Router::new().fallback_service(files);
    rt.spawn(async move { axum::serve(listener, app).await });
    let io = IoOptions::default();
    for name in ["plain.bcs", "lz4.bcs"] {
        let (local, _) = open_store(&dir.path().join(name), &io).unwrap();
        let url = format!("http://{addr}/{name}");
        let (remote, _) = open_store(url.as_ref(), &io).unwrap_or_else(|e| panic!("{url}: {e}"));
        assert_eq!(remote.header(), local.header(), "{url}");
        for mode in [Mode::Data, Mode::Program, Mode::Conventional] {
            for memory in [None, Some(32 << 10)] {
                let o = options(mode, memory);
                let (want, _) = render(&local, &o, Instant::now()).unwrap();
                let (got, stats) = render(&remote, &o, Instant::now()).unwrap();
                assert!(got.data == want.data, "{url} {mode:?} {memory:?}");
                assert!(stats.bricks_read > 0, "{url} {mode:?}");
            }
        }
    }
    // A file it does not have: the server's 404, in one line naming the URL.
    let url = format!("http://{addr}/missing.bcs");
    let err = open_store(url.as_ref(), &io)
        .err()
        .expect("a missing store opened");
    assert_eq!(err.to_string(), format!("{url}: HTTP 404 Not Found"));
    rt.shutdown_background();
}
