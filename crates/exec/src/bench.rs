//! Benchmarks that measure, repeat and summarise (medians and min–max), for `brickcast bench`.

use std::io::Cursor;
use std::sync::atomic::AtomicBool;
use std::time::Instant;

use brickcast_render::{render_resident, Camera};
use brickcast_store::{write_store, MemStorage, Store, VolumeSource, WriteOptions};

use crate::conventional::load_all;
use crate::error::ExecError;
use crate::options::RenderOptions;

/// Median, minimum and maximum of a set of measurements.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct Summary {
    pub median: f64,
    pub min: f64,
    pub max: f64,
    pub runs: usize,
}

impl Summary {
    pub fn of(values: &[f64]) -> Summary {
        let mut v = values.to_vec();
        v.sort_by(|a, b| a.total_cmp(b));
        let n = v.len();
        let median = if n == 0 {
            f64::NAN
        } else if n % 2 == 1 {
            v[n / 2]
        } else {
            0.5 * (v[n / 2 - 1] + v[n / 2])
        };
        Summary {
            median,
            min: v.first().copied().unwrap_or(f64::NAN),
            max: v.last().copied().unwrap_or(f64::NAN),
            runs: n,
        }
    }
}

/// One row of the kernel benchmark.
#[derive(Clone, Debug, serde::Serialize)]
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

/// Bricks `source` in memory with `opts`.
pub fn brick_in_memory(
    name: &str,
    source: &mut dyn VolumeSource,
    opts: WriteOptions,
) -> Result<Store<MemStorage>, ExecError> {
    let mut out = Cursor::new(Vec::new());
    write_store(
        &mut out,
        name.as_ref(),
        source,
        opts,
        &mut |_, _| {},
        &AtomicBool::new(false),
    )?;
    Ok(Store::from_storage(MemStorage::new(
        name,
        out.into_inner(),
    ))?)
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
) -> Result<Vec<KernelRow>, ExecError> {
    let h = store.header();
    base.check_store(store)?;
    let (bricks, _) = load_all(store)?;
    let pool = crate::job::thread_pool(threads)?;
    let classifier = base.classifier_for(h)?;
    let kernel = base.kernel_options();
    let mut rows = Vec::new();
    for &v in views {
        let camera = Camera {
            view: v,
            width: size,
            height: size,
            ..base.camera.clone()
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
                return Err(ExecError::Incomplete(missing));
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

/// A one-line description of this machine: CPU model, cores, memory.
pub fn machine_description() -> String {
    let cpu = std::fs::read_to_string("/proc/cpuinfo")
        .ok()
        .and_then(|s| {
            s.lines()
                .find(|l| l.starts_with("model name"))
                .and_then(|l| l.split(':').nth(1))
                .map(|m| m.trim().to_string())
        })
        .unwrap_or_else(|| "unknown CPU".into());
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    let mem = std::fs::read_to_string("/proc/meminfo")
        .ok()
        .and_then(|s| {
            s.lines()
                .find(|l| l.starts_with("MemTotal"))
                .and_then(|l| l.split_whitespace().nth(1))
                .and_then(|kb| kb.parse::<f64>().ok())
        })
        .map(|kb| format!("{:.1} GiB", kb / (1024.0 * 1024.0)))
        .unwrap_or_else(|| "unknown memory".into());
    format!("{cpu}, {cores} cores, {mem}")
}

/// One measured configuration of the end-to-end benchmark.
#[derive(Clone, Debug, serde::Serialize)]
pub struct E2eRow {
    pub volume: String,
    pub view: [f64; 3],
    /// `local` or e.g. `throttle 100MB/s`.
    pub device: String,
    pub runs: usize,
    pub conventional_s: Summary,
    pub program_s: Summary,
    pub data_s: Summary,
    /// The paper's optimal bound per run: data's first-brick read time plus the larger of the
    /// memory-resident render time and the time to load the remaining bricks (the conventional
    /// run's render time, and its load time less that first brick, from the same round).
    pub bound_s: Summary,
    /// Medians of per-run ratios.
    pub data_over_bound: f64,
    pub data_over_conventional: f64,
    pub program_over_data: f64,
    /// Medians of the conventional run's parts.
    pub load_s: f64,
    pub render_s: f64,
    pub first_read_s: f64,
    pub bytes: u64,
}

/// Renders `path` cold with each mode, `runs` rounds (modes interleaved within a round), and
/// summarises. `io` gives the device emulation (its `cold` is forced on).
pub fn bench_e2e(
    name: &str,
    path: &std::path::Path,
    view: [f64; 3],
    device: &str,
    io: &crate::job::IoOptions,
    runs: usize,
    base: &RenderOptions,
) -> Result<E2eRow, ExecError> {
    use crate::job::{open_with, render};
    use crate::options::Mode;
    let io = crate::job::IoOptions {
        cold: true,
        ..io.clone()
    };
    let mut conv = Vec::new();
    let mut prog = Vec::new();
    let mut data = Vec::new();
    let mut bound = Vec::new();
    let (mut r_do_b, mut r_do_c, mut r_po_d) = (Vec::new(), Vec::new(), Vec::new());
    let (mut loads, mut renders, mut firsts) = (Vec::new(), Vec::new(), Vec::new());
    let mut bytes = 0;
    let raw = brickcast_store::input::RawOptions::default();
    for round in 0..runs {
        let mut stats = Vec::new();
        // Rotate the mode order per round so drift does not favour one mode.
        let mut modes = [Mode::Conventional, Mode::Program, Mode::Data];
        modes.rotate_left(round % 3);
        for mode in modes {
            let mut opts = base.clone();
            opts.mode = mode;
            opts.camera.view = view;
            let started = Instant::now();
            let (store, _) = open_with(path, &raw, WriteOptions::default(), &io)?;
            let (_, s) = render(&store, &opts, started)?;
            bytes = s.bytes_read;
            stats.push((mode, s));
        }
        let get = |m: Mode| {
            stats
                .iter()
                .find(|(x, _)| *x == m)
                .map(|(_, s)| s.clone())
                .expect("mode ran")
        };
        let (c, p, d) = (get(Mode::Conventional), get(Mode::Program), get(Mode::Data));
        // Remaining load: the conventional (large sequential reads) load time less one brick.
        let b = d.first_read_s + c.render_s.max(c.load_s - d.first_read_s);
        conv.push(c.total_s);
        prog.push(p.total_s);
        data.push(d.total_s);
        bound.push(b);
        r_do_b.push(d.total_s / b);
        r_do_c.push(d.total_s / c.total_s);
        r_po_d.push(p.total_s / d.total_s);
        loads.push(c.load_s);
        renders.push(c.render_s);
        firsts.push(d.first_read_s);
    }
    Ok(E2eRow {
        volume: name.into(),
        view,
        device: device.into(),
        runs,
        conventional_s: Summary::of(&conv),
        program_s: Summary::of(&prog),
        data_s: Summary::of(&data),
        bound_s: Summary::of(&bound),
        data_over_bound: Summary::of(&r_do_b).median,
        data_over_conventional: Summary::of(&r_do_c).median,
        program_over_data: Summary::of(&r_po_d).median,
        load_s: Summary::of(&loads).median,
        render_s: Summary::of(&renders).median,
        first_read_s: Summary::of(&firsts).median,
        bytes,
    })
}
