//! OME-Zarr rendered in place over HTTP (`ZarrBricks::open_url`), served by the test range
//! server from a directory: every brick equals the local image's, chunks missing on the
//! server (404) are the fill value, sharded inner chunks come by byte range, concurrent
//! readers share one chunk cache, and failures (a 500 after the retries, a server without
//! ranges) are one line naming the URL.

mod in_place_common;

use std::path::Path;
use std::sync::atomic::Ordering;
use std::sync::Arc;
use std::time::Duration;

use brickcast_formats::{InPlaceOptions, ZarrBricks};
use brickcast_store::http::HttpOptions;
use brickcast_store::{BrickSource, Store};
use brickcast_testkit::http::RangeServer;
use brickcast_testkit::one_line_error;
use in_place_common::*;

fn http() -> HttpOptions {
    HttpOptions {
        timeout: Duration::from_secs(10),
        retries: 2,
        backoff: Duration::from_millis(1),
        connections: 8,
    }
}

fn store_of(b: ZarrBricks) -> (Store<Box<dyn brickcast_store::Storage>>, Arc<ZarrBricks>) {
    let b = Arc::new(b);
    let mut layout = b.layout();
    layout.value_range = [-1e5, 1e5];
    (Store::from_source(layout, b.clone()).unwrap(), b)
}

/// Every brick of every level of the image at `url` equals the local one's at `path`.
fn same_as_local(path: &Path, url: &str, o: &InPlaceOptions) {
    let (local, _) = store_of(ZarrBricks::open(path, o).unwrap());
    let remote_bricks = ZarrBricks::open_url(url, o, http()).unwrap_or_else(|e| panic!("{e}"));
    let (ll, rl) = (
        ZarrBricks::open(path, o).unwrap().layout(),
        remote_bricks.layout(),
    );
    assert_eq!(rl.voxel_type, ll.voxel_type, "{url}");
    assert_eq!(rl.levels, ll.levels, "{url}");
    assert_eq!(rl.origin, ll.origin, "{url}");
    assert_eq!(rl.name, Path::new(url.trim_end_matches('/')));
    assert_eq!(
        remote_bricks.fingerprint(),
        ZarrBricks::open(path, o).unwrap().fingerprint()
    );
    assert_eq!(remote_bricks.content_stamp(), None);
    let (remote, b) = store_of(remote_bricks);
    for l in 0..local.level_count() {
        let (a, r) = (local.level(l).unwrap(), remote.level(l).unwrap());
        for i in 0..a.header().brick_count {
            let (x, y) = (a.read_brick(i).unwrap(), r.read_brick(i).unwrap());
            assert!(bits(&x) == bits(&y), "{url}: level {l} brick {i}");
        }
    }
    assert!(b.bytes_fetched() > 0);
}

#[test]
fn bricks_over_http_equal_the_local_images() {
    let d = tempfile::tempdir().unwrap();
    let server = RangeServer::serve_dir(d.path().to_path_buf(), "127.0.0.1:0");
    for c in chunkings() {
        for ty in [Ty::U16, Ty::F16] {
            let root = image_v3(d.path(), ty, &c);
            let name = root.file_name().unwrap().to_string_lossy().to_string();
            same_as_local(&root, &server.url(&format!("/{name}")), &opts(8, 1));
        }
    }
    let root = image_v2(d.path(), Ty::I8, [5, 11, 16]);
    same_as_local(&root, &server.url("/v2-I8.ome.zarr/"), &opts(16, 2));
    // A pyramid: every level.
    let root = d.path().join("pyramid.ome.zarr");
    write_group_v3(&root, multiscales(3, [1.0, 1.0, 2.0], None));
    for l in 0..3u32 {
        let dims = DIMS.map(|n| n.div_ceil(1 << l));
        let v = volume(Ty::U8, dims, u64::from(l));
        write_v3(&root, &format!("/{l}"), Ty::U8, dims, v, &chunkings()[0]);
    }
    same_as_local(&root, &server.url("/pyramid.ome.zarr"), &opts(8, 2));
}

