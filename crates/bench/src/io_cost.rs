//! `brickcast bench io`: what getting a brick from the page cache into memory costs the CPU,
//! stage by stage — read (`pread` into a reused buffer), checksum (CRC-32 of the stored
//! bytes), decode (little-endian bytes into the voxel buffer, reused), and the whole path the
//! readers take (`Store::read_brick_reusing`, including building the `Brick`).
//!
//! One thread, every brick of level 0 in file order, the file read once first so that the page
//! cache is warm; each stage is timed over all bricks with the thread's CPU clock
//! (`CLOCK_THREAD_CPUTIME_ID`) and reported as core-seconds per GB of stored bytes, median
//! (min–max) over the runs. The stages run separately: read, CRC and decode on buffers that
//! stay in the cache add up to more than the whole path, whose one reused buffer stays in L2.
//! A last stage reads every brick into a fresh buffer and keeps it, as a loader of the whole
//! volume does: the difference to the whole path is the cost of first-touching fresh memory.
//! With mapping permitted ([`IoCostOptions::mmap`]), three more stages open the store mapped
//! (a fresh mapping each run): every brick read and kept as the readers then get it (checksum
//! over the mapped bytes, uncompressed bricks viewed in place, no copy), those kept bricks
//! dropped (which releases their pages' page-table entries), and every brick read and dropped
//! at once, as a reader under a small budget does.

use std::io::Write;
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};

use brickcast_store::{BrickData, MmapChoice, Storage, Store};

use crate::{output, BenchError, Summary};

/// What `bench io` measures.
#[derive(Clone, Debug, PartialEq)]
pub struct IoCostOptions {
    pub store: PathBuf,
    /// Repeats of each stage.
    pub runs: usize,
    pub json: Option<PathBuf>,
    /// Whether to time the mapped stages ([`MmapChoice::never`] skips them).
    pub mmap: MmapChoice,
}

/// Core-seconds per GB of stored bytes, per stage.
#[derive(Clone, Debug, serde::Serialize)]
pub struct IoCost {
    pub store: PathBuf,
    pub bricks: u64,
    pub bytes: u64,
    pub read: Summary,
    pub crc: Summary,
    pub decode: Summary,
    pub whole: Summary,
    /// The whole path into fresh buffers, every brick kept (a loader of the whole volume).
    pub fresh: Summary,
    /// Mapped: every brick read from the mapping (checksum, no copy where uncompressed), kept.
    pub mapped: Option<Summary>,
    /// Mapped: dropping the kept bricks (their pages' page-table entries released).
    pub mapped_drop: Option<Summary>,
    /// Mapped: every brick read from the mapping and dropped at once.
    pub mapped_each: Option<Summary>,
}

/// CPU time of the calling thread, in seconds.
fn thread_cpu() -> f64 {
    brickcast_store::thread_cpu_time().as_secs_f64()
}

