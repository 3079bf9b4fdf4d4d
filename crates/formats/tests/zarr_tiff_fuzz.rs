//! Structured fuzzing of the TIFF, Zarr and DICOM readers under an address-space limit.
//!
//! Each case builds a valid small input from its seed — a multi-page TIFF (classic or
//! BigTIFF; u8, i8, u16, i16, u32, i32, u64, f32 or f64; uncompressed, LZW, deflate or
//! PackBits) with the `tiff` crate's encoder, or a Zarr array (v2 with no compressor, zlib,
//! gzip, zstd or blosc; v3 plain or sharded, with gzip, zstd or blosc; ten data types) with
//! zarrs — and mutates it: TIFF directory fields (an entry's tag, type, count or value, a
//! directory's entry count, the next-directory link) and bytes (flips, sets, insertions,
//! truncation); Zarr metadata (any JSON value replaced by an interesting one, or removed) and
//! chunks (truncated, flipped, emptied, removed, swapped, or grown to a sparse 8 GiB); or a
//! DICOM image (explicit or implicit VR little endian, deflated, or RLE; one or three frames)
//! written with dicom-object, mutated in its header and pixel data (an element's length or a
//! 32-bit field set to an interesting value, flipped bytes, truncation).
//!
//! The cases are then converted by this test binary re-run as a child process under
//! `ulimit -v` ([`LIMIT_KIB`], 3 GiB of address space), so that an allocation sized from a
//! corrupted field fails the test ("memory allocation of N bytes failed" aborts the child)
//! instead of passing on a machine with enough memory. A case must end in `Ok` (any voxels)
//! or a clean error — one line, naming a file of the case — and never in a panic, an abort or
//! a hang (a case running past [`CASE_TIMEOUT`] is reported, and its child killed). Nothing
//! depends on timing otherwise.
//!
//! The default run has a fixed seed; `cargo test -p brickcast-formats --test zarr_tiff_fuzz
//! -- --ignored` runs `BRICKCAST_FUZZ_CASES` cases (default 5000) from `BRICKCAST_FUZZ_SEED`
//! (default 1); `BRICKCAST_FUZZ_SEED=S BRICKCAST_FUZZ_CASES=1` replays the case a failure
//! names.

use std::fs::File;
use std::io::{BufRead, BufReader, Write};
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::sync::mpsc;
use std::sync::Arc;
use std::time::Duration;

use brickcast_formats::{open, InputOptions};
use brickcast_testkit::Rng;
use serde_json::{json, Value};
use tiff::encoder::colortype;
use tiff::encoder::{Compression, DeflateLevel, TiffEncoder, TiffKind};

/// The child's address-space limit, in KiB (3 GiB).
const LIMIT_KIB: u64 = 3 << 20;
/// How long one case may run in the child before it counts as hung.
const CASE_TIMEOUT: Duration = Duration::from_secs(300);
/// The environment variable that makes this binary the child: the directory of cases.
const CHILD_DIR: &str = "BRICKCAST_FORMATS_FUZZ_DIR";
/// In the child: resume after this case (the previous child died on it).
const CHILD_AFTER: &str = "BRICKCAST_FORMATS_FUZZ_AFTER";
/// The most bytes of one slice the child reads (declared sizes beyond are legitimate
/// allocations, not what this test looks for), and the most slices.
const MAX_SLICE: usize = 64 << 20;
const MAX_SLICES: u64 = 512;

// ---------------------------------------------------------------- the child

