//! I/O layers over real files on the real disk: `O_DIRECT` reads against buffered reads,
//! throttling emulation, page-cache eviction, and fault injection through the store reader.
//!
//! Files go under `CARGO_TARGET_TMPDIR` (inside `target/`), not `/tmp`, which may be tmpfs
//! (no `O_DIRECT`, no real device behind the page cache).
//!
//! The throughput measurement is `#[ignore]`d (it writes a ~256 MiB store): run it with
//! `cargo test -p brickcast-store --test io -- --ignored --nocapture throughput`.

use std::io::{ErrorKind, Write};
use std::path::{Path, PathBuf};
use std::sync::atomic::AtomicBool;
use std::sync::Arc;
use std::time::{Duration, Instant};

use brickcast_store::{
    pagecache, write_store_file, AlignedBuf, DirectFileStorage, FaultyStorage, FileStorage,
    InputError, Phantom, Storage, Store, StoreError, ThrottledStorage, VolumeMeta, VolumeSource,
    VoxelType, WriteOptions, DIRECT_ALIGN, MAX_DIRECT_REQUEST,
};
use brickcast_testkit::Rng;

/// A temporary directory on the disk that holds `target/`.
fn disk_tempdir() -> tempfile::TempDir {
    let base = Path::new(env!("CARGO_TARGET_TMPDIR"));
    std::fs::create_dir_all(base).unwrap();
    let dir = tempfile::Builder::new()
        .prefix("io-test.")
        .tempdir_in(base)
        .unwrap();
    if is_tmpfs(dir.path()) {
        eprintln!(
            "warning: {} is on tmpfs; O_DIRECT and eviction tests will report and skip",
            dir.path().display()
        );
    }
    dir
}

#[cfg(target_os = "linux")]
fn is_tmpfs(p: &Path) -> bool {
    use std::os::unix::ffi::OsStrExt;
    let c = std::ffi::CString::new(p.as_os_str().as_bytes()).unwrap();
    // SAFETY: `c` is a valid NUL-terminated path; `st` is a properly sized out-parameter.
    let mut st: libc::statfs = unsafe { std::mem::zeroed() };
    // SAFETY: as above.
    let rc = unsafe { libc::statfs(c.as_ptr(), &mut st) };
    rc == 0 && st.f_type as i64 == libc::TMPFS_MAGIC
}

#[cfg(not(target_os = "linux"))]
fn is_tmpfs(_: &Path) -> bool {
    false
}

/// Opens `path` with O_DIRECT, or `None` (printed) if this filesystem/platform refuses it.
fn open_direct(path: &Path) -> Option<DirectFileStorage> {
    match DirectFileStorage::open(path) {
        Ok(s) => Some(s),
        Err(e) if e.kind() == ErrorKind::Unsupported => {
            brickcast_testkit::not_tested(
                "store io",
                "O_DIRECT reads",
                &e.to_string(),
                brickcast_testkit::Expected::UnderCi,
            );
            None
        }
        Err(e) => panic!("DirectFileStorage::open: {e}"),
    }
}

/// Writes a phantom store (u16, K = 16, halo 1: bricks of 18³·2 = 11 664 bytes, unaligned,
/// and smaller edge bricks) and returns its path.
fn small_store(dir: &Path) -> PathBuf {
    let path = dir.join("phantom.bcs");
    let mut src = Phantom::new([70, 50, 45], VoxelType::U16, 7);
    write_store_file(
        &path,
        &mut src,
        WriteOptions {
            brick: 16,
            halo: 1,
            ..WriteOptions::default()
        },
        &mut |_, _| {},
        &AtomicBool::new(false),
    )
    .unwrap();
    path
}

/// A plain file of `len` pseudo-random bytes.
fn random_file(dir: &Path, name: &str, len: usize, seed: u64) -> (PathBuf, Vec<u8>) {
    let bytes = Rng::new(seed).bytes(len);
    let path = dir.join(name);
    let mut f = std::fs::File::create(&path).unwrap();
    f.write_all(&bytes).unwrap();
    f.sync_all().unwrap();
    (path, bytes)
}