/// Runs the stages; prints a table to `out`.
pub fn run(
    opts: &IoCostOptions,
    out: &mut dyn Write,
    cancel: &AtomicBool,
) -> Result<IoCost, BenchError> {
    let store = Store::open(&opts.store)?;
    let n = store.grid().brick_count();
    let bytes: u64 = store.index().iter().map(|e| e.length).sum();
    let gb = bytes as f64 / 1e9;
    let ty = store.header().voxel_type;
    let mut buf = Vec::new();
    // Warm the page cache, and keep every brick's bytes for the CRC and decode stages.
    let mut all: Vec<Vec<u8>> = Vec::with_capacity(n as usize);
    for b in 0..n {
        store.read_brick_bytes(b, &mut buf)?;
        all.push(buf.clone());
    }
    let (mut read, mut crc, mut decode, mut whole, mut fresh) =
        (vec![], vec![], vec![], vec![], vec![]);
    let (mut mapped, mut mapped_drop, mut mapped_each) = (vec![], vec![], vec![]);
    let mut spare: Option<BrickData> = None;
    for _ in 0..opts.runs.max(1) {
        if cancel.load(Ordering::Relaxed) {
            return Err(BenchError::Interrupted);
        }
        let t = thread_cpu();
        for b in 0..n {
            let e = store.entry(b);
            buf.resize(e.length as usize, 0);
            store
                .storage()
                .read_exact_at(e.offset, &mut buf)
                .map_err(BenchError::io(&opts.store))?;
        }
        read.push((thread_cpu() - t) / gb);

        let t = thread_cpu();
        let mut sum = 0u32;
        for bytes in &all {
            sum ^= crc32fast::hash(bytes);
        }
        std::hint::black_box(sum);
        crc.push((thread_cpu() - t) / gb);

        let t = thread_cpu();
        for bytes in &all {
            let d = BrickData::from_le_bytes_reusing(ty, bytes, spare.take());
            spare = Some(std::hint::black_box(d));
        }
        decode.push((thread_cpu() - t) / gb);

        let t = thread_cpu();
        for b in 0..n {
            let brick = store.read_brick_reusing(b, &mut buf, spare.take())?;
            spare = Some(brick.into_data());
        }
        whole.push((thread_cpu() - t) / gb);

        // What a loader that keeps every brick pays: a fresh buffer each, first touched here.
        let t = thread_cpu();
        let mut kept = Vec::with_capacity(n as usize);
        for b in 0..n {
            kept.push(store.read_brick_reusing(b, &mut buf, None)?);
        }
        fresh.push((thread_cpu() - t) / gb);
        drop(kept);
        crate::machine::release_free_memory();

        if opts.mmap.is_auto() {
            // A fresh mapping each run, so that every page is faulted in again.
            let t = thread_cpu();
            let m = Store::open_with(&opts.store, opts.mmap)?;
            let mut kept = Vec::with_capacity(n as usize);
            for b in 0..n {
                kept.push(m.read_brick_reusing(b, &mut buf, None)?);
            }
            mapped.push((thread_cpu() - t) / gb);
            let t = thread_cpu();
            drop(kept);
            mapped_drop.push((thread_cpu() - t) / gb);
            let t = thread_cpu();
            for b in 0..n {
                std::hint::black_box(m.read_brick_reusing(b, &mut buf, None)?);
            }
            mapped_each.push((thread_cpu() - t) / gb);
        }
    }
    let maybe = |v: &[f64]| (!v.is_empty()).then(|| Summary::of(v));
    let r = IoCost {
        store: opts.store.clone(),
        bricks: n,
        bytes,
        read: Summary::of(&read),
        crc: Summary::of(&crc),
        decode: Summary::of(&decode),
        whole: Summary::of(&whole),
        fresh: Summary::of(&fresh),
        mapped: maybe(&mapped),
        mapped_drop: maybe(&mapped_drop),
        mapped_each: maybe(&mapped_each),
    };
    let p = |out: &mut dyn Write, name: &str, s: &Summary| {
        writeln!(
            out,
            "{name:<28} {:.3} core-s/GB ({:.3}–{:.3}), {:.2} GB/s",
            s.median,
            s.min,
            s.max,
            1.0 / s.median
        )
    };
    let w = |e| BenchError::Print(e);
    writeln!(
        out,
        "machine: {}\nstore: {} ({n} bricks, {:.3} GB stored); one thread, page cache warm; {} runs",
        crate::machine::machine_description(),
        opts.store.display(),
        gb,
        opts.runs.max(1)
    )
    .map_err(w)?;
    p(out, "read (pread, reused buffer)", &r.read).map_err(w)?;
    p(out, "CRC-32 (crc32fast)", &r.crc).map_err(w)?;
    p(out, "decode (LE bytes → voxels)", &r.decode).map_err(w)?;
    p(out, "whole (read_brick_reusing)", &r.whole).map_err(w)?;
    p(out, "whole, fresh buffers, kept", &r.fresh).map_err(w)?;
    if let (Some(m), Some(d), Some(e)) = (&r.mapped, &r.mapped_drop, &r.mapped_each) {
        p(out, "mapped, kept (CRC, no copy)", m).map_err(w)?;
        p(out, "mapped, kept bricks dropped", d).map_err(w)?;
        p(out, "mapped, each dropped at once", e).map_err(w)?;
    }
    if let Some(path) = &opts.json {
        output::write_json(path, &r)?;
    }
    Ok(r)
}

#[cfg(test)]
mod tests {
    use super::*;
    use brickcast_store::{write_store_file, Phantom, VoxelType, WriteOptions};

    #[test]
    fn every_stage_is_timed_over_every_stored_byte() {
        let d = tempfile::tempdir().unwrap();
        let store = d.path().join("p.bcs");
        let mut src = Phantom::new([40, 36, 20], VoxelType::U16, 1);
        write_store_file(
            &store,
            &mut src,
            WriteOptions::default(),
            &mut |_, _| {},
            &AtomicBool::new(false),
        )
        .unwrap();
        let json = d.path().join("io.json");
        let opts = IoCostOptions {
            store: store.clone(),
            runs: 2,
            json: Some(json.clone()),
            // SAFETY: the store is a temporary file of this test, not changed while open.
            mmap: unsafe { MmapChoice::auto() },
        };
        let mut out = Vec::new();
        let r = run(&opts, &mut out, &AtomicBool::new(false)).unwrap();
        let s = Store::open(&store).unwrap();
        assert_eq!(r.bricks, s.grid().brick_count());
        assert_eq!(r.bytes, s.index().iter().map(|e| e.length).sum::<u64>());
        let mapped = [&r.mapped, &r.mapped_drop, &r.mapped_each].map(|m| m.as_ref().unwrap());
        for st in [&r.read, &r.crc, &r.decode, &r.whole, &r.fresh]
            .into_iter()
            .chain(mapped)
        {
            assert_eq!(st.runs, 2);
            assert!(st.median.is_finite() && st.min <= st.median && st.median <= st.max);
        }
        let text = String::from_utf8(out).unwrap();
        assert_eq!(text.matches("core-s/GB").count(), 8, "{text}");
        let v: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
        assert_eq!(v["bricks"], r.bricks);
        // A cancelled run stops before timing anything.
        assert!(matches!(
            run(&opts, &mut Vec::new(), &AtomicBool::new(true)),
            Err(BenchError::Interrupted)
        ));
    }
}