/// The child: converts every case of the directory, printing `CASE`, then `OK`, `ERR` or
/// `FAIL` with a reason, one line each.
#[test]
fn fuzz_child() {
    let Some(dir) = std::env::var_os(CHILD_DIR) else {
        return;
    };
    let after = std::env::var(CHILD_AFTER).unwrap_or_default();
    let mut cases: Vec<PathBuf> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .collect();
    cases.sort();
    let out = std::io::stdout();
    // libtest has printed "test fuzz_child ... " without a newline.
    println!();
    for c in cases {
        let name = c.file_name().unwrap().to_string_lossy().to_string();
        if !after.is_empty() && name.as_str() <= after.as_str() {
            continue;
        }
        let mut o = out.lock();
        writeln!(o, "CASE {name}").unwrap();
        o.flush().unwrap();
        drop(o);
        let r = catch_unwind(AssertUnwindSafe(|| convert(&c)));
        let line = match r {
            Ok(Ok(())) => format!("OK {name}"),
            Ok(Err(msg)) => match check_message(&msg, &name) {
                Ok(()) => format!("ERR {name}"),
                Err(why) => format!("FAIL {name}: {why}"),
            },
            Err(p) => {
                let msg = p
                    .downcast_ref::<String>()
                    .cloned()
                    .or_else(|| p.downcast_ref::<&str>().map(|s| s.to_string()))
                    .unwrap_or_default();
                format!("FAIL {name}: PANIC {}", msg.replace('\n', " "))
            }
        };
        let mut o = out.lock();
        writeln!(o, "{line}").unwrap();
        o.flush().unwrap();
    }
    println!("DONE");
}

/// Opens the case and reads its slices (up to the harness's bounds).
fn convert(path: &Path) -> Result<(), String> {
    let mut src = open(path, &InputOptions::default()).map_err(|e| e.to_string())?;
    let n = src.meta().slice_bytes();
    if n > MAX_SLICE {
        return Ok(());
    }
    let mut buf = vec![0u8; n];
    for _ in 0..src.meta().dims[2].min(MAX_SLICES) {
        src.read_slice(&mut buf).map_err(|e| e.to_string())?;
    }
    Ok(())
}

/// A clean error: one line, at most 600 characters, naming a file of case `name`.
fn check_message(msg: &str, name: &str) -> Result<(), String> {
    if msg.contains('\n') || msg.contains('\r') {
        return Err(format!("error message is not one line: {msg:?}"));
    }
    if msg.chars().count() > 600 {
        return Err(format!("error message is {} characters: {msg}", msg.len()));
    }
    if !msg.contains(name) {
        return Err(format!("error message names no file of the case: {msg}"));
    }
    Ok(())
}

// ---------------------------------------------------------------- the parent

/// Builds `cases` cases from `seed`, converts them in children under the limit, and fails
/// with every case that did not end cleanly.
fn run(seed: u64, cases: u64) {
    let dir = tempfile::tempdir().unwrap();
    let mut seeds = std::collections::BTreeMap::new();
    for i in 0..cases {
        let s = seed.wrapping_add(i.wrapping_mul(0x2545_f491_4f6c_dd1d));
        let name = build_case(dir.path(), i, s);
        seeds.insert(name, s);
    }
    let mut failures = Vec::new();
    let mut outcomes = std::collections::BTreeMap::<&str, u64>::new();
    let mut after = String::new();
    loop {
        let (lines, status, stderr) = run_child(dir.path(), &after);
        let mut current: Option<String> = None;
        let mut done = false;
        for l in &lines {
            if let Some((_, n)) = l.split_once("CASE ") {
                current = Some(n.to_string());
            } else if l.starts_with("OK ") {
                *outcomes.entry("ok").or_default() += 1;
                current = None;
            } else if l.starts_with("ERR ") {
                *outcomes.entry("clean error").or_default() += 1;
                current = None;
            } else if let Some(f) = l.strip_prefix("FAIL ") {
                let n = f.split(':').next().unwrap_or("");
                failures.push(format!("{f} (seed {})", seeds.get(n).copied().unwrap_or(0)));
                current = None;
            } else if l == "DONE" {
                done = true;
            }
        }
        if done {
            break;
        }
        let Some(c) = current else {
            panic!(
                "the fuzz child ended ({status}) outside any case after {} lines ({:?}); stderr: {stderr}",
                lines.len(),
                lines.last()
            );
        };
        // What killed it: an allocation that failed, a panic that could not unwind, or
        // whatever it said last.
        let lines_err: Vec<&str> = stderr.lines().filter(|l| !l.trim().is_empty()).collect();
        let last = lines_err
            .iter()
            .rev()
            .find(|l| l.contains("memory allocation of") || l.contains("panicked at"))
            .or(lines_err.last())
            .copied()
            .unwrap_or("");
        failures.push(format!(
            "{c}: the process died ({status}): {last} (seed {})",
            seeds.get(&c).copied().unwrap_or(0)
        ));
        if failures.len() > 20 {
            break;
        }
        after = c;
    }
    eprintln!("fuzz outcomes: {outcomes:?}");
    assert!(
        failures.is_empty(),
        "{} failing cases (replay one with BRICKCAST_FUZZ_SEED=<seed> BRICKCAST_FUZZ_CASES=1 \
         cargo test -p brickcast-formats --test zarr_tiff_fuzz -- --ignored):\n{}",
        failures.len(),
        failures.join("\n")
    );
}

