//! Stores over HTTP: `HttpStorage` against a server the test starts on 127.0.0.1
//! (`brickcast_testkit::http`), which adds latency, fails requests, answers 404, ignores
//! `Range`, leaves out `Content-Range` and cuts bodies short.

#![cfg(feature = "http")]

use std::sync::atomic::Ordering;
use std::time::Duration;

use brickcast_store::{
    HttpOptions, HttpStorage, MemStorage, Storage, Store, StoreError, VoxelType,
};
use brickcast_testkit::http::RangeServer;
use brickcast_testkit::{Content, RawVolume};

fn store_bytes() -> Vec<u8> {
    let v = RawVolume::random([40, 30, 20], VoxelType::U16, Content::Shapes, 11);
    v.store_bytes(8, 1)
}

fn quick() -> HttpOptions {
    HttpOptions {
        timeout: Duration::from_secs(5),
        retries: 3,
        backoff: Duration::from_millis(5),
        connections: 16,
    }
}

fn serve(bytes: &[u8]) -> RangeServer {
    RangeServer::start(vec![("/s/a.bcs".into(), bytes.to_vec())])
}

/// Every brick of every level read over HTTP equals the one read from memory.
fn same_bricks(local: &Store<MemStorage>, remote: &Store<HttpStorage>) {
    assert_eq!(local.level_count(), remote.level_count());
    for l in 0..local.level_count() {
        let (a, b) = (local.level(l).unwrap(), remote.level(l).unwrap());
        for i in 0..a.grid().brick_count() {
            let (x, y) = (a.read_brick(i).unwrap(), b.read_brick(i).unwrap());
            assert_eq!(x.data(), y.data(), "level {l} brick {i}");
        }
    }
}

#[test]
fn a_store_over_http_reads_as_from_memory() {
    let bytes = store_bytes();
    let srv = serve(&bytes);
    let remote =
        Store::from_storage(HttpStorage::open_with(&srv.url("/s/a.bcs"), quick()).unwrap())
            .expect("opens over HTTP");
    let local = Store::from_storage(MemStorage::new("a.bcs", bytes.clone())).unwrap();
    assert_eq!(remote.file_size(), bytes.len() as u64);
    assert_eq!(remote.path().to_str(), Some(srv.url("/s/a.bcs").as_str()));
    same_bricks(&local, &remote);
}

#[test]
fn failed_requests_and_short_bodies_are_retried() {
    let bytes = store_bytes();
    let srv = serve(&bytes);
    srv.faults.fail_next.store(2, Ordering::SeqCst);
    let s = HttpStorage::open_with(&srv.url("/s/a.bcs"), quick()).expect("503 twice, then 206");
    assert_eq!(s.len().unwrap(), bytes.len() as u64);
    assert_eq!(srv.counters.requests.load(Ordering::SeqCst), 3);
    let store = Store::from_storage(s).unwrap();
    srv.faults.cut_next.store(2, Ordering::SeqCst);
    srv.faults.fail_next.store(1, Ordering::SeqCst);
    let local = Store::from_storage(MemStorage::new("a.bcs", bytes)).unwrap();
    same_bricks(&local, &store);
    assert_eq!(
        srv.faults.cut_next.load(Ordering::SeqCst),
        0,
        "bodies were cut"
    );
    // Retries spent: one line saying what failed, and how often it was tried.
    srv.faults.fail_next.store(100, Ordering::SeqCst);
    let err = store.read_brick(0).unwrap_err().to_string();
    assert!(
        err.contains("HTTP 503 Service Unavailable") && err.contains("(4 tries)"),
        "{err}"
    );
    assert!(!err.contains('\n'));
    srv.faults.fail_next.store(0, Ordering::SeqCst);
    srv.faults.cut_next.store(100, Ordering::SeqCst);
    let err = store.read_brick(0).unwrap_err().to_string();
    assert!(err.contains("body cut short"), "{err}");
}

