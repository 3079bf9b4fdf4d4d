//! `brickcast bench kernel`: memory-resident ray casting speed, per kernel and thread count.

use std::io::{Cursor, Write};
use std::path::PathBuf;
use std::sync::atomic::AtomicBool;
use std::time::Instant;

use brickcast_exec::{load_all, thread_pool, ExecError, RenderOptions, MIN_SHADING_HALO};
use brickcast_render::{render_resident, BlinnPhong, Camera, Simd};
use brickcast_store::{
    write_store, Levels, MemStorage, Store, VolumeSource, VoxelType, WriteOptions, DEFAULT_HALO,
};

use crate::datasets::{self, phantom_name, DataDir};
use crate::error::from_write;
use crate::{output, BenchError, Summary};

/// One row of the kernel benchmark.
#[derive(Clone, Debug, serde::Serialize, serde::Deserialize)]
pub struct KernelRow {
    pub volume: String,
    pub dims: [u64; 3],
    pub voxel_type: String,
    pub brick: u32,
    pub view: [f64; 3],
    pub width: u32,
    pub height: u32,
    pub threads: usize,
    /// The kernel that ran (`scalar`, `avx2`, `avx512`).
    pub kernel: String,
    pub samples: u64,
    /// Render seconds per run.
    pub seconds: Summary,
    /// Samples per second per thread (from each run's time).
    pub msamples_per_s_per_thread: Summary,
}

/// What `bench kernel` measures.
#[derive(Clone, Debug, PartialEq)]
pub struct KernelOptions {
    /// Timed runs per case, after one warm-up (at least 1).
    pub runs: usize,
    /// Render threads; `None` measures 1 thread and every core.
    pub threads: Option<usize>,
    /// Image size (square).
    pub size: u32,
    /// Brick size of every store.
    pub brick: u32,
    /// Sizes of the generated phantoms, each in every voxel type of `types`.
    pub phantoms: Vec<u64>,
    pub types: Vec<VoxelType>,
    /// Kernels to compare; those this CPU cannot run are skipped with a note.
    pub kernels: Vec<Simd>,
    /// The shared data directory (default: located, see [`DataDir::locate`]); the embryo and
    /// CThead are added when there is one.
    pub data: Option<PathBuf>,
    /// Gradient shading (stores get a halo of 2).
    pub shading: bool,
    /// Also write the rows as JSON here.
    pub json: Option<PathBuf>,
}

impl KernelOptions {
    /// The command line that runs this benchmark.
    pub fn command(&self) -> String {
        let list = |v: Vec<String>| v.join(",");
        format!(
            "brickcast bench kernel --runs {} --size {} --brick {} --phantoms {} --types {} --kernels {}{}",
            self.runs,
            self.size,
            self.brick,
            list(self.phantoms.iter().map(u64::to_string).collect()),
            list(self.types.iter().map(VoxelType::to_string).collect()),
            list(self.kernels.iter().map(|k| k.name().to_string()).collect()),
            if self.shading { " --shading" } else { "" }
        )
    }
}

/// The views every kernel case renders.
pub const VIEWS: [[f64; 3]; 2] = [[0.0, 0.0, 1.0], [1.0, 1.0, 1.0]];