/// Runs the child over `dir` (after case `after`) under the address-space limit: its output
/// lines, exit status and standard error.
fn run_child(dir: &Path, after: &str) -> (Vec<String>, String, String) {
    let exe = std::env::current_exe().unwrap();
    let mut child = Command::new("sh")
        .arg("-c")
        .arg(format!(
            "ulimit -v {LIMIT_KIB} && exec \"$0\" --exact fuzz_child --nocapture --test-threads=1"
        ))
        .arg(&exe)
        .env(CHILD_DIR, dir)
        .env(CHILD_AFTER, after)
        .env("RAYON_NUM_THREADS", "2")
        .env("MALLOC_ARENA_MAX", "2")
        .env("RUST_BACKTRACE", "0")
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("sh runs the fuzz child");
    let stdout = child.stdout.take().unwrap();
    let mut stderr = child.stderr.take().unwrap();
    let err_reader = std::thread::spawn(move || {
        let mut s = String::new();
        std::io::Read::read_to_string(&mut stderr, &mut s).ok();
        s
    });
    let (tx, rx) = mpsc::channel();
    std::thread::spawn(move || {
        for l in BufReader::new(stdout).lines() {
            let Ok(l) = l else { break };
            if tx.send(l).is_err() {
                break;
            }
        }
    });
    let mut lines = Vec::new();
    loop {
        match rx.recv_timeout(CASE_TIMEOUT) {
            Ok(l) => lines.push(l),
            Err(mpsc::RecvTimeoutError::Disconnected) => break,
            Err(mpsc::RecvTimeoutError::Timeout) => {
                child.kill().ok();
                lines.push("HUNG".into());
                break;
            }
        }
    }
    let status = child.wait().unwrap();
    let stderr = err_reader.join().unwrap_or_default();
    let status = if lines.last().map(String::as_str) == Some("HUNG") {
        format!("hung for more than {CASE_TIMEOUT:?}, killed")
    } else {
        use std::os::unix::process::ExitStatusExt;
        match status.signal() {
            Some(s) => format!("signal {s}"),
            None => format!("{status}"),
        }
    };
    (lines, status, stderr)
}

fn env_u64(name: &str, default: u64) -> u64 {
    std::env::var(name)
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(default)
}

#[test]
fn fuzz_tiff_and_zarr_under_an_address_space_limit() {
    run(0x7f1f_2a22_5eed, 240);
}

#[test]
#[ignore = "long fuzzing run: BRICKCAST_FUZZ_CASES, BRICKCAST_FUZZ_SEED"]
fn fuzz_long() {
    run(
        env_u64("BRICKCAST_FUZZ_SEED", 1),
        env_u64("BRICKCAST_FUZZ_CASES", 5000),
    );
}