#[test]
fn direct_reads_every_brick_like_buffered() {
    let dir = disk_tempdir();
    let path = small_store(dir.path());
    let Some(direct) = open_direct(&path) else {
        return;
    };
    let buffered = Store::open(&path).unwrap();
    let direct = Store::from_storage(direct).unwrap();
    assert_eq!(direct.file_size(), buffered.file_size());
    let n = buffered.grid().brick_count();
    assert!(n > 20, "want a few bricks, got {n}");
    let (mut a, mut b) = (Vec::new(), Vec::new());
    for i in 0..n {
        buffered.read_brick_bytes(i, &mut a).unwrap();
        direct.read_brick_bytes(i, &mut b).unwrap();
        assert!(a == b, "brick {i} differs");
        let (x, y) = (
            buffered.read_brick(i).unwrap(),
            direct.read_brick(i).unwrap(),
        );
        assert_eq!(x.bbox(), y.bbox());
    }
    // Random ranges of the store file, unaligned and up to EOF.
    let len = buffered.file_size();
    let f = buffered.storage();
    let d = direct.storage();
    let mut rng = Rng::new(1);
    for _ in 0..500 {
        let off = rng.below(len + 1);
        let n = rng.below((len - off).min(3 * DIRECT_ALIGN as u64 + 17) + 1) as usize;
        let (mut x, mut y) = (vec![0u8; n], vec![1u8; n]);
        f.read_exact_at(off, &mut x).unwrap();
        d.read_exact_at(off, &mut y).unwrap();
        assert!(x == y, "range {off}+{n} differs");
    }
}

#[test]
fn direct_reads_any_range_of_a_file() {
    let dir = disk_tempdir();
    // Longer than one maximal request, not a multiple of the block size.
    let len = MAX_DIRECT_REQUEST + 3 * DIRECT_ALIGN + 123;
    let (path, bytes) = random_file(dir.path(), "random.bin", len, 42);
    let Some(d) = open_direct(&path) else {
        return;
    };
    assert_eq!(d.len().unwrap(), len as u64);
    let check = |off: usize, n: usize| {
        let mut buf = vec![0u8; n];
        d.read_exact_at(off as u64, &mut buf)
            .unwrap_or_else(|e| panic!("read {off}+{n}: {e}"));
        assert!(buf == bytes[off..off + n], "read {off}+{n} differs");
    };
    // Edges: empty, first byte, block boundaries, EOF, the whole file (several chunks).
    check(0, 0);
    check(0, 1);
    check(4095, 2);
    check(4096, 4096);
    check(len - 1, 1);
    check(len - 5000, 5000);
    check(len, 0);
    check(0, len);
    check(1, len - 1);
    check(MAX_DIRECT_REQUEST - 10, 20);
    let mut rng = Rng::new(9);
    for i in 0..300 {
        let off = rng.below(len as u64 + 1) as usize;
        let max = if i % 50 == 0 {
            len - off
        } else {
            (len - off).min(70_000)
        };
        let n = rng.below(max as u64 + 1) as usize;
        check(off, n);
    }
    // Aligned destination, offset and length: read straight into the caller's buffer.
    let mut ab = AlignedBuf::with_capacity(2 * MAX_DIRECT_REQUEST);
    ab.set_len(MAX_DIRECT_REQUEST + DIRECT_ALIGN);
    d.read_exact_at(DIRECT_ALIGN as u64, ab.as_mut_slice())
        .unwrap();
    assert!(ab.as_slice() == &bytes[DIRECT_ALIGN..DIRECT_ALIGN + ab.len()]);
    // Zero-copy variant.
    let mut out = AlignedBuf::with_capacity(0);
    for (off, n) in [(0, 10), (5000, 100_000), (len - 77, 77), (3, len - 3)] {
        let r = d.read_direct_into(off as u64, n, &mut out).unwrap();
        assert_eq!(r.len(), n);
        assert!(
            out.as_slice()[r] == bytes[off..off + n],
            "direct_into {off}+{n}"
        );
    }
    // Past the end.
    let mut buf = vec![0u8; 10];
    for off in [len as u64 - 9, len as u64, len as u64 + 4096, u64::MAX - 3] {
        let e = d.read_exact_at(off, &mut buf).unwrap_err();
        assert_eq!(e.kind(), ErrorKind::UnexpectedEof, "offset {off}");
        let e = d.read_direct_into(off, 10, &mut out).unwrap_err();
        assert_eq!(e.kind(), ErrorKind::UnexpectedEof, "offset {off}");
    }
    // Concurrent readers share the pool.
    let d = Arc::new(d);
    let bytes = Arc::new(bytes);
    let handles: Vec<_> = (0..4)
        .map(|t| {
            let (d, bytes) = (d.clone(), bytes.clone());
            std::thread::spawn(move || {
                let mut rng = Rng::new(100 + t);
                for _ in 0..200 {
                    let off = rng.below(len as u64) as usize;
                    let n = rng.below((len - off).min(200_000) as u64 + 1) as usize;
                    let mut buf = vec![0u8; n];
                    d.read_exact_at(off as u64, &mut buf).unwrap();
                    assert!(buf == bytes[off..off + n]);
                }
            })
        })
        .collect();
    for h in handles {
        h.join().unwrap();
    }
}

