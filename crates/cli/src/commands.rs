//! Each subcommand: turn arguments into library calls and print the result.
//!
//! Everything printed goes through [`print_out`] (the `out!`/`outln!` macros: standard output,
//! where a failed write is an error, never a panic) or [`print_err`] (`note!`: standard error,
//! best effort).

use std::fmt;
use std::io::{self, Write};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::Instant;

use anyhow::{anyhow, bail, Context, Result};
use brickcast_bench::{e2e::E2eOptions, kernel::KernelOptions, paper::PaperOptions, BenchError};
use brickcast_exec::{
    open_with, render_orbit, CancelToken, ExecError, FrameRequest, IoOptions, LevelChoice, Orbit,
    OrbitAxis, Renderer, SessionOptions, MIN_SHADING_HALO,
};
use brickcast_formats::InputOptions;
use brickcast_render::{
    AnimationFormat, AnimationWriter, BlinnPhong, Camera, Compositing, FrameShape, Image,
    Projection, TransferFunction, ValueRange, NAMED_MAPS,
};
use brickcast_store::input::RawOptions;
use brickcast_store::{
    check_output, memory_bound, write_store_file, MmapChoice, Phantom, Store, VolumeSource,
    VoxelType, WriteError, WriteOptions, DEFAULT_HALO,
};
use indicatif::{ProgressBar, ProgressStyle};

use crate::args::*;

/// Marker error: the user interrupted the command (exit code 130).
#[derive(Debug)]
pub struct Interrupted;
impl std::fmt::Display for Interrupted {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("interrupted; nothing was written")
    }
}
impl std::error::Error for Interrupted {}

/// Marker error: standard output is a pipe nobody reads any more (`brickcast info s.bcs |
/// head -1`). The command stops there and exits quietly with status 0, as `rg` and `fd` do:
/// the reader has what it wanted, and every file output is complete before anything is
/// printed about it.
#[derive(Debug)]
pub struct BrokenPipe;
impl std::fmt::Display for BrokenPipe {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("standard output: broken pipe")
    }
}
impl std::error::Error for BrokenPipe {}

/// Writes to standard output and flushes. A closed pipe is [`BrokenPipe`]; any other failure
/// (a full disk, a closed descriptor) is one error line naming standard output.
pub fn print_out(args: fmt::Arguments<'_>) -> Result<()> {
    let mut out = io::stdout().lock();
    out.write_fmt(args)
        .and_then(|()| out.flush())
        .map_err(|e| match e.kind() {
            io::ErrorKind::BrokenPipe => anyhow::Error::new(BrokenPipe),
            _ => anyhow!("standard output: cannot write: {e}"),
        })
}

/// Writes to standard error, best effort: if even that fails there is nobody left to tell.
pub fn print_err(args: fmt::Arguments<'_>) {
    let mut err = io::stderr().lock();
    let _ = err.write_fmt(args).and_then(|()| err.flush());
}

/// `print!` through [`print_out`], returning its error from the enclosing function.
macro_rules! out {
    ($($t:tt)*) => {
        $crate::commands::print_out(format_args!($($t)*))?
    };
}

/// `println!` through [`print_out`], returning its error from the enclosing function.
macro_rules! outln {
    ($($t:tt)*) => {
        $crate::commands::print_out(format_args!("{}\n", format_args!($($t)*)))?
    };
}

/// `eprintln!` through [`print_err`].
macro_rules! note {
    ($($t:tt)*) => {
        $crate::commands::print_err(format_args!("{}\n", format_args!($($t)*)))
    };
}

/// A number for a message or a report: as `{}` prints it where that is short, else in
/// scientific notation (`{}` writes every digit: 301 characters for 1e300).
pub fn num(v: f64) -> String {
    if v == 0.0 || !v.is_finite() || (1e-4..1e15).contains(&v.abs()) {
        format!("{v}")
    } else {
        format!("{v:e}")
    }
}

pub fn run(cli: Cli) -> Result<()> {
    match cli.command {
        Command::Demo(a) => demo(a),
        Command::Convert(a) => convert(a),
        Command::Info(a) => info(a),
        Command::Render(a) => render_cmd(*a),
        Command::Orbit(a) => orbit_cmd(*a),
        Command::Generate(a) => generate(a),
        Command::Export(a) => export_cmd(a),
        Command::Bench(BenchCommand::Kernel(a)) => bench_kernel_cmd(a),
        Command::Bench(BenchCommand::E2e(a)) => bench_e2e_cmd(a),
        Command::Bench(BenchCommand::Paper(a)) => bench_paper_cmd(a),
        Command::Bench(BenchCommand::Session(a)) => bench_session_cmd(a),
        Command::Bench(BenchCommand::Io(a)) => bench_io_cmd(a),
        Command::Serve(a) => serve_cmd(a),
    }
}

