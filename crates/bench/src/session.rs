//! `brickcast bench session`: the long-lived renderer on a large store — a turntable through
//! one renderer against the memory-resident conventional render of the same views, peak
//! memory under a budget, the first progressive image from a cold store, and how fast a
//! cancel stops a frame.

use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::atomic::AtomicBool;
use std::time::{Duration, Instant};

use brickcast_exec::{
    human_bytes, CancelToken, FrameRequest, Mode, Renderer, SessionOptions, DEFAULT_READERS,
};
use brickcast_render::{TransferFunction, ValueRange};
use brickcast_store::{pagecache, write_store_file, Phantom, Store, VoxelType, WriteOptions};

use crate::format::bytes_name;
use crate::{output, BenchError, Summary};

/// What `bench session` measures.
#[derive(Clone, Debug, PartialEq)]
pub struct SessionBenchOptions {
    /// The store; `None`: a generated phantom of `dims` (u16) in `dir`, made once.
    pub store: Option<PathBuf>,
    pub dims: [u64; 3],
    pub dir: PathBuf,
    /// Image size (square).
    pub size: u32,
    /// Frames of the turntable.
    pub frames: u32,
    /// Session budgets to run the turntable with (`None`: unbounded).
    pub memory: Vec<Option<u64>>,
    /// The starting view direction.
    pub view: [f64; 3],
    /// Transfer function: a preset name or a file, with an optional range.
    pub tf: String,
    pub tf_range: Option<[f64; 2]>,
    /// Repeats of the cold progressive start and cancels at random points.
    pub runs: usize,
    pub cancels: usize,
    pub json: Option<PathBuf>,
}

/// One turntable run.
#[derive(Clone, Debug, serde::Serialize)]
pub struct TurntableRow {
    /// Session budget in bytes (0: unbounded).
    pub memory: u64,
    /// Seconds per frame, frames 2..N (the first frame reads the store).
    pub frame_s: Summary,
    /// The first frame.
    pub first_frame_s: f64,
    /// The memory-resident conventional render of the same views, frames 2..N.
    pub resident_s: Summary,
    /// Median over frames 2..N of frame / resident (same view, measured back to back).
    pub ratio: f64,
    /// Bytes read over frames 2..N.
    pub bytes_read: u64,
    /// Peak resident set size over the turntable, minus the process's before it (bytes).
    pub peak_rss: u64,
    /// Peak RSS minus the budget (bytes; the target is at most 96 MiB).
    pub rss_over_budget: i64,
}

/// Everything `bench session` measured.
#[derive(Clone, Debug, serde::Serialize)]
pub struct SessionBenchResult {
    pub machine: String,
    pub command: String,
    pub store: String,
    pub store_bytes: u64,
    pub levels: u32,
    pub turntables: Vec<TurntableRow>,
    /// Opening the store cold and the first progressive image, seconds.
    pub first_progressive_s: Summary,
    /// The level of that first image.
    pub first_level: u32,
    /// From `cancel()` to the render returning, seconds.
    pub cancel_latency_s: Summary,
}

impl SessionBenchOptions {
    /// The command line that runs this benchmark.
    pub fn command(&self) -> String {
        let mem: Vec<String> = self
            .memory
            .iter()
            .map(|m| m.map_or("unbounded".into(), bytes_name))
            .collect();
        let store = match &self.store {
            Some(p) => format!("--store {}", p.display()),
            None => format!("--dims {},{},{}", self.dims[0], self.dims[1], self.dims[2]),
        };
        format!(
            "brickcast bench session {store} --size {} --frames {} --memory {} --tf {}{} --runs {} --cancels {}",
            self.size,
            self.frames,
            mem.join(","),
            self.tf,
            self.tf_range
                .map_or(String::new(), |r| format!(" --tf-range {},{}", r[0], r[1])),
            self.runs,
            self.cancels
        )
    }
}