#[test]
fn direct_open_errors() {
    let dir = disk_tempdir();
    let e = DirectFileStorage::open(dir.path().join("missing")).unwrap_err();
    assert_eq!(e.kind(), ErrorKind::NotFound);
    // An empty file opens and reads nothing.
    let (empty, _) = random_file(dir.path(), "empty", 0, 0);
    if let Some(d) = open_direct(&empty) {
        assert_eq!(d.len().unwrap(), 0);
        d.read_exact_at(0, &mut []).unwrap();
        let e = d.read_exact_at(0, &mut [0u8; 1]).unwrap_err();
        assert_eq!(e.kind(), ErrorKind::UnexpectedEof);
    }
    // tmpfs refuses O_DIRECT with a clear message (where /dev/shm is tmpfs).
    let shm = Path::new("/dev/shm");
    if is_tmpfs(shm) {
        if let Ok(t) = tempfile::NamedTempFile::new_in(shm) {
            std::fs::write(t.path(), b"x").unwrap();
            match DirectFileStorage::open(t.path()) {
                Err(e) => {
                    eprintln!("tmpfs: {e}");
                    assert_eq!(e.kind(), ErrorKind::Unsupported);
                    assert!(e.to_string().contains("O_DIRECT"), "{e}");
                }
                Ok(_) => eprintln!("this kernel's tmpfs accepts O_DIRECT"),
            }
        }
    }
}

#[test]
fn throttle_limits_bandwidth() {
    let dir = disk_tempdir();
    let (path, _) = random_file(dir.path(), "five.bin", 5_000_000, 3);
    let rate = 50_000_000u64;
    let s = ThrottledStorage::new(FileStorage::open(&path).unwrap()).with_rate(rate);
    let mut buf = vec![0u8; 64 << 10];
    let t = Instant::now();
    let mut off = 0u64;
    while off < 5_000_000 {
        let n = (5_000_000 - off).min(buf.len() as u64) as usize;
        s.read_exact_at(off, &mut buf[..n]).unwrap();
        off += n as u64;
    }
    let el = t.elapsed();
    let st = s.stats();
    println!(
        "throttled 1 thread: 5 MB in {:.3} s = {:.1} MB/s (limit 50), waited {:.3} s over {} reads",
        el.as_secs_f64(),
        5.0 / el.as_secs_f64(),
        st.waited.as_secs_f64(),
        st.reads
    );
    assert!(el >= Duration::from_millis(99), "{el:?}");
    assert_eq!(st.bytes, 5_000_000);
    assert!(st.waited > Duration::ZERO);

    // Four threads share the bandwidth: 4 × 1.25 MB still takes ≥ 0.1 s.
    let s = Arc::new(s);
    let t = Instant::now();
    let hs: Vec<_> = (0..4u64)
        .map(|k| {
            let s = s.clone();
            std::thread::spawn(move || {
                let mut buf = vec![0u8; 50_000];
                for i in 0..25u64 {
                    s.read_exact_at(k * 1_250_000 + i * 50_000, &mut buf)
                        .unwrap();
                }
            })
        })
        .collect();
    for h in hs {
        h.join().unwrap();
    }
    let el = t.elapsed();
    println!(
        "throttled 4 threads: 5 MB in {:.3} s = {:.1} MB/s (limit 50)",
        el.as_secs_f64(),
        5.0 / el.as_secs_f64()
    );
    assert!(el >= Duration::from_millis(99), "{el:?}");
}