fn raw_options(a: &RawArgs) -> InputOptions {
    InputOptions {
        raw: RawOptions {
            dims: a.dims.map(|d| d.0),
            voxel_type: a.dtype,
            spacing: a.spacing.map(|s| s.0),
            byte_order: a.byte_order,
        },
        zarr_level: a.zarr_level,
        channel: a.channel,
        time: a.time,
        series: a.series.clone(),
    }
}

/// The I/O options of `a` for a store at `input` rendered under `budget` (bytes of bricks).
fn io_options(a: &IoArgs, input: &Path, budget: Option<u64>) -> IoOptions {
    IoOptions {
        cold: a.cold,
        direct: a.direct,
        throttle: a.io_throttle.map(|b| b.0),
        latency: a.io_latency.map(|l| l.0),
        mmap: mmap_choice(
            a.no_mmap,
            budget,
            std::slice::from_ref(&input.to_path_buf()),
        ),
    }
}

/// Whether to map the store files `paths` rendered under `budget`: unless `--no-mmap`, or a
/// budget smaller than a file (mapped pages count in the process's resident memory, and the
/// pages around the bricks read stay mapped: docs/performance.md § Mapped bricks; under such a
/// budget bricks are read into recycled buffers, the cheap path without mapping).
fn mmap_choice(no_mmap: bool, budget: Option<u64>, paths: &[PathBuf]) -> MmapChoice {
    let larger =
        |p: &PathBuf| budget.is_some_and(|b| std::fs::metadata(p).is_ok_and(|m| m.len() > b));
    if no_mmap || paths.iter().any(larger) {
        MmapChoice::never()
    } else {
        mmap_auto()
    }
}

/// Mapping store files for rendering (bricks read in place from the page cache).
fn mmap_auto() -> MmapChoice {
    // SAFETY: brickcast never modifies or truncates a store in place: its store writers
    // (`convert`, `generate`, `demo`, all through `write_store_file`) write a temporary file
    // and rename it over the old one, which leaves a mapping of the old file intact. A store
    // changed in place by another program while brickcast renders it breaks this promise (the
    // user's responsibility, as with ripgrep's memory maps); `--no-mmap` reads with pread.
    unsafe { MmapChoice::auto() }
}

/// Builds the frame a set of view arguments asks for.
fn frame_request(v: &ViewArgs) -> Result<FrameRequest> {
    let projection = match v.perspective {
        None => Projection::Orthographic,
        Some(f) => Projection::Perspective { fov_degrees: f },
    };
    let mut range = None;
    let transfer = if let Some(tf) = TransferFunction::named(&v.tf) {
        tf
    } else if Path::new(&v.tf).exists() {
        let (tf, r) = TransferFunction::from_file(Path::new(&v.tf))?;
        range = r.map(|[lo, hi]| ValueRange { lo, hi });
        tf
    } else {
        bail!(
            "--tf `{}`: neither a named map ({}) nor an existing file",
            clip(&v.tf),
            NAMED_MAPS.join(", ")
        );
    };
    if let Some(r) = v.tf_range {
        range = Some(r.0);
    }
    if !v.shading && v.shading_params.is_some() {
        bail!("--shading-params applies only with --shading");
    }
    Ok(FrameRequest {
        camera: Camera {
            projection,
            view: v.view.0,
            up: v.up.0,
            width: v.size.width,
            height: v.size.height,
            step: v.step,
            zoom: v.zoom,
            focus: v.focus.map(|f| f.0),
            azimuth: v.azimuth,
            elevation: v.elevation,
            crop: v.crop.map(|c| c.0),
        },
        transfer,
        range,
        compositing: match v.compositing {
            CompositingArg::Ea => Compositing::EmissionAbsorption,
            CompositingArg::Mip => Compositing::Mip,
        },
        simd: v.kernel,
        shading: v
            .shading
            .then(|| v.shading_params.map_or_else(BlinnPhong::default, |p| p.0)),
        background: v.background.map(|b| b.0),
        level: match (v.level, v.lod) {
            (_, Some(l)) => LevelChoice::Auto { bias: l.0 },
            (Some(l), None) => LevelChoice::Fixed(l),
            (None, None) => LevelChoice::Fixed(0),
        },
        ..FrameRequest::default()
    })
}

/// A progress bar on a terminal, nothing when stderr is piped.
fn progress_bar(total: u64, what: &str) -> ProgressBar {
    let pb = ProgressBar::new(total);
    pb.set_style(
        ProgressStyle::with_template("{msg} [{bar:40}] {pos}/{len} slices ({eta} left)")
            .expect("valid template")
            .progress_chars("=> "),
    );
    pb.set_message(what.to_string());
    pb
}