/// Runs `bench kernel`, printing a table to `out` (and the rows as JSON to `opts.json`).
pub fn run(opts: &KernelOptions, out: &mut dyn Write) -> Result<Vec<KernelRow>, BenchError> {
    if let Some(p) = &opts.json {
        output::check_output(p, "rows")?;
    }
    let data = DataDir::locate(opts.data.as_deref())?;
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    let thread_counts = match opts.threads {
        Some(t) => vec![t],
        None if cores > 1 => vec![1, cores],
        None => vec![1],
    };
    let p = |out: &mut dyn Write, line: String| writeln!(out, "{line}").map_err(BenchError::Print);
    p(
        out,
        format!("machine: {}", crate::machine::machine_description()),
    )?;
    p(out, format!("command: {}", opts.command()))?;
    let mut kernels = Vec::new();
    for &k in &opts.kernels {
        if k.available() {
            kernels.push(k);
        } else {
            p(
                out,
                format!(
                    "(kernel {} is not supported by this CPU: skipped)",
                    k.name()
                ),
            )?;
        }
    }
    if kernels.is_empty() {
        let names: Vec<&str> = opts.kernels.iter().map(|k| k.name()).collect();
        return Err(BenchError::NoKernel(names.join(",")));
    }
    p(
        out,
        format!(
            "memory-resident render time only; median and min–max over {} runs after 1 warm-up",
            opts.runs
        ),
    )?;
    let write = WriteOptions {
        brick: opts.brick,
        halo: if opts.shading {
            MIN_SHADING_HALO
        } else {
            DEFAULT_HALO
        },
        levels: Levels::Count(0),
        ..WriteOptions::default()
    };
    let mut base = RenderOptions::default();
    base.frame.shading = opts.shading.then(BlinnPhong::default);
    let mut names: Vec<String> = opts
        .phantoms
        .iter()
        .flat_map(|&n| opts.types.iter().map(move |&ty| phantom_name(n, ty)))
        .collect();
    if data.is_some() {
        names.insert(1.min(names.len()), "embryo".into());
        names.insert(2.min(names.len()), "cthead".into());
    } else {
        p(
            out,
            "(../shared/data not found: the embryo and CThead volumes are skipped)".into(),
        )?;
    }
    // Open every volume before measuring any, so a bad name fails at once.
    let volumes = names
        .into_iter()
        .map(|n| datasets::source(&n, data.as_ref()).map(|s| (n, s)))
        .collect::<Result<Vec<_>, _>>()?;
    p(
        out,
        format!(
            "{:<14} {:>13} {:>6} {:>9} {:>7} {:>7} {:>12} {:>22}",
            "volume", "dims", "brick", "view", "kernel", "threads", "render s", "Msamples/s/thread"
        ),
    )?;
    let mut rows = Vec::new();
    for (name, mut src) in volumes {
        let store = brick_in_memory(&name, &mut *src, write)?;
        for &t in &thread_counts {
            for &k in &kernels {
                let mut base = base.clone();
                base.frame.simd = k;
                for r in bench_kernel(&name, &store, &VIEWS, opts.size, t, opts.runs, &base)? {
                    let d = r.dims;
                    let m = &r.msamples_per_s_per_thread;
                    p(
                        out,
                        format!(
                            "{:<14} {:>13} {:>6} {:>9} {:>7} {:>7} {:>12.4} {:>8.1} ({:.1}–{:.1})",
                            r.volume,
                            format!("{}x{}x{}", d[0], d[1], d[2]),
                            r.brick,
                            crate::format::view(r.view),
                            r.kernel,
                            r.threads,
                            r.seconds.median,
                            m.median,
                            m.min,
                            m.max
                        ),
                    )?;
                    rows.push(r);
                }
            }
        }
    }
    if let Some(p) = &opts.json {
        output::write_json(p, &rows)?;
    }
    Ok(rows)
}

/// Bricks `source` in memory with `opts`, refusing (instead of aborting on allocation) a
/// store larger than the memory this machine has available.
pub fn brick_in_memory(
    name: &str,
    source: &mut dyn VolumeSource,
    opts: WriteOptions,
) -> Result<Store<MemStorage>, BenchError> {
    let bytes = datasets::store_bytes(name, source, opts)?;
    let too_large = |available| BenchError::TooLarge {
        volume: name.into(),
        bytes,
        available,
    };
    if let Some(available) = available_memory() {
        if bytes > available {
            return Err(too_large(available));
        }
    }
    let mut buf = Vec::new();
    let len = usize::try_from(bytes).map_err(|_| too_large(0))?;
    buf.try_reserve_exact(len).map_err(|_| too_large(0))?;
    let mut out = Cursor::new(buf);
    write_store(
        &mut out,
        name.as_ref(),
        source,
        opts,
        &mut |_, _| {},
        &AtomicBool::new(false),
    )
    .map_err(from_write)?;
    Ok(Store::from_storage(MemStorage::new(
        name,
        out.into_inner(),
    ))?)
}

/// `MemAvailable` of `/proc/meminfo`, in bytes.
fn available_memory() -> Option<u64> {
    let s = std::fs::read_to_string("/proc/meminfo").ok()?;
    let kb = s
        .lines()
        .find(|l| l.starts_with("MemAvailable"))?
        .split_whitespace()
        .nth(1)?
        .parse::<u64>()
        .ok()?;
    kb.checked_mul(1024)
}

/// Memory-resident kernel speed: renders `store` `runs` times per view after one warm-up,
/// on a pool of `threads` threads, timing only the ray casting.
pub fn bench_kernel(
    name: &str,
    store: &Store<MemStorage>,
    views: &[[f64; 3]],
    size: u32,
    threads: usize,
    runs: usize,
    base: &RenderOptions,
) -> Result<Vec<KernelRow>, BenchError> {
    let h = store.header();
    base.frame.check_store(store)?;
    let (bricks, _) = load_all(store)?;
    let pool = thread_pool(threads)?;
    let classifier = base.frame.classifier_for(h, 1)?;
    let kernel = base.frame.kernel_options();
    let mut rows = Vec::new();
    for &v in views {
        let camera = Camera {
            view: v,
            width: size,
            height: size,
            ..base.frame.camera.clone()
        };
        let view = camera.view(h.dims, h.spacing)?;
        let mut secs = Vec::new();
        let mut samples = 0;
        for run in 0..=runs {
            let t = Instant::now();
            let (_, counters, missing) = pool
                .install(|| render_resident(&view, store.grid(), &bricks, &classifier, &kernel));
            let dt = t.elapsed().as_secs_f64();
            if !missing.is_empty() {
                return Err(ExecError::Incomplete(missing).into());
            }
            samples = counters.samples;
            if run > 0 {
                secs.push(dt);
            }
        }
        let rates: Vec<f64> = secs
            .iter()
            .map(|s| samples as f64 / s / threads as f64 / 1e6)
            .collect();
        rows.push(KernelRow {
            volume: name.into(),
            dims: h.dims,
            voxel_type: h.voxel_type.to_string(),
            brick: h.brick,
            view: v,
            width: size,
            height: size,
            threads,
            kernel: kernel.kernel(&classifier, h.voxel_type).name().into(),
            samples,
            seconds: Summary::of(&secs),
            msamples_per_s_per_thread: Summary::of(&rates),
        });
    }
    Ok(rows)
}