/// The limit is real: a child that allocates 8 GiB under it dies with the message an
/// unbounded allocation in a reader would give.
#[test]
fn the_limit_catches_an_unbounded_allocation() {
    if std::env::var_os(CHILD_DIR).is_some() {
        return;
    }
    let exe = std::env::current_exe().unwrap();
    let out = Command::new("sh")
        .arg("-c")
        .arg(format!(
            "ulimit -v {LIMIT_KIB} && exec \"$0\" --exact allocate_8_gib --nocapture --ignored"
        ))
        .arg(&exe)
        .env("BRICKCAST_FORMATS_ALLOCATE", "1")
        .output()
        .unwrap();
    assert!(
        !out.status.success(),
        "an 8 GiB allocation succeeded under a {LIMIT_KIB} KiB limit"
    );
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("memory allocation of"), "{err}");
}

#[test]
#[ignore = "run by the_limit_catches_an_unbounded_allocation in a child"]
fn allocate_8_gib() {
    if std::env::var_os("BRICKCAST_FORMATS_ALLOCATE").is_none() {
        return;
    }
    let n = std::hint::black_box(8usize << 30);
    let v = vec![1u8; n];
    println!("{}", v[n - 1]);
}

// ---------------------------------------------------------------- building cases

/// Builds case `i` from `seed` in `dir`; returns its name.
fn build_case(dir: &Path, i: u64, seed: u64) -> String {
    let mut rng = Rng::new(seed);
    if rng.chance(50) {
        let name = format!("case_{i:05}.tif");
        let p = dir.join(&name);
        let mut b = tiff_bytes(&mut rng);
        for _ in 0..rng.range(1, 3) {
            mutate_tiff(&mut rng, &mut b);
        }
        std::fs::write(&p, b).unwrap();
        name
    } else if rng.chance(40) {
        // A directory holding one DICOM file: what `open` reads a series from.
        let name = format!("case_{i:05}.dicom");
        let d = dir.join(&name);
        std::fs::create_dir(&d).unwrap();
        let mut b = dicom_bytes(&mut rng);
        for _ in 0..rng.range(1, 3) {
            mutate_dicom(&mut rng, &mut b);
        }
        std::fs::write(d.join(format!("{name}.dcm")), b).unwrap();
        name
    } else {
        let name = format!("case_{i:05}.zarr");
        let p = dir.join(&name);
        zarr_array(&mut rng, &p);
        for _ in 0..rng.range(1, 2) {
            mutate_zarr(&mut rng, &p);
        }
        name
    }
}

/// Interesting integers for field edits.
fn interesting(rng: &mut Rng, was: u64) -> u64 {
    match rng.below(13) {
        0 => 0,
        1 => 1,
        2 => was.wrapping_add(1),
        3 => was.wrapping_sub(1),
        4 => u64::MAX,
        5 => u32::MAX as u64,
        6 => 1 << 31,
        7 => 1 << 20,
        8 => 1 << 40,
        9 => was.wrapping_mul(2),
        10 => rng.below(300),
        11 => 65535,
        _ => rng.next_u64(),
    }
}

// ------------------------------------------------ TIFF