/// What Ctrl-C sets: a flag (for conversions and benchmarks) and a cancel token (for
/// renders), installed once per process; later calls share them.
fn ctrl_c() -> &'static (Arc<AtomicBool>, CancelToken) {
    static ON_CTRL_C: std::sync::OnceLock<(Arc<AtomicBool>, CancelToken)> =
        std::sync::OnceLock::new();
    ON_CTRL_C.get_or_init(|| {
        let flag = Arc::new(AtomicBool::new(false));
        let token = CancelToken::new();
        let (f, t) = (flag.clone(), token.clone());
        let _ = ctrlc::set_handler(move || {
            f.store(true, Ordering::SeqCst);
            t.cancel();
        });
        (flag, token)
    })
}

/// Set on Ctrl-C.
fn cancel_flag() -> Arc<AtomicBool> {
    ctrl_c().0.clone()
}

fn write_with_progress(
    output: &Path,
    source: &mut dyn VolumeSource,
    opts: WriteOptions,
    what: &str,
) -> Result<brickcast_store::WriteSummary> {
    let nz = source.meta().dims[2];
    let pb = progress_bar(nz, what);
    let cancel = cancel_flag();
    let r = write_store_file(
        output,
        source,
        opts,
        &mut |done, _| pb.set_position(done),
        &cancel,
    );
    pb.finish_and_clear();
    match r {
        Err(WriteError::Interrupted) => Err(Interrupted.into()),
        Err(e) => Err(e.into()),
        Ok(s) => Ok(s),
    }
}

/// The line `convert` and `generate` add when they compress: bricks compressed and the ratio.
fn compression_note(opts: &WriteOptions, s: &brickcast_store::WriteSummary) -> Result<()> {
    if opts.compression != brickcast_store::Compression::None {
        outln!(
            "compression {}: {} of {} bricks compressed, brick data {} of {} bytes ({:.2}x)",
            opts.compression,
            s.compressed_bricks,
            s.header.brick_count,
            s.header.data_bytes,
            s.voxel_bytes,
            s.voxel_bytes as f64 / s.header.data_bytes.max(1) as f64
        );
    }
    Ok(())
}

fn convert(a: ConvertArgs) -> Result<()> {
    check_output(&a.output, "store")?;
    let raw = raw_options(&a.raw);
    let (mut src, notes) = brickcast_formats::open_noted(&a.input, &raw)?;
    for n in notes {
        note!("note: {n}");
    }
    let opts = WriteOptions {
        brick: a.brick,
        halo: a.halo,
        levels: a.levels,
        compression: a.compression,
    };
    let m = src.meta().clone();
    let levels = opts
        .levels
        .resolve(m.dims, opts.brick)
        .map_err(|e| anyhow!("{}: {e}", a.input.display()))?
        + 1;
    let bound = memory_bound(m.dims, m.voxel_type.size(), opts);
    note!(
        "converting {} ({}x{}x{} {}, spacing {},{},{}) with {}³ bricks, {levels} level{}; memory \
         bound {:.1} MiB",
        a.input.display(),
        m.dims[0],
        m.dims[1],
        m.dims[2],
        m.voxel_type,
        num(m.spacing[0]),
        num(m.spacing[1]),
        num(m.spacing[2]),
        a.brick,
        if levels == 1 { "" } else { "s" },
        bound as f64 / (1u64 << 20) as f64
    );
    let t = Instant::now();
    let s = write_with_progress(&a.output, &mut src, opts, "converting")?;
    outln!(
        "wrote {} ({} bricks, {} bytes) in {:.2} s",
        a.output.display(),
        s.header.brick_count,
        s.file_bytes,
        t.elapsed().as_secs_f64()
    );
    compression_note(&opts, &s)?;
    Ok(())
}

/// Opens a store file, or a store on an HTTP server (`http://HOST:PORT/path/store.bcs`).
fn open_store(path: &Path) -> Result<Store<Box<dyn brickcast_store::Storage>>> {
    let io = |e| brickcast_store::StoreError::Io {
        path: path.to_path_buf(),
        source: e,
    };
    let storage: Box<dyn brickcast_store::Storage> =
        match path.to_str().filter(|s| brickcast_store::is_url(s)) {
            Some(url) => Box::new(brickcast_store::HttpStorage::open(url).map_err(io)?),
            None => Box::new(brickcast_store::FileStorage::open(path).map_err(io)?),
        };
    Ok(Store::from_storage(storage)?)
}