#[cfg(test)]
mod tests {
    use super::*;
    use brickcast_store::Phantom;

    fn opts() -> KernelOptions {
        KernelOptions {
            runs: 1,
            threads: Some(1),
            size: 16,
            brick: 8,
            phantoms: vec![16],
            types: vec![VoxelType::U8, VoxelType::U16],
            kernels: vec![Simd::Scalar],
            data: Some(PathBuf::from("/nonexistent/bench-kernel-test")),
            shading: false,
            json: None,
        }
    }

    #[test]
    fn a_missing_data_dir_is_an_error() {
        let mut out = Vec::new();
        let e = run(&opts(), &mut out).unwrap_err().to_string();
        assert!(
            e.contains("bench-kernel-test") && e.contains("volumes.json"),
            "{e}"
        );
    }

    #[test]
    fn rows_for_every_volume_kernel_and_view() {
        let d = crate::test_data::tiny_data();
        let json = d.path().join("rows.json");
        let o = KernelOptions {
            data: Some(d.path().to_path_buf()),
            json: Some(json.clone()),
            shading: true,
            ..opts()
        };
        let mut out = Vec::new();
        let rows = run(&o, &mut out).unwrap();
        let text = String::from_utf8(out).unwrap();
        assert_eq!(
            o.command(),
            "brickcast bench kernel --runs 1 --size 16 --brick 8 --phantoms 16 --types u8,u16 --kernels scalar --shading"
        );
        assert!(
            text.contains(&format!("command: {}", o.command())),
            "{text}"
        );
        // The shared volumes go second and third, as they always have.
        let names: Vec<&str> = rows.iter().map(|r| r.volume.as_str()).collect();
        assert_eq!(
            names,
            [
                "phantom16",
                "phantom16",
                "embryo",
                "embryo",
                "cthead",
                "cthead",
                "phantom16-u16",
                "phantom16-u16"
            ]
        );
        assert!(rows.iter().all(|r| r.kernel == "scalar" && r.samples > 0));
        assert_eq!(rows[4].dims, [8, 8, 4]);
        let back: Vec<KernelRow> =
            serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
        assert_eq!(back.len(), rows.len());
        // One table line per row, after the header.
        let table_rows = text
            .lines()
            .filter(|l| l.split_whitespace().nth(4) == Some("scalar"));
        assert_eq!(table_rows.count(), rows.len());
    }

    #[test]
    fn a_missing_shared_volume_fails_before_measuring() {
        let d = tempfile::tempdir().unwrap();
        std::fs::write(d.path().join("volumes.json"), "[]").unwrap();
        let o = KernelOptions {
            data: Some(d.path().to_path_buf()),
            ..opts()
        };
        let mut out = Vec::new();
        let e = run(&o, &mut out).unwrap_err().to_string();
        assert!(e.contains("unknown benchmark volume `embryo`"), "{e}");
        assert!(!String::from_utf8(out).unwrap().contains("phantom16 "));
    }

    #[test]
    fn samples_are_counted_and_timed() {
        let mut src = Phantom::new([24; 3], VoxelType::U8, 1);
        let store = brick_in_memory("p", &mut src, WriteOptions::default()).unwrap();
        let rows = bench_kernel("p", &store, &VIEWS, 32, 1, 2, &RenderOptions::default()).unwrap();
        assert_eq!(rows.len(), 2);
        for r in &rows {
            assert!(r.samples > 0);
            assert_eq!(r.seconds.runs, 2);
            assert!(r.msamples_per_s_per_thread.median > 0.0);
            assert_eq!(r.kernel, Simd::Auto.resolve().name());
        }
    }

    #[test]
    fn a_store_too_large_for_memory_is_refused() {
        let mut src = Phantom::new([1 << 20; 3], VoxelType::U8, 1);
        let e = brick_in_memory("huge", &mut src, WriteOptions::default())
            .err()
            .unwrap()
            .to_string();
        assert!(
            e.contains("huge") && e.contains("does not fit in memory"),
            "{e}"
        );
    }
}