fn tiff_bytes(rng: &mut Rng) -> Vec<u8> {
    let (w, h, nz) = (
        rng.range(1, 9) as u32,
        rng.range(1, 8) as u32,
        rng.range(1, 4),
    );
    let n = (w * h) as usize;
    let c = match rng.below(4) {
        0 => Compression::Uncompressed,
        1 => Compression::Lzw,
        2 => Compression::Deflate(DeflateLevel::Fast),
        _ => Compression::Packbits,
    };
    let ty = rng.below(9);
    let mut cur = std::io::Cursor::new(Vec::new());
    fn pages<W: std::io::Write + std::io::Seek, K: TiffKind>(
        e: &mut TiffEncoder<W, K>,
        rng: &mut Rng,
        ty: u64,
        w: u32,
        h: u32,
        n: usize,
        nz: u64,
    ) {
        for _ in 0..nz {
            let r: Vec<u64> = (0..n).map(|_| rng.next_u64()).collect();
            match ty {
                0 => e.write_image::<colortype::Gray8>(
                    w,
                    h,
                    &r.iter().map(|&v| v as u8).collect::<Vec<_>>(),
                ),
                1 => e.write_image::<colortype::GrayI8>(
                    w,
                    h,
                    &r.iter().map(|&v| v as i8).collect::<Vec<_>>(),
                ),
                2 => e.write_image::<colortype::Gray16>(
                    w,
                    h,
                    &r.iter().map(|&v| v as u16).collect::<Vec<_>>(),
                ),
                3 => e.write_image::<colortype::GrayI16>(
                    w,
                    h,
                    &r.iter().map(|&v| v as i16).collect::<Vec<_>>(),
                ),
                4 => e.write_image::<colortype::Gray32>(
                    w,
                    h,
                    &r.iter().map(|&v| (v % 70000) as u32).collect::<Vec<_>>(),
                ),
                5 => e.write_image::<colortype::GrayI32>(
                    w,
                    h,
                    &r.iter().map(|&v| v as i32).collect::<Vec<_>>(),
                ),
                6 => e.write_image::<colortype::Gray64>(
                    w,
                    h,
                    &r.iter().map(|&v| v % 1000).collect::<Vec<_>>(),
                ),
                7 => e.write_image::<colortype::Gray32Float>(
                    w,
                    h,
                    &r.iter()
                        .map(|&v| (v % 1000) as f32 * 0.5)
                        .collect::<Vec<_>>(),
                ),
                _ => e.write_image::<colortype::Gray64Float>(
                    w,
                    h,
                    &r.iter()
                        .map(|&v| (v % 1000) as f64 * 0.1)
                        .collect::<Vec<_>>(),
                ),
            }
            .unwrap();
        }
    }
    if rng.chance(30) {
        let mut e = TiffEncoder::new_big(&mut cur).unwrap().with_compression(c);
        pages(&mut e, rng, ty, w, h, n, nz);
    } else {
        let mut e = TiffEncoder::new(&mut cur).unwrap().with_compression(c);
        pages(&mut e, rng, ty, w, h, n, nz);
    }
    cur.into_inner()
}

/// A directory: the offset of its entry count, and of each entry.
type Dir = (usize, Vec<usize>);

/// Whether a TIFF is BigTIFF, and its directories.
fn tiff_dirs(b: &[u8]) -> Option<(bool, Vec<Dir>)> {
    let le = b.get(..2)? == b"II";
    let rd = |at: usize, n: usize| -> Option<u64> {
        let s = b.get(at..at.checked_add(n)?)?;
        let mut x = [0u8; 8];
        if le {
            x[..n].copy_from_slice(s);
        } else {
            for (i, v) in s.iter().rev().enumerate() {
                x[i] = *v;
            }
        }
        Some(u64::from_le_bytes(x))
    };
    let big = rd(2, 2)? == 43;
    let (cnt, ent, off) = if big { (8, 20, 8) } else { (2, 12, 4) };
    let mut at = rd(if big { 8 } else { 4 }, off)? as usize;
    let mut dirs = Vec::new();
    while at != 0 && dirs.len() < 64 {
        let n = rd(at, cnt)? as usize;
        if n > 4096 {
            break;
        }
        let entries = (0..n).map(|k| at + cnt + k * ent).collect();
        dirs.push((at, entries));
        at = rd(at.checked_add(cnt + n * ent)?, off)? as usize;
    }
    Some((big, dirs))
}

fn put(b: &mut [u8], at: usize, n: usize, v: u64, le: bool) {
    if at.checked_add(n).is_none_or(|e| e > b.len()) {
        return;
    }
    let bytes = v.to_le_bytes();
    for i in 0..n {
        b[at + i] = if le { bytes[i] } else { bytes[n - 1 - i] };
    }
}