fn export_cmd(a: ExportArgs) -> Result<()> {
    use brickcast_formats::export::{export_store, ExportError, ExportOptions};
    let store = open_store(&a.store)?;
    let opts = ExportOptions {
        codec: a.compression,
        chunk: a.chunk,
    };
    let pb = ProgressBar::new(0);
    pb.set_style(
        ProgressStyle::with_template("{msg} [{bar:40}] {pos}/{len} chunks ({eta} left)")
            .expect("valid template")
            .progress_chars("=> "),
    );
    pb.set_message("exporting");
    let cancel = cancel_flag();
    let t = Instant::now();
    let r = export_store(
        &store,
        &a.output,
        opts,
        &mut |done, total| {
            pb.set_length(total);
            pb.set_position(done);
        },
        &cancel,
    );
    pb.finish_and_clear();
    let s = match r {
        Err(ExportError::Interrupted) => return Err(Interrupted.into()),
        Err(e) => return Err(e.into()),
        Ok(s) => s,
    };
    outln!(
        "wrote {} (OME-Zarr 0.5, {} level{}, {}³ chunks, {}) in {:.2} s",
        a.output.display(),
        s.levels,
        if s.levels == 1 { "" } else { "s" },
        s.chunk,
        a.compression,
        t.elapsed().as_secs_f64()
    );
    Ok(())
}

fn info(a: InfoArgs) -> Result<()> {
    let store = open_store(&a.store)?;
    let h = store.header();
    let g = store.grid();
    let constant = store.constant_bricks();
    let frac = constant as f64 / g.brick_count() as f64;
    // Codecs over every level: bricks per codec, and decoded bytes over stored bytes.
    let mut codecs = [0u64; 3];
    let mut decoded = 0u64;
    for l in 0..store.level_count() {
        let v = store.level(l)?;
        for (n, c) in codecs.iter_mut().zip(v.codec_counts()) {
            *n += c;
        }
        decoded += v.decoded_sizes().iter().sum::<u64>();
    }
    let stored = store.file_header().data_bytes;
    let ratio = decoded as f64 / stored.max(1) as f64;
    let codec_list: Vec<(&str, u64)> = codecs
        .iter()
        .enumerate()
        .filter(|(_, &n)| n > 0)
        .map(|(c, &n)| (brickcast_store::codec_name(c as u8), n))
        .collect();
    if a.json {
        let v = serde_json::json!({
            "path": a.store,
            "format_version": h.version,
            "dims": h.dims,
            "voxel_type": h.voxel_type.name(),
            "spacing": h.spacing,
            "origin": h.origin,
            "brick_size": h.brick,
            "halo": h.halo,
            "value_min": h.value_min,
            "value_max": h.value_max,
            "brick_grid": g.counts,
            "brick_count": g.brick_count(),
            "data_offset": h.data_offset,
            "data_bytes": h.data_bytes,
            "file_size": store.file_size(),
            "constant_bricks": constant,
            "constant_fraction": frac,
            "codecs": codec_list.iter().map(|(c, n)| (c.to_string(), serde_json::Value::from(*n))).collect::<serde_json::Map<_, _>>(),
            "decoded_bytes": decoded,
            "compression_ratio": ratio,
            "level_count": store.level_count(),
            "total_brick_count": store.file_header().brick_count,
            "levels": store.levels().iter().map(|l| serde_json::json!({
                "level": l.level,
                "dims": l.dims,
                "spacing": l.spacing,
                "bricks": l.brick_count,
                "bytes": l.bytes,
            })).collect::<Vec<_>>(),
        });
        outln!("{}", serde_json::to_string_pretty(&v)?);
        return Ok(());
    }
    let voxel_bytes = g.voxel_count() * h.voxel_type.size() as u64;
    outln!("store          {}", a.store.display());
    outln!("format         brickcast v{}", h.version);
    outln!(
        "dims           {} x {} x {}",
        h.dims[0],
        h.dims[1],
        h.dims[2]
    );
    outln!("voxel type     {}", h.voxel_type);
    let v3 = |v: [f64; 3]| format!("{}, {}, {}", num(v[0]), num(v[1]), num(v[2]));
    outln!("spacing        {}", v3(h.spacing));
    outln!("origin         {}", v3(h.origin));
    outln!(
        "value range    [{}, {}]",
        num(h.value_min),
        num(h.value_max)
    );
    outln!(
        "brick size     {}³ core + halo {} ({}³ stored)",
        h.brick,
        h.halo,
        h.brick + 2 * h.halo
    );
    outln!(
        "brick grid     {} x {} x {}",
        g.counts[0],
        g.counts[1],
        g.counts[2]
    );
    outln!("bricks         {}", g.brick_count());
    outln!("constant       {} ({:.1} %)", constant, 100.0 * frac);
    outln!(
        "codec          {} (brick data {} bytes, {} decoded: {:.2}x)",
        codec_list
            .iter()
            .map(|(c, n)| format!("{c} {n}"))
            .collect::<Vec<_>>()
            .join(", "),
        stored,
        decoded,
        ratio
    );
    outln!(
        "levels         {} ({} bricks in all)",
        store.level_count(),
        store.file_header().brick_count
    );
    for l in store.levels() {
        outln!(
            "  level {:<6} {} x {} x {}, spacing {}: {} brick{}, {} bytes",
            l.level,
            l.dims[0],
            l.dims[1],
            l.dims[2],
            v3(l.spacing),
            l.brick_count,
            if l.brick_count == 1 { "" } else { "s" },
            l.bytes
        );
    }
    outln!(
        "file size      {} bytes ({:.2}x the {} voxel bytes)",
        store.file_size(),
        store.file_size() as f64 / voxel_bytes as f64,
        voxel_bytes
    );
    Ok(())
}

