//! Stores over HTTP through the library: `open_store` dispatches on `http://`, and the data-,
//! program-driven and conventional renders of a store (compressed or not) read over HTTP are
//! bit-identical to the renders of the same store file, with a server that adds latency and
//! fails requests now and then.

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