fn mutate_tiff(rng: &mut Rng, b: &mut Vec<u8>) {
    let le = b.first() == Some(&b'I');
    let dirs = tiff_dirs(b);
    let structured = rng.chance(65);
    if let (true, Some((big, dirs))) = (structured, dirs) {
        if dirs.is_empty() {
            return;
        }
        let (cnt, off) = if big { (8, 8) } else { (2, 4) };
        let (at, entries) = rng.pick(&dirs).clone();
        match rng.below(10) {
            0 => put(b, at, cnt, interesting(rng, entries.len() as u64), le),
            1 => {
                let next = at + cnt + entries.len() * if big { 20 } else { 12 };
                let len = b.len() as u64;
                let v = if rng.chance(50) {
                    interesting(rng, len)
                } else {
                    rng.below(len)
                };
                put(b, next, off, v, le);
            }
            _ if entries.is_empty() => {}
            k => {
                let e = *rng.pick(&entries);
                match k {
                    2 => {
                        let tags = [
                            254u64, 256, 257, 258, 259, 262, 270, 273, 277, 278, 279, 284, 317,
                            322, 323, 324, 325, 338, 339,
                        ];
                        let t = *rng.pick(&tags);
                        put(b, e, 2, t, le)
                    }
                    3 => {
                        let t = rng.below(20);
                        put(b, e + 2, 2, t, le)
                    }
                    4..=6 => {
                        let v = interesting(rng, 1);
                        put(b, e + 4, off, v, le)
                    }
                    _ => {
                        let len = b.len() as u64;
                        let v = if rng.chance(50) {
                            interesting(rng, len)
                        } else {
                            rng.below(len + 8)
                        };
                        put(b, e + 4 + off, off, v, le)
                    }
                }
            }
        }
        return;
    }
    if b.is_empty() {
        return;
    }
    let len = b.len() as u64;
    match rng.below(5) {
        0 => {
            let i = rng.below(len) as usize;
            b[i] ^= 1 << rng.below(8);
        }
        1 => {
            for _ in 0..rng.range(1, 8) {
                let i = rng.below(len) as usize;
                b[i] = rng.next_u64() as u8;
            }
        }
        2 => b.truncate(rng.below(len) as usize),
        3 => {
            let i = rng.below(len) as usize;
            let k = rng.range(1, 16) as usize;
            let ins = rng.bytes(k);
            b.splice(i..i, ins);
        }
        _ => {
            let i = rng.below(len) as usize;
            let j = (i + rng.range(1, 32) as usize).min(b.len());
            b.drain(i..j);
        }
    }
}

// ------------------------------------------------ Zarr

const TYPES: [(&str, &str, usize); 10] = [
    ("|u1", "uint8", 1),
    ("|i1", "int8", 1),
    ("<u2", "uint16", 2),
    (">i2", "int16", 2),
    ("<u4", "uint32", 4),
    ("<i4", "int32", 4),
    ("<u8", "uint64", 8),
    (">i8", "int64", 8),
    ("<f4", "float32", 4),
    ("<f8", "float64", 8),
];