/// Checks, before any work, that the stats can be written to `path`: its directory exists and
/// it is not a directory. Unlike the images (written to a temporary file and renamed), the
/// stats are written straight into `path`, so a special file there is written through, not
/// replaced: `--stats-json /dev/stdout` (or a FIFO) works.
fn check_stats_output(path: &Path) -> Result<()> {
    match std::fs::metadata(path) {
        Ok(m) if m.is_dir() => bail!(
            "{}: cannot write the stats: it is a directory",
            path.display()
        ),
        Ok(_) => Ok(()),
        Err(_) => Ok(check_output(path, "stats")?),
    }
}

/// Writes the optional outputs, then the image; if any fails, removes those already written,
/// so a failed render leaves nothing behind (a stats file that was not a regular file, such
/// as /dev/stdout, is never removed).
fn write_outputs(
    image: &Image,
    png: &Path,
    npy: Option<&PathBuf>,
    stats_json: Option<(&PathBuf, String)>,
) -> Result<()> {
    let mut written: Vec<PathBuf> = Vec::new();
    let result = (|| -> Result<()> {
        if let Some(p) = npy {
            image.write_npy(p)?;
            written.push(p.clone());
        }
        if let Some((p, json)) = &stats_json {
            let regular = std::fs::metadata(p).map_or(true, |m| m.is_file());
            std::fs::write(p, json.as_bytes())
                .map_err(|e| anyhow!("{}: cannot write stats: {e}", p.display()))?;
            if regular {
                written.push(p.to_path_buf());
            }
        }
        image.write_png(png)?;
        Ok(())
    })();
    if result.is_err() {
        for p in written {
            let _ = std::fs::remove_file(p);
        }
    }
    result
}

/// Sets the execution options of `e` on `frame` (mode, prefetch, groups, skipping).
fn apply_exec(frame: &mut FrameRequest, e: &ExecArgs) {
    frame.mode = e.mode;
    frame.prefetch = e.prefetch;
    frame.group = e.group;
    frame.skip_empty = !e.no_skip;
    frame.skip_occluded = !e.no_skip && !e.no_occlusion;
}

/// Opens `input` (a store, or a volume bricked in memory with `e.brick`, and the halo `frame`'s
/// shading needs) and a renderer on it with `e`'s session options.
fn open_renderer(
    input: &Path,
    raw: &RawArgs,
    e: &ExecArgs,
    io: &IoArgs,
    frame: &FrameRequest,
) -> Result<Renderer<Box<dyn brickcast_store::Storage>>> {
    let memory = e.memory.map(|m| m.0);
    let session = SessionOptions {
        memory,
        threads: e.threads,
        readers: e
            .readers
            .unwrap_or_else(|| brickcast_exec::default_readers(input)),
        supersede: false,
    };
    let (store, residency) = open_with(
        input,
        &raw_options(raw),
        WriteOptions {
            brick: e.brick,
            // Shading needs a wider halo; a volume bricked here gets it.
            halo: if frame.shading.is_some() {
                MIN_SHADING_HALO
            } else {
                DEFAULT_HALO
            },
            ..WriteOptions::default()
        },
        &io_options(io, input, memory),
    )?;
    if let Some(r) = residency {
        note!("cold: page cache for {}: {r}", input.display());
    }
    Ok(Renderer::new(store, session)?)
}