/// Runs `bench session`, printing a report to `out`.
pub fn run(
    opts: &SessionBenchOptions,
    out: &mut dyn Write,
    cancel: &AtomicBool,
) -> Result<SessionBenchResult, BenchError> {
    if let Some(p) = &opts.json {
        output::check_output(p, "results")?;
    }
    let p = |out: &mut dyn Write, line: String| writeln!(out, "{line}").map_err(BenchError::Print);
    let path = match &opts.store {
        Some(p) => p.clone(),
        None => prepare(opts, cancel)?,
    };
    let store = Store::open(&path)?;
    let frame = base_frame(opts)?;
    p(
        out,
        format!("machine: {}", crate::machine::machine_description()),
    )?;
    p(out, format!("command: {}", opts.command()))?;
    p(
        out,
        format!(
            "store: {} ({}, {} levels); the page cache is warm except where it says cold",
            path.display(),
            human_bytes(store.file_size()),
            store.level_count()
        ),
    )?;
    let mut turntables = Vec::new();
    for &memory in &opts.memory {
        let peak_rss = turntable_rss(&store, &frame, opts, memory)?;
        let row = turntable(&store, &frame, opts, memory, peak_rss)?;
        p(
            out,
            format!(
                "turntable, memory {:>9}: frames 2–{} {:.4} s ({:.4}–{:.4}), first {:.3} s; memory-resident conventional {:.4} s; ratio {:.3}; {} read after frame 1; peak RSS {} ({:+.0} MiB over the budget)",
                memory.map_or("unbounded".into(), bytes_name),
                opts.frames,
                row.frame_s.median,
                row.frame_s.min,
                row.frame_s.max,
                row.first_frame_s,
                row.resident_s.median,
                row.ratio,
                human_bytes(row.bytes_read),
                human_bytes(row.peak_rss),
                row.rss_over_budget as f64 / (1u64 << 20) as f64,
            ),
        )?;
        turntables.push(row);
    }
    let (first_progressive_s, first_level) = first_progressive(&path, &frame, opts)?;
    p(
        out,
        format!(
            "first progressive image from a cold store (open included): {:.4} s ({:.4}–{:.4}), level {first_level}",
            first_progressive_s.median, first_progressive_s.min, first_progressive_s.max
        ),
    )?;
    let cancel_latency_s = cancel_latency(&store, &frame, opts)?;
    p(
        out,
        format!(
            "cancel latency over {} cancels at random points: median {:.2} ms, max {:.2} ms",
            cancel_latency_s.runs,
            cancel_latency_s.median * 1e3,
            cancel_latency_s.max * 1e3
        ),
    )?;
    let result = SessionBenchResult {
        machine: crate::machine::machine_description(),
        command: opts.command(),
        store: path.display().to_string(),
        store_bytes: store.file_size(),
        levels: store.level_count(),
        turntables,
        first_progressive_s,
        first_level,
        cancel_latency_s,
    };
    if let Some(p) = &opts.json {
        output::write_json(p, &result)?;
    }
    Ok(result)
}

/// The generated store, made once.
fn prepare(opts: &SessionBenchOptions, cancel: &AtomicBool) -> Result<PathBuf, BenchError> {
    let [x, y, z] = opts.dims;
    std::fs::create_dir_all(&opts.dir).map_err(BenchError::io(&opts.dir))?;
    let path = opts.dir.join(format!("session-{x}x{y}x{z}-u16.bcs"));
    if Store::open(&path).is_ok() {
        return Ok(path);
    }
    eprintln!("preparing {} ...", path.display());
    let mut src = Phantom::new(opts.dims, VoxelType::U16, 1);
    write_store_file(
        &path,
        &mut src,
        WriteOptions::default(),
        &mut |_, _| {},
        cancel,
    )?;
    Ok(path)
}

/// The frame every measurement starts from.
fn base_frame(opts: &SessionBenchOptions) -> Result<FrameRequest, BenchError> {
    let mut frame = FrameRequest::default();
    frame.camera.width = opts.size;
    frame.camera.height = opts.size;
    frame.camera.view = opts.view;
    let (tf, range) = match TransferFunction::named(&opts.tf) {
        Some(tf) => (tf, None),
        None => {
            let (tf, r) = TransferFunction::from_file(Path::new(&opts.tf))?;
            (tf, r)
        }
    };
    frame.transfer = tf;
    frame.range = opts
        .tf_range
        .or(range)
        .map(|[lo, hi]| ValueRange { lo, hi });
    Ok(frame)
}

/// Frame `i` of `n` of the turntable: the view turned by 360°·i/n about the camera's up.
fn turn(frame: &FrameRequest, i: u32, n: u32) -> FrameRequest {
    let mut f = frame.clone();
    f.camera.azimuth = 360.0 * i as f64 / n as f64;
    f
}

/// Peak RSS of a turntable on a fresh renderer with `memory`, above the process's before.
fn turntable_rss(
    store: &Store,
    frame: &FrameRequest,
    opts: &SessionBenchOptions,
    memory: Option<u64>,
) -> Result<u64, BenchError> {
    crate::machine::release_free_memory();
    crate::machine::reset_peak_rss();
    let before = crate::machine::rss().unwrap_or(0);
    {
        let r = Renderer::new(store.clone(), session(memory))?;
        for i in 0..opts.frames {
            r.render(&turn(frame, i, opts.frames), &CancelToken::new())?;
        }
    }
    let peak = crate::machine::peak_rss().unwrap_or(0);
    crate::machine::release_free_memory();
    Ok(peak.saturating_sub(before))
}