fn zarr_array(rng: &mut Rng, root: &Path) {
    use zarrs::array::{data_type, Array, ArrayBuilder, ArrayBytes};
    use zarrs::filesystem::FilesystemStore;
    let shape = [rng.range(1, 5), rng.range(1, 8), rng.range(1, 9)];
    let chunks: Vec<u64> = shape.iter().map(|&s| rng.range(1, s + 1)).collect();
    let (v2, v3, size) = *rng.pick(&TYPES);
    let n = (shape[0] * shape[1] * shape[2]) as usize;
    // Elements in native order, of small values (so the wide integers fit a stored type).
    let mut bytes = Vec::with_capacity(n * size);
    for _ in 0..n {
        let r = rng.below(5000);
        let b: Vec<u8> = match v3 {
            "float32" => (r as f32 * 0.5).to_ne_bytes().to_vec(),
            "float64" => (r as f64 * 0.25).to_ne_bytes().to_vec(),
            _ => r.to_ne_bytes()[..size].to_vec(),
        };
        bytes.extend(b);
    }
    std::fs::create_dir_all(root).unwrap();
    let store = Arc::new(FilesystemStore::new(root).unwrap());
    if rng.chance(50) {
        let compressor = match rng.below(5) {
            0 => Value::Null,
            1 => json!({"id": "zlib", "level": 1}),
            2 => json!({"id": "gzip", "level": 1}),
            3 => json!({"id": "zstd", "level": 1}),
            _ => json!({"id": "blosc", "cname": "lz4", "clevel": 5, "shuffle": 1, "blocksize": 0}),
        };
        let meta = json!({
            "zarr_format": 2, "shape": shape, "chunks": chunks, "dtype": v2,
            "compressor": compressor, "fill_value": 0, "order": "C", "filters": null,
        });
        std::fs::write(root.join(".zarray"), meta.to_string()).unwrap();
        let a = Array::open(store, "/").unwrap();
        a.store_array_subset(&a.subset_all(), ArrayBytes::new_flen(bytes))
            .unwrap();
    } else {
        let dt = match v3 {
            "uint8" => data_type::uint8(),
            "int8" => data_type::int8(),
            "uint16" => data_type::uint16(),
            "int16" => data_type::int16(),
            "uint32" => data_type::uint32(),
            "int32" => data_type::int32(),
            "uint64" => data_type::uint64(),
            "int64" => data_type::int64(),
            "float32" => data_type::float32(),
            _ => data_type::float64(),
        };
        let fill = zarrs::array::FillValue::from(vec![0u8; size]);
        let mut b = ArrayBuilder::new(shape.to_vec(), chunks.clone(), dt, fill);
        if rng.chance(35) {
            // Subchunks that divide the shard.
            let sub: Vec<u64> = chunks
                .iter()
                .map(|&c| {
                    let d: Vec<u64> = (1..=c).filter(|d| c % d == 0).collect();
                    *rng.pick(&d)
                })
                .collect();
            b.subchunk_shape(sub);
        }
        let codec: Option<Arc<dyn zarrs::array::BytesToBytesCodecTraits>> = match rng.below(4) {
            0 => None,
            1 => Some(Arc::new(zarrs::array::codec::GzipCodec::new(1).unwrap())),
            2 => Some(Arc::new(zarrs::array::codec::ZstdCodec::new(
                1,
                rng.chance(50),
            ))),
            _ => Some(Arc::new(
                zarrs::array::codec::BloscCodec::new(
                    zarrs::array::codec::BloscCompressor::LZ4,
                    5.try_into().unwrap(),
                    None,
                    zarrs::array::codec::BloscShuffleMode::Shuffle,
                    Some(size),
                )
                .unwrap(),
            )),
        };
        if let Some(c) = codec {
            b.bytes_to_bytes_codecs(vec![c]);
        }
        let a = b.build(store, "/").unwrap();
        a.store_metadata().unwrap();
        a.store_array_subset(&a.subset_all(), ArrayBytes::new_flen(bytes))
            .unwrap();
    }
}

/// Every leaf of a JSON value, as a path of keys and indices.
fn leaves(v: &Value, at: &mut Vec<Value>, out: &mut Vec<Vec<Value>>) {
    match v {
        Value::Object(m) => {
            for (k, x) in m {
                at.push(json!(k));
                out.push(at.clone());
                leaves(x, at, out);
                at.pop();
            }
        }
        Value::Array(a) => {
            for (i, x) in a.iter().enumerate() {
                at.push(json!(i));
                out.push(at.clone());
                leaves(x, at, out);
                at.pop();
            }
        }
        _ => {}
    }
}

fn node<'a>(v: &'a mut Value, path: &[Value]) -> Option<&'a mut Value> {
    let mut v = v;
    for p in path {
        v = match p {
            Value::String(k) => v.get_mut(k.as_str())?,
            Value::Number(i) => v.get_mut(i.as_u64()? as usize)?,
            _ => return None,
        };
    }
    Some(v)
}