#[test]
fn throttle_latency_per_request_overlaps() {
    let dir = disk_tempdir();
    let (path, _) = random_file(dir.path(), "small.bin", 100_000, 4);
    let lat = Duration::from_millis(40);
    let s = Arc::new(ThrottledStorage::new(FileStorage::open(&path).unwrap()).with_latency(lat));
    let mut buf = [0u8; 100];
    let t = Instant::now();
    for i in 0..5 {
        s.read_exact_at(i * 1000, &mut buf).unwrap();
    }
    let seq = t.elapsed();
    assert!(seq >= 5 * lat, "{seq:?}");
    // Eight concurrent requests overlap their latency (queue depth 8).
    let t = Instant::now();
    let hs: Vec<_> = (0..8u64)
        .map(|k| {
            let s = s.clone();
            std::thread::spawn(move || {
                let mut buf = [0u8; 100];
                s.read_exact_at(k * 1000, &mut buf).unwrap();
            })
        })
        .collect();
    for h in hs {
        h.join().unwrap();
    }
    let par = t.elapsed();
    println!(
        "latency 40 ms: 5 sequential reads {:.3} s, 8 concurrent reads {:.3} s",
        seq.as_secs_f64(),
        par.as_secs_f64()
    );
    assert!(par >= lat, "{par:?}");
    assert!(par < 4 * lat, "latencies did not overlap: {par:?}");
    assert_eq!(s.stats().reads, 13);

    // Latency and rate together: a 1 MB read at 10 MB/s after 40 ms ≥ 140 ms.
    let s = ThrottledStorage::new(FileStorage::open(&path).unwrap())
        .with_params(Some(1_000_000), Some(lat));
    let t = Instant::now();
    s.read_exact_at(0, &mut vec![0u8; 100_000]).unwrap();
    assert!(
        t.elapsed() >= Duration::from_millis(139),
        "{:?}",
        t.elapsed()
    );
}

#[test]
fn evict_drops_the_page_cache() {
    let dir = disk_tempdir();
    let (path, bytes) = random_file(dir.path(), "cached.bin", 8 << 20, 5);
    // Read it back so it is cached.
    assert_eq!(std::fs::read(&path).unwrap(), bytes);
    let before = pagecache::residency(&path).unwrap();
    assert_eq!(before.total_pages, (8u64 << 20).div_ceil(before.page_size));
    // Just read in full: resident (at least partly), and never more pages than the file has.
    assert!(
        before.resident_before > 0 && before.resident_before <= before.total_pages,
        "residency after reading: {before}"
    );
    let ev = pagecache::evict(&path).unwrap();
    let after = pagecache::residency(&path).unwrap();
    println!("residency after reading: {:.1}%", before.before_percent());
    println!("evicted: {ev}");
    println!("residency after evict: {:.1}%", after.after_percent());
    assert!(ev.resident_after <= ev.resident_before);
    assert_eq!(ev.total_pages, before.total_pages);
    if after.resident_after * 10 > after.total_pages {
        eprintln!("note: this filesystem seems to ignore POSIX_FADV_DONTNEED");
    }
    // Reading makes it resident again.
    let _ = std::fs::read(&path).unwrap();
    println!(
        "after re-read: {:.1}%",
        pagecache::residency(&path).unwrap().after_percent()
    );

    // Empty files and missing files.
    let (empty, _) = random_file(dir.path(), "empty", 0, 0);
    let e = pagecache::evict(&empty).unwrap();
    assert_eq!(
        (e.total_pages, e.resident_before, e.resident_after),
        (0, 0, 0)
    );
    assert_eq!(e.after_percent(), 0.0);
    let err = pagecache::residency(dir.path().join("missing")).unwrap_err();
    assert_eq!(err.kind(), ErrorKind::NotFound);
    assert!(err.to_string().contains("missing"), "{err}");
}