#[test]
fn client_errors_and_servers_without_ranges_are_one_line_errors_at_once() {
    let bytes = store_bytes();
    let srv = serve(&bytes);
    let e = HttpStorage::open_with(&srv.url("/s/missing.bcs"), quick()).unwrap_err();
    assert_eq!(e.kind(), std::io::ErrorKind::NotFound);
    assert_eq!(e.to_string(), "HTTP 404 Not Found");
    assert_eq!(
        srv.counters.requests.load(Ordering::SeqCst),
        1,
        "4xx is not retried"
    );

    srv.faults.ignore_range.store(true, Ordering::SeqCst);
    let e = HttpStorage::open_with(&srv.url("/s/a.bcs"), quick()).unwrap_err();
    assert!(
        e.to_string()
            .contains("does not support range requests (it answered 200 OK"),
        "{e}"
    );
    srv.faults.ignore_range.store(false, Ordering::SeqCst);

    srv.faults.no_content_range.store(true, Ordering::SeqCst);
    let e = HttpStorage::open_with(&srv.url("/s/a.bcs"), quick()).unwrap_err();
    assert!(e.to_string().contains("206 without Content-Range"), "{e}");
    srv.faults.no_content_range.store(false, Ordering::SeqCst);

    srv.faults.status.store(403, Ordering::SeqCst);
    let e = HttpStorage::open_with(&srv.url("/s/a.bcs"), quick()).unwrap_err();
    assert_eq!(e.kind(), std::io::ErrorKind::PermissionDenied);
    srv.faults.status.store(0, Ordering::SeqCst);

    // Nothing listening: connection refused, retried, then one line.
    let dead = {
        let l = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
        l.local_addr().unwrap()
    };
    let e = HttpStorage::open_with(&format!("http://{dead}/a.bcs"), quick()).unwrap_err();
    assert!(e.to_string().contains("(4 tries)"), "{e}");
}

#[test]
fn timeouts_are_retried_then_reported() {
    let bytes = store_bytes();
    let srv = serve(&bytes);
    srv.faults.latency_us.store(400_000, Ordering::SeqCst);
    let opts = HttpOptions {
        timeout: Duration::from_millis(100),
        retries: 1,
        ..quick()
    };
    let e = HttpStorage::open_with(&srv.url("/s/a.bcs"), opts).unwrap_err();
    assert!(
        e.to_string().contains("timed out") && e.to_string().contains("(2 tries)"),
        "{e}"
    );
}

#[test]
fn concurrent_reads_are_concurrent_requests() {
    let bytes = store_bytes();
    let srv = serve(&bytes);
    let store = Store::from_storage(HttpStorage::open_with(&srv.url("/s/a.bcs"), quick()).unwrap())
        .unwrap();
    srv.faults.latency_us.store(40_000, Ordering::SeqCst);
    let n = store.grid().brick_count().min(32);
    std::thread::scope(|s| {
        for r in 0..8u64 {
            let store = &store;
            s.spawn(move || {
                for i in (r..n).step_by(8) {
                    store.read_brick(i).unwrap();
                }
            });
        }
    });
    // The server saw several requests at once (counted, not timed: timings on a shared machine
    // are not a test).
    assert!(srv.counters.max_in_flight.load(Ordering::SeqCst) >= 4);
}

#[test]
fn checksums_are_verified_over_http() {
    let mut bytes = store_bytes();
    let local = Store::from_storage(MemStorage::new("a.bcs", bytes.clone())).unwrap();
    let e = *local.entry(3);
    bytes[e.offset as usize + 5] ^= 0x40;
    let srv = serve(&bytes);
    let store = Store::from_storage(HttpStorage::open_with(&srv.url("/s/a.bcs"), quick()).unwrap())
        .unwrap();
    assert!(store.read_brick(2).is_ok());
    let err = store.read_brick(3).unwrap_err();
    assert!(
        matches!(err, StoreError::BrickChecksum { brick: 3, .. }),
        "{err:?}"
    );
    assert!(err.to_string().starts_with(&srv.url("/s/a.bcs")), "{err}");
}