fn render_cmd(a: RenderArgs) -> Result<()> {
    check_output(&a.output, "image")?;
    if let Some(p) = &a.out_npy {
        check_output(p, ".npy image")?;
    }
    if let Some(p) = &a.stats_json {
        check_stats_output(p)?;
    }
    let mut frame = frame_request(&a.view)?;
    apply_exec(&mut frame, &a.exec);
    let cancel = &ctrl_c().1;
    let started = Instant::now();
    let renderer = open_renderer(&a.input, &a.raw, &a.exec, &a.io, &frame)?;
    let result = if a.progressive {
        if let Some(d) = &a.passes_dir {
            std::fs::create_dir_all(d)
                .with_context(|| format!("--passes-dir {}: cannot create", d.display()))?;
        }
        let mut failed = None;
        let r = renderer.render_progressive(&frame, cancel, |level, image, _| {
            if let (Some(d), None) = (&a.passes_dir, &failed) {
                if let Err(e) = image.write_png(&d.join(format!("pass-{level}.png"))) {
                    failed = Some(e);
                }
            }
        });
        if let Some(e) = failed {
            return Err(e.into());
        }
        r
    } else {
        renderer.render_from(&frame, cancel, started)
    };
    let (image, mut stats) = match result {
        Err(ExecError::Interrupted) => return Err(Interrupted.into()),
        r => r?,
    };
    if a.physical_bound {
        note!(
            "measuring the physical bound: 3 renders from memory, one sequential read, 3 warm frames"
        );
        stats.physical = match renderer.physical_bound(&frame, stats.bytes_read, cancel) {
            Err(ExecError::Interrupted) => return Err(Interrupted.into()),
            r => Some(r?),
        };
    }
    if cancel.is_cancelled() {
        return Err(Interrupted.into());
    }
    let json = a.stats_json.as_ref().map(|p| (p, stats.to_json() + "\n"));
    write_outputs(&image, &a.output, a.out_npy.as_ref(), json)?;
    if a.stats {
        out!("{}", stats.table());
    }
    Ok(())
}

/// The command-line options that render `camera`'s view alone with `brickcast render`
/// (`{:?}` prints the shortest digits that parse back to the same f64); the angles only
/// when the orbit's request has them.
fn view_options(camera: &Camera, angles: bool) -> String {
    let v = |x: [f64; 3]| format!("{:?},{:?},{:?}", x[0], x[1], x[2]);
    let mut line = format!("--view {} --up {}", v(camera.view), v(camera.up));
    if angles {
        line += &format!(
            " --azimuth {:?} --elevation {:?}",
            camera.azimuth, camera.elevation
        );
    }
    line
}

/// One frame's stats as `render --stats-json` writes them, plus the frame's number, view,
/// up and angles.
fn frame_stats(
    index: u32,
    camera: &Camera,
    stats: &brickcast_exec::RenderStats,
) -> Result<serde_json::Value> {
    let mut v = serde_json::to_value(stats)?;
    let map = v.as_object_mut().expect("stats serialise to an object");
    map.insert("frame".into(), index.into());
    map.insert("view".into(), camera.view.to_vec().into());
    map.insert("up".into(), camera.up.to_vec().into());
    map.insert("azimuth".into(), camera.azimuth.into());
    map.insert("elevation".into(), camera.elevation.into());
    Ok(v)
}