#[test]
fn faults_surface_as_brick_errors() {
    let dir = disk_tempdir();
    let path = small_store(dir.path());
    let plain = Store::open(&path).unwrap();
    let e5 = *plain.entry(5);
    let e7 = *plain.entry(7);
    let e9 = *plain.entry(9);

    let store = Store::from_storage(
        FaultyStorage::new(FileStorage::open(&path).unwrap())
            .fail_range(e5.offset + 10..e5.offset + 11, ErrorKind::PermissionDenied)
            .flip_byte(e7.offset + e7.length / 2)
            .short_read(e9.offset + 100..e9.offset + 101),
    )
    .unwrap();
    let opened_with = store.storage().reads();
    assert!(opened_with >= 2, "header and index reads");

    match store.read_brick(5) {
        Err(err @ StoreError::BrickRead { .. }) => {
            let msg = err.to_string();
            let StoreError::BrickRead {
                brick,
                offset,
                source,
                path: p,
            } = err
            else {
                unreachable!()
            };
            assert_eq!((brick, offset), (5, e5.offset));
            assert_eq!(source.kind(), ErrorKind::PermissionDenied);
            assert_eq!(p, path);
            assert!(
                msg.contains("brick 5") && msg.contains(&e5.offset.to_string()),
                "{msg}"
            );
            println!("{msg}");
        }
        other => panic!("expected BrickRead, got {other:?}"),
    }
    match store.read_brick(7) {
        Err(err @ StoreError::BrickChecksum { .. }) => {
            println!("{err}");
            let StoreError::BrickChecksum {
                brick,
                offset,
                stored,
                computed,
                ..
            } = err
            else {
                unreachable!()
            };
            assert_eq!((brick, offset), (7, e7.offset));
            assert_eq!(stored, e7.crc);
            assert_ne!(stored, computed);
        }
        other => panic!("expected BrickChecksum, got {other:?}"),
    }
    match store.read_brick(9) {
        Err(StoreError::BrickRead {
            brick: 9, source, ..
        }) => {
            assert_eq!(source.kind(), ErrorKind::UnexpectedEof)
        }
        other => panic!("expected a short BrickRead, got {other:?}"),
    }
    // Neighbouring bricks are untouched.
    for i in [4, 6, 8, 10] {
        store.read_brick(i).unwrap();
    }
    assert_eq!(store.storage().reads(), opened_with + 7);

    // Nth read failure and delays.
    let store = Store::from_storage(
        FaultyStorage::new(FileStorage::open(&path).unwrap())
            .delay_range(e5.offset..e5.offset + 1, Duration::from_millis(50)),
    )
    .unwrap();
    let n = store.storage().reads();
    let t = Instant::now();
    store.read_brick(5).unwrap();
    assert!(t.elapsed() >= Duration::from_millis(50));
    let store = Store::from_storage(
        FaultyStorage::new(FileStorage::open(&path).unwrap())
            .fail_nth_read(n + 2, ErrorKind::TimedOut),
    )
    .unwrap();
    store.read_brick(0).unwrap();
    match store.read_brick(1) {
        Err(StoreError::BrickRead {
            brick: 1, source, ..
        }) => {
            assert_eq!(source.kind(), ErrorKind::TimedOut)
        }
        other => panic!("expected BrickRead, got {other:?}"),
    }
    store.read_brick(1).unwrap();

    // Faults on open: a failing header read is an Io error naming the file.
    let e = Store::from_storage(
        FaultyStorage::new(FileStorage::open(&path).unwrap()).fail_nth_read(1, ErrorKind::Other),
    )
    .err()
    .unwrap();
    assert!(matches!(e, StoreError::Io { .. }), "{e:?}");
}

/// A cheap volume source (hash of position), so that writing a big store is quick.
struct Noise {
    meta: VolumeMeta,
    z: u64,
}
impl VolumeSource for Noise {
    fn meta(&self) -> &VolumeMeta {
        &self.meta
    }
    fn read_slice(&mut self, buf: &mut [u8]) -> Result<(), InputError> {
        buf.copy_from_slice(&Rng::new(self.z).bytes(buf.len()));
        self.z += 1;
        Ok(())
    }
}

/// Reads `0..len` in `req`-byte requests; thread `t` of `threads` takes requests t, t+T, ….
fn read_chunks<S: Storage + 'static>(s: Arc<S>, len: u64, req: usize, threads: u64) -> f64 {
    let t = Instant::now();
    let hs: Vec<_> = (0..threads)
        .map(|k| {
            let s = s.clone();
            std::thread::spawn(move || {
                let mut buf = AlignedBuf::with_capacity(req);
                let mut i = k;
                while i * (req as u64) < len {
                    let off = i * req as u64;
                    let n = (len - off).min(req as u64) as usize;
                    buf.set_len(n);
                    s.read_exact_at(off, buf.as_mut_slice()).unwrap();
                    i += threads;
                }
            })
        })
        .collect();
    for h in hs {
        h.join().unwrap();
    }
    t.elapsed().as_secs_f64()
}

/// Reads every brick's byte range; thread `t` of `threads` takes bricks t, t+T, ….
fn read_bricks<S: Storage + 'static>(s: Arc<S>, ranges: Arc<Vec<(u64, u64)>>, threads: u64) -> f64 {
    let t = Instant::now();
    let hs: Vec<_> = (0..threads)
        .map(|k| {
            let (s, ranges) = (s.clone(), ranges.clone());
            std::thread::spawn(move || {
                let mut buf = Vec::new();
                for &(off, len) in ranges.iter().skip(k as usize).step_by(threads as usize) {
                    buf.resize(len as usize, 0);
                    s.read_exact_at(off, &mut buf).unwrap();
                }
            })
        })
        .collect();
    for h in hs {
        h.join().unwrap();
    }
    t.elapsed().as_secs_f64()
}