fn session(memory: Option<u64>) -> SessionOptions {
    SessionOptions {
        memory,
        readers: DEFAULT_READERS,
        ..SessionOptions::default()
    }
}

/// The turntable through one renderer, each frame followed by the memory-resident
/// conventional render of the same view (a second renderer that holds every brick).
fn turntable(
    store: &Store,
    frame: &FrameRequest,
    opts: &SessionBenchOptions,
    memory: Option<u64>,
    peak_rss: u64,
) -> Result<TurntableRow, BenchError> {
    let resident = Renderer::new(store.clone(), session(None))?;
    let conventional = |f: &FrameRequest| FrameRequest {
        mode: Mode::Conventional,
        ..f.clone()
    };
    // Load every brick the views need once.
    resident.render(&conventional(frame), &CancelToken::new())?;
    let r = Renderer::new(store.clone(), session(memory))?;
    let (mut times, mut base, mut ratios) = (Vec::new(), Vec::new(), Vec::new());
    let mut first = 0.0;
    let mut bytes = 0;
    for i in 0..opts.frames {
        let f = turn(frame, i, opts.frames);
        let t = Instant::now();
        let (_, stats) = r.render(&f, &CancelToken::new())?;
        let s = t.elapsed().as_secs_f64();
        let t = Instant::now();
        resident.render(&conventional(&f), &CancelToken::new())?;
        let m = t.elapsed().as_secs_f64();
        if i == 0 {
            first = s;
        } else {
            times.push(s);
            base.push(m);
            ratios.push(s / m);
            bytes += stats.bytes_read;
        }
    }
    let budget = memory.unwrap_or(0) as i64;
    Ok(TurntableRow {
        memory: memory.unwrap_or(0),
        frame_s: Summary::of(&times),
        first_frame_s: first,
        resident_s: Summary::of(&base),
        ratio: crate::summary::median(&ratios),
        bytes_read: bytes,
        peak_rss,
        rss_over_budget: if memory.is_some() {
            peak_rss as i64 - budget
        } else {
            0
        },
    })
}

/// Opening the store after evicting it from the page cache, through the first progressive
/// pass.
fn first_progressive(
    path: &Path,
    frame: &FrameRequest,
    opts: &SessionBenchOptions,
) -> Result<(Summary, u32), BenchError> {
    let mut times = Vec::new();
    let mut level = 0;
    for _ in 0..opts.runs.max(1) {
        pagecache::evict(path).map_err(BenchError::io(path))?;
        let t = Instant::now();
        let store = Store::open(path)?;
        let r = Renderer::new(store, session(None))?;
        let first = std::sync::Mutex::new(None);
        r.render_progressive(frame, &CancelToken::new(), |l, _, _| {
            let mut f = first.lock().unwrap_or_else(|p| p.into_inner());
            if f.is_none() {
                *f = Some((t.elapsed().as_secs_f64(), l));
            }
        })?;
        let (s, l) = first
            .into_inner()
            .unwrap_or_else(|p| p.into_inner())
            .expect("a progressive render has a pass");
        times.push(s);
        level = l;
    }
    Ok((Summary::of(&times), level))
}

/// Cancels at random points of frames and measures how soon the render returns.
fn cancel_latency(
    store: &Store,
    frame: &FrameRequest,
    opts: &SessionBenchOptions,
) -> Result<Summary, BenchError> {
    // A budget that makes frames read: each frame does real work of every kind.
    let r = Renderer::new(store.clone(), session(Some(256 << 20)))?;
    let t = Instant::now();
    r.render(frame, &CancelToken::new())?;
    let full = t.elapsed();
    let mut seed = 0x2545_f491_4f6c_dd1du64;
    let mut latencies = Vec::new();
    let mut tries = 0;
    while latencies.len() < opts.cancels && tries < 10 * opts.cancels.max(1) {
        tries += 1;
        seed ^= seed << 13;
        seed ^= seed >> 7;
        seed ^= seed << 17;
        let at = full.mul_f64((seed >> 11) as f64 / (1u64 << 53) as f64);
        let f = turn(frame, tries as u32, 37);
        let token = CancelToken::new();
        let canceller = {
            let token = token.clone();
            std::thread::spawn(move || {
                std::thread::sleep(at);
                let t = Instant::now();
                token.cancel();
                t
            })
        };
        let result = r.render(&f, &token);
        let returned = Instant::now();
        let cancelled_at = canceller
            .join()
            .expect("the cancelling thread does not panic");
        if result.is_err() && returned > cancelled_at {
            latencies.push(returned.duration_since(cancelled_at).as_secs_f64());
        }
        std::thread::sleep(Duration::from_millis(5));
    }
    Ok(Summary::of(&latencies))
}