/// `brickcast orbit`: the frames of an [`Orbit`] rendered through one renderer into an
/// animation (docs/rendering.md § Orbits). The animation (and the stats file) appear only
/// when every frame is written; on Ctrl-C nothing is left.
fn orbit_cmd(a: OrbitArgs) -> Result<()> {
    let cancel = &ctrl_c().1;
    let format = AnimationFormat::for_path(&a.output)?;
    if let Some(p) = &a.stats_json {
        check_stats_output(p)?;
    }
    let mut frame = frame_request(&a.view)?;
    apply_exec(&mut frame, &a.exec);
    let axis = match a.axis {
        Axis::Up => OrbitAxis::Up,
        Axis::World(k) => OrbitAxis::World(k),
    };
    let orbit = Orbit::new(&frame, a.frames, axis)?;
    let angles = frame.camera.azimuth != 0.0 || frame.camera.elevation != 0.0;
    let shape = FrameShape {
        width: frame.camera.width,
        height: frame.camera.height,
        channels: frame.channels(),
    };
    // Before the store is opened: a bad output (or a missing ffmpeg) costs nothing.
    let mut writer = AnimationWriter::create(&a.output, format, shape, a.frames, a.fps)?;
    let started = Instant::now();
    let renderer = open_renderer(&a.input, &a.raw, &a.exec, &a.io, &frame)?;
    let pb = ProgressBar::new(a.frames as u64);
    pb.set_style(
        ProgressStyle::with_template("{msg} [{bar:40}] {pos}/{len} frames ({eta} left)")
            .expect("valid template")
            .progress_chars("=> "),
    );
    pb.set_message("rendering");
    let mut lines = Vec::new();
    let mut stats = Vec::new();
    let result = render_orbit(&renderer, &orbit, cancel, |f| -> Result<()> {
        writer.push(&f.image)?;
        let camera = &f.request.camera;
        lines.push(format!(
            "frame {}: {}",
            f.index,
            view_options(camera, angles)
        ));
        if a.stats_json.is_some() {
            stats.push(frame_stats(f.index, camera, &f.stats)?);
        }
        pb.inc(1);
        Ok(())
    });
    pb.finish_and_clear();
    if cancel.is_cancelled() {
        return Err(Interrupted.into());
    }
    if let Err(e) = result {
        if matches!(e.downcast_ref::<ExecError>(), Some(ExecError::Interrupted)) {
            return Err(Interrupted.into());
        }
        return Err(e);
    }
    // The stats first, so that a failure there leaves no animation; a failure of the
    // animation removes a regular stats file written here.
    let mut stats_file = None;
    if let Some(p) = &a.stats_json {
        let regular = std::fs::metadata(p).map_or(true, |m| m.is_file());
        let json = serde_json::to_string_pretty(&stats)? + "\n";
        std::fs::write(p, json.as_bytes())
            .map_err(|e| anyhow!("{}: cannot write stats: {e}", p.display()))?;
        stats_file = regular.then_some(p);
    }
    if let Err(e) = writer.finish() {
        if let Some(p) = stats_file {
            let _ = std::fs::remove_file(p);
        }
        return Err(e.into());
    }
    for line in &lines {
        outln!("{line}");
    }
    outln!(
        "wrote {} ({}, {} frames of {}x{} at {} fps) in {:.2} s",
        a.output.display(),
        format.name(),
        a.frames,
        shape.width,
        shape.height,
        num(a.fps),
        started.elapsed().as_secs_f64()
    );
    Ok(())
}

/// The demo's transfer function (the file format of `--tf FILE`).
const DEMO_TF: &str = "range 0 255
0.00 0.00  0
0.12 0.00  0.2
0.20 0.012 0.45
0.26 0.015 0.5
0.30 0.35  1.0
0.36 0.35  1.0
0.45 0.00  0.8
0.85 0.00  0.8
1.00 0.05  0.9
";

fn demo(a: DemoArgs) -> Result<()> {
    if !(8..=1024).contains(&a.size) {
        bail!(
            "--size {}: the demo phantom must be 8..=1024 voxels per axis",
            a.size
        );
    }
    let dir = a
        .dir
        .unwrap_or_else(|| std::env::temp_dir().join("brickcast-demo"));
    std::fs::create_dir_all(&dir).with_context(|| format!("{}: cannot create", dir.display()))?;
    let store_path = dir.join("phantom.bcs");
    let png = dir.join("phantom.png");
    let n = a.size;
    outln!("generating a {n}³ u8 Shepp–Logan head phantom with noise ...");
    let t = Instant::now();
    let mut src = Phantom::new([n; 3], VoxelType::U8, 1);
    let s = write_with_progress(&store_path, &mut src, WriteOptions::default(), "generating")?;
    outln!(
        "wrote store {} ({} bricks, {:.1} MiB) in {:.2} s",
        store_path.display(),
        s.header.brick_count,
        s.file_bytes as f64 / (1u64 << 20) as f64,
        t.elapsed().as_secs_f64()
    );
    let mut frame = FrameRequest::default();
    frame.camera.view = [1.0, 0.6, 0.8];
    // A faint skull and brain, with the denser internal features opaque.
    let (tf, range) = TransferFunction::parse(DEMO_TF).expect("the demo transfer function parses");
    frame.transfer = tf;
    frame.range = range.map(|[lo, hi]| ValueRange { lo, hi });
    let started = Instant::now();
    let store = Store::open(&store_path)?;
    let session = SessionOptions {
        threads: a.threads,
        ..SessionOptions::default()
    };
    let renderer = Renderer::new(store, session)?;
    let (image, stats) = match renderer.render_from(&frame, &ctrl_c().1, started) {
        Err(ExecError::Interrupted) => return Err(Interrupted.into()),
        r => r?,
    };
    image.write_png(&png)?;
    outln!("rendered from disk (view 1,0.6,0.8, data-driven, grey transfer function):");
    out!("{}", stats.table());
    outln!("image: {}", png.display());
    Ok(())
}