#[test]
#[ignore = "writes a ~256 MiB store; run with --ignored --nocapture throughput"]
fn throughput() {
    let dir = disk_tempdir();
    let path = dir.path().join("big.bcs");
    let t = Instant::now();
    let mut src = Noise {
        meta: VolumeMeta {
            dims: [600, 600, 600],
            voxel_type: VoxelType::U8,
            spacing: [1.0; 3],
            origin: [0.0; 3],
        },
        z: 0,
    };
    let sum = write_store_file(
        &path,
        &mut src,
        WriteOptions::default(),
        &mut |_, _| {},
        &AtomicBool::new(false),
    )
    .unwrap();
    let len = sum.file_bytes;
    let store = Store::open(&path).unwrap();
    let ranges: Arc<Vec<(u64, u64)>> =
        Arc::new(store.index().iter().map(|e| (e.offset, e.length)).collect());
    let brick_bytes: u64 = ranges.iter().map(|r| r.1).sum();
    println!(
        "store: {} ({:.1} MiB, {} bricks of ≤ {} bytes) written in {:.1} s",
        path.display(),
        len as f64 / (1 << 20) as f64,
        ranges.len(),
        ranges.iter().map(|r| r.1).max().unwrap(),
        t.elapsed().as_secs_f64()
    );
    let mib = |bytes: u64, s: f64| bytes as f64 / (1 << 20) as f64 / s;
    let buffered = Arc::new(FileStorage::open(&path).unwrap());
    let direct = Arc::new(DirectFileStorage::open(&path).unwrap());
    const ROUNDS: usize = 7;
    // (label, bytes per run, MiB/s of each round)
    let mut results: Vec<(String, u64, Vec<f64>)> = Vec::new();
    let mut record =
        |label: String, bytes: u64, secs: f64| match results.iter_mut().find(|r| r.0 == label) {
            Some(r) => r.2.push(mib(bytes, secs)),
            None => results.push((label, bytes, vec![mib(bytes, secs)])),
        };
    let mut worst_after = 0.0f64;
    let mut evict = || {
        let r = pagecache::evict(&path).unwrap();
        worst_after = worst_after.max(r.after_percent());
    };
    for _ in 0..ROUNDS {
        for (req, name) in [(1usize << 20, "1 MiB"), (8 << 20, "8 MiB")] {
            for threads in [1u64, 4] {
                evict();
                let s = read_chunks(buffered.clone(), len, req, threads);
                record(
                    format!("pread    {name} requests, {threads} thread(s)"),
                    len,
                    s,
                );
                evict();
                let s = read_chunks(direct.clone(), len, req, threads);
                record(
                    format!("O_DIRECT {name} requests, {threads} thread(s)"),
                    len,
                    s,
                );
            }
        }
        for threads in [1u64, 2, 4] {
            evict();
            let s = read_bricks(buffered.clone(), ranges.clone(), threads);
            record(
                format!("pread    bricks interleaved, {threads} thread(s)"),
                brick_bytes,
                s,
            );
            evict();
            let s = read_bricks(direct.clone(), ranges.clone(), threads);
            record(
                format!("O_DIRECT bricks interleaved, {threads} thread(s)"),
                brick_bytes,
                s,
            );
        }
    }
    println!(
        "cold reads after evict (worst residency after evict {worst_after:.1}%), {ROUNDS} rounds, MiB/s:"
    );
    println!("{:<42} {:>8} {:>8} {:>8}", "", "median", "min", "max");
    for (label, _, mut v) in results {
        v.sort_by(|a, b| a.partial_cmp(b).unwrap());
        println!(
            "{label:<42} {:>8.0} {:>8.0} {:>8.0}",
            v[v.len() / 2],
            v[0],
            v[v.len() - 1]
        );
    }
    // Hot page cache, for reference.
    let _ = read_chunks(buffered.clone(), len, 1 << 20, 1);
    let s = read_chunks(buffered.clone(), len, 1 << 20, 1);
    println!(
        "pread    1 MiB requests, 1 thread, page cache hot: {:7.1} MiB/s ({:.1}% resident)",
        mib(len, s),
        pagecache::residency(&path).unwrap().after_percent()
    );
    drop((store, buffered, direct));
    std::fs::remove_file(&path).unwrap();
}