#[test]
fn a_chunk_the_server_does_not_have_is_the_fill_value() {
    let d = tempfile::tempdir().unwrap();
    let server = RangeServer::serve_dir(d.path().to_path_buf(), "127.0.0.1:0");
    let c = Chunking {
        name: "gone",
        chunk: vec![8, 8, 8],
        inner: None,
        missing: vec!["c/0/0/0"],
        outer_crc: false,
    };
    image_v3(d.path(), Ty::U16, &c);
    let b = ZarrBricks::open_url(&server.url("/gone-U16.ome.zarr"), &opts(8, 1), http()).unwrap();
    let (store, _) = store_of(b);
    let brick = store.read_brick(0).unwrap();
    let fill = f64::from(u16::from_ne_bytes([7, 7]));
    // The padded box's voxels 0..8 on every axis lie in the missing chunk.
    let [px, py, _] = brick.bbox().padded;
    for z in 0..9 {
        for y in 0..9 {
            for x in 0..9 {
                let i = ((z * py + y) * px + x) as usize;
                assert_eq!(brick.data().get(i), fill, "voxel {x},{y},{z}");
            }
        }
    }
}

#[test]
fn concurrent_readers_over_http_decode_each_inner_chunk_once() {
    let d = tempfile::tempdir().unwrap();
    let server = RangeServer::serve_dir(d.path().to_path_buf(), "127.0.0.1:0");
    server.faults.latency_us.store(300, Ordering::Relaxed);
    let c = &chunkings()[3];
    let root = image_v3(d.path(), Ty::U16, c);
    let (local, _) = store_of(ZarrBricks::open(&root, &opts(8, 1)).unwrap());
    let b = ZarrBricks::open_url(&server.url("/sharded-U16.ome.zarr"), &opts(8, 1), http());
    let (store, b) = store_of(b.unwrap());
    let n = store.header().brick_count;
    std::thread::scope(|s| {
        for t in 0..4u64 {
            let (store, local) = (&store, &local);
            s.spawn(move || {
                for k in 0..n {
                    let i = (k + t * 5) % n;
                    let got = bits(&store.read_brick(i).unwrap());
                    assert!(got == bits(&local.read_brick(i).unwrap()), "brick {i}");
                }
            });
        }
    });
    let inner = c.inner.as_ref().unwrap();
    let units: u64 = (0..3)
        .map(|a| [DIMS[2], DIMS[1], DIMS[0]][a].div_ceil(inner[a]))
        .product();
    assert_eq!(b.chunks_decoded(), units);
    assert!(server.counters.max_in_flight.load(Ordering::SeqCst) > 1);
}

#[test]
fn server_failures_are_one_line_naming_the_url() {
    let d = tempfile::tempdir().unwrap();
    let server = RangeServer::serve_dir(d.path().to_path_buf(), "127.0.0.1:0");
    image_v3(d.path(), Ty::U8, &chunkings()[0]);
    image_v3(d.path(), Ty::U8, &chunkings()[3]);
    let url = server.url("/cubes-U8.ome.zarr");
    let b = ZarrBricks::open_url(&url, &opts(8, 1), http()).unwrap();
    let (store, _) = store_of(b);
    // A few 503s are retried away.
    server.faults.fail_next.store(2, Ordering::SeqCst);
    store.read_brick(0).unwrap();
    // A 500 on every try: one line naming the image, the chunk and its URL.
    server.faults.status.store(500, Ordering::SeqCst);
    let e = one_line_error(store.read_brick(5), Path::new(&url), "HTTP 500");
    assert!(e.contains("chunk c/0/") && e.contains("(3 tries)"), "{e}");
    assert!(e.contains(&format!("{url}/0/c/0/")), "{e}");
    // Opening while the server fails names the metadata's URL.
    let e = one_line_error(
        ZarrBricks::open_url(&url, &opts(8, 1), http()),
        Path::new(&url),
        "HTTP 500",
    );
    assert!(e.contains("zarr.json"), "{e}");
    server.faults.status.store(0, Ordering::SeqCst);
    // A server that ignores ranges cannot serve a shard's inner chunks.
    let sharded = server.url("/sharded-U8.ome.zarr");
    let (store, _) = store_of(ZarrBricks::open_url(&sharded, &opts(8, 1), http()).unwrap());
    server.faults.ignore_range.store(true, Ordering::SeqCst);
    one_line_error(
        store.read_brick(0),
        Path::new(&sharded),
        "does not support range requests",
    );
    server.faults.ignore_range.store(false, Ordering::SeqCst);
    // No image there; https is refused.
    let none = server.url("/nothing.zarr");
    one_line_error(
        ZarrBricks::open_url(&none, &opts(8, 1), http()),
        Path::new(&none),
        "not a Zarr",
    );
    let e = ZarrBricks::open_url("https://127.0.0.1:1/a.zarr", &opts(8, 1), http())
        .unwrap_err()
        .to_string();
    assert!(e.contains("only http://"), "{e}");
}