fn generate(a: GenerateArgs) -> Result<()> {
    check_output(&a.output, "store")?;
    let mut src = Phantom::new(a.dims.0, a.dtype, a.seed);
    let opts = WriteOptions {
        brick: a.brick,
        levels: a.levels,
        compression: a.compression,
        ..WriteOptions::default()
    };
    opts.levels
        .resolve(a.dims.0, opts.brick)
        .map_err(|e| anyhow!("{}: {e}", a.output.display()))?;
    let t = Instant::now();
    let s = write_with_progress(&a.output, &mut src, opts, "generating")?;
    outln!(
        "wrote {} ({} bricks, {} bytes) in {:.2} s",
        a.output.display(),
        s.header.brick_count,
        s.file_bytes,
        t.elapsed().as_secs_f64()
    );
    compression_note(&opts, &s)?;
    Ok(())
}

/// A benchmark's result, with Ctrl-C as [`Interrupted`].
fn bench_result<T>(r: Result<T, BenchError>) -> Result<T> {
    match r {
        Err(BenchError::Interrupted) => Err(Interrupted.into()),
        r => Ok(r?),
    }
}

fn bench_kernel_cmd(a: BenchKernelArgs) -> Result<()> {
    let opts = KernelOptions {
        runs: a.runs,
        threads: a.threads,
        size: a.size,
        brick: a.brick,
        phantoms: a.phantoms,
        types: a.types,
        kernels: a.kernels,
        data: a.data,
        shading: a.shading,
        json: a.json,
    };
    bench_result(brickcast_bench::kernel::run(&opts, &mut std::io::stdout()))?;
    Ok(())
}

fn bench_e2e_cmd(a: BenchE2eArgs) -> Result<()> {
    let opts = E2eOptions {
        runs: a.runs,
        dir: a.dir,
        volumes: a.volumes,
        views: a.views.iter().map(|v| v.0).collect(),
        throttle: a.throttle.0,
        size: a.size,
        data: a.data,
        json: a.json,
    };
    let out = &mut std::io::stdout();
    bench_result(brickcast_bench::e2e::run(&opts, out, &cancel_flag()))?;
    Ok(())
}

fn bench_paper_cmd(a: BenchPaperArgs) -> Result<()> {
    let opts = PaperOptions {
        runs: a.runs,
        dir: a.dir,
        out: a.out,
        quick: a.quick,
        data: a.data,
        from_results: a.from_results,
    };
    let out = &mut std::io::stdout();
    bench_result(brickcast_bench::paper::run(&opts, out, &cancel_flag()))?;
    Ok(())
}

fn bench_io_cmd(a: BenchIoArgs) -> Result<()> {
    let opts = brickcast_bench::io_cost::IoCostOptions {
        store: a.store,
        runs: a.runs,
        json: a.json,
        mmap: mmap_auto(),
    };
    let out = &mut std::io::stdout();
    bench_result(brickcast_bench::io_cost::run(&opts, out, &cancel_flag()))?;
    Ok(())
}

fn bench_session_cmd(a: BenchSessionArgs) -> Result<()> {
    let opts = brickcast_bench::session::SessionBenchOptions {
        store: a.store,
        dims: a.dims.0,
        dir: a.dir,
        size: a.size,
        frames: a.frames,
        memory: a.memory.iter().map(|m| m.0).collect(),
        view: a.view.0,
        tf: a.tf,
        tf_range: a.tf_range.map(|r| [r.0.lo, r.0.hi]),
        runs: a.runs,
        cancels: a.cancels,
        json: a.json,
    };
    let out = &mut std::io::stdout();
    bench_result(brickcast_bench::session::run(&opts, out, &cancel_flag()))?;
    Ok(())
}

/// `brickcast serve`: the browser viewer (docs/viewer.md) until Ctrl-C.
fn serve_cmd(a: ServeArgs) -> Result<()> {
    if !a.bind.is_loopback() {
        note!(
            "warning: listening on {}: other machines can reach the viewer (anyone with the \
             token can render the stores served)",
            a.bind
        );
    }
    let opts = brickcast_server::ServeOptions {
        mmap: mmap_choice(a.no_mmap, Some(a.memory.0), &a.stores),
        stores: a.stores,
        transfer_files: a.tf,
        bind: a.bind,
        port: a.port,
        session: SessionOptions {
            memory: Some(a.memory.0),
            threads: a.threads,
            readers: a.readers,
            supersede: false,
        },
        ..brickcast_server::ServeOptions::default()
    };
    let cancel = ctrl_c().1.clone();
    let mut printed = Ok(());
    brickcast_server::run(
        opts,
        |server| {
            printed = (|| -> Result<()> {
                outln!("brickcast viewer: {}", server.url());
                outln!("Ctrl-C stops it.");
                Ok(())
            })();
        },
        || cancel.is_cancelled(),
    )?;
    printed
}