fn interesting_json(rng: &mut Rng, was: &Value) -> Value {
    let w = was.as_u64().unwrap_or(3);
    match rng.below(12) {
        0 => json!(interesting(rng, w).min(1 << 53)),
        1 => json!(-1),
        2 => json!(0),
        3 => json!(4096),
        4 => json!(1.5),
        5 => json!(1e300),
        6 => Value::Null,
        7 => json!("x"),
        8 => json!(*rng.pick(&[
            "uint8",
            "|f8",
            "<c8",
            "bool",
            "zlib",
            "gzip",
            "bytes",
            "sharding_indexed",
            ">u4",
            "|b1",
            "regular",
            "v2"
        ])),
        9 => json!([]),
        10 => json!({}),
        _ => json!(w.wrapping_mul(2)),
    }
}

fn files(dir: &Path, out: &mut Vec<PathBuf>) {
    for e in std::fs::read_dir(dir).into_iter().flatten().flatten() {
        let p = e.path();
        if p.is_dir() {
            files(&p, out);
        } else {
            out.push(p);
        }
    }
}

fn mutate_zarr(rng: &mut Rng, root: &Path) {
    let mut all = Vec::new();
    files(root, &mut all);
    all.sort();
    // Chunks already grown to 8 GiB by an earlier mutation are not read again.
    all.retain(|p| p.metadata().is_ok_and(|m| m.len() < 1 << 20));
    let (meta, chunks): (Vec<PathBuf>, Vec<PathBuf>) = all.into_iter().partition(|p| {
        let n = p.file_name().unwrap().to_string_lossy();
        n == "zarr.json" || n.starts_with(".z")
    });
    if rng.chance(55) || chunks.is_empty() {
        let Some(m) = meta.first() else { return };
        let Ok(mut v) = serde_json::from_str::<Value>(&std::fs::read_to_string(m).unwrap()) else {
            return;
        };
        let mut paths = Vec::new();
        leaves(&v, &mut Vec::new(), &mut paths);
        if paths.is_empty() {
            return;
        }
        let path = rng.pick(&paths).clone();
        if rng.chance(15) {
            let (last, parent) = path.split_last().unwrap();
            if let (Some(Value::Object(o)), Value::String(k)) = (node(&mut v, parent), last) {
                o.remove(k);
            }
        } else if let Some(x) = node(&mut v, &path) {
            *x = interesting_json(rng, x);
        }
        std::fs::write(m, v.to_string()).unwrap();
        return;
    }
    let c = rng.pick(&chunks).clone();
    let mut b = std::fs::read(&c).unwrap();
    match rng.below(7) {
        0 => b.truncate(rng.below(b.len() as u64 + 1) as usize),
        1 if !b.is_empty() => {
            for _ in 0..rng.range(1, 4) {
                let i = rng.below(b.len() as u64) as usize;
                b[i] ^= 1 << rng.below(8);
            }
        }
        2 => b.clear(),
        3 => {
            std::fs::remove_file(&c).unwrap();
            return;
        }
        4 => {
            b = std::fs::read(rng.pick(&chunks)).unwrap();
        }
        5 if b.len() >= 20 => {
            // The tail: a shard's index, or a codec's trailer.
            let n = b.len();
            for _ in 0..rng.range(1, 4) {
                let i = n - 1 - rng.below(20) as usize;
                b[i] = rng.next_u64() as u8;
            }
        }
        _ => {
            // Grown to a sparse 8 GiB: nothing may read it whole.
            if File::options()
                .write(true)
                .open(&c)
                .and_then(|f| f.set_len(8 << 30))
                .is_ok()
            {
                return;
            }
        }
    }
    std::fs::write(&c, b).unwrap();
}

#[path = "fuzz_cases/dicom.rs"]
mod dicom;
use dicom::{dicom_bytes, mutate_dicom};
