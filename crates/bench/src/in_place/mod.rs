//! `brickcast bench in-place`: an OME-Zarr image rendered where it lies
//! ([`brickcast_formats::open_in_place`]) against the store converted from it
//! (`brickcast convert IMAGE -o x.bcs`), page cache warm, in the same run:
//!
//! * **first frame** — open, a fresh renderer and one data-driven frame, in place (index
//!   present) and from the store, interleaved round by round (the order alternating), and the
//!   same for a second image of the same voxels in other chunks (`planes`, e.g. one z-plane
//!   per chunk) when given;
//! * **turntable** — N frames turned about the up axis through one renderer each, in place
//!   and from the store, frame by frame interleaved;
//! * **over HTTP** — the image at a URL (served by `range_server` with added latency): from
//!   opening to the first progressive image, with the bytes fetched;
//! * **index against convert** — `brickcast index` and `brickcast convert` of the image,
//!   interleaved, and the index file's size against the image's.
//!
//! Every in-place image is compared with the store's image of the same frame, bit for bit
//! (`identical` in the results). Stages and counts come from the frames' [`RenderStats`];
//! chunks decoded per frame from the same source and layout [`open_in_place`] builds, opened
//! so that its chunk counter can be read (the turntable runs on it).
//!
//! [`open_in_place`]: brickcast_formats::open_in_place

use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::atomic::AtomicBool;
use std::sync::{Arc, Mutex};
use std::time::Instant;

use brickcast_exec::{
    default_readers, human_bytes, CancelToken, FrameRequest, RenderStats, Renderer, SessionOptions,
    DEFAULT_READERS, MIN_SHADING_HALO,
};
use brickcast_formats::{InPlaceError, InPlaceOptions, OpenOptions, ZarrBricks};
use brickcast_render::{Image, TransferFunction, ValueRange};
use brickcast_store::{
    write_store_file, BrickRange, BrickSource, MmapChoice, Storage, Store, WriteOptions,
    DEFAULT_HALO,
};

use crate::format::bytes_name;
use crate::summary::median;
use crate::{output, BenchError, Summary};

mod print;
use print::*;

/// The targets, as printed against the measurements.
pub const TARGET_FIRST_FRAME: f64 = 1.5;
pub const TARGET_TURNTABLE: f64 = 1.2;
pub const TARGET_PLANES: f64 = 3.0;
pub const TARGET_HTTP_FIRST_S: f64 = 0.5;
pub const TARGET_INDEX_SHARE: f64 = 0.01;

/// What `bench in-place` measures.
#[derive(Clone, Debug)]
pub struct InPlaceBenchOptions {
    /// The OME-Zarr image (local directory).
    pub image: PathBuf,
    /// The store converted from it; made (as `brickcast convert` makes it) when it cannot be
    /// opened. `None`: beside the image, `NAME.bcs` (`.ome.zarr`/`.zarr` left out).
    pub store: Option<PathBuf>,
    /// A second image of the same voxels in other chunks (first frames only).
    pub planes: Option<PathBuf>,
    /// The image over HTTP (e.g. `http://127.0.0.1:8766/blobs.ome.zarr`).
    pub url: Option<String>,
    /// Image size (square).
    pub size: u32,
    /// Frames of the turntable (0: none).
    pub frames: u32,
    /// Rounds of first frames and of the HTTP start.
    pub runs: usize,
    /// Rounds of `index` against `convert` (0: none).
    pub index_runs: usize,
    /// Session budget of every renderer (`None`: unbounded).
    pub memory: Option<u64>,
    /// The first view (the turntable turns it about the up axis).
    pub view: [f64; 3],
    /// Transfer function: a preset name or a file, with an optional range.
    pub tf: String,
    pub tf_range: Option<[f64; 2]>,
    /// How the store file is opened (`render` maps it by default).
    pub mmap: MmapChoice,
    pub json: Option<PathBuf>,
}

/// Medians over runs of a frame's stages and counts (from its [`RenderStats`]).
#[derive(Clone, Debug, Default, serde::Serialize)]
pub struct Stages {
    pub total_s: f64,
    pub render_busy_s: f64,
    pub io_busy_s: f64,
    pub stall_s: f64,
    /// Fetching (chunk files, HTTP bodies; `pread` for a store), summed over the readers.
    pub io_read_s: f64,
    /// Decompressing and assembling bricks (decoding for a store).
    pub io_decode_s: f64,
    pub io_verify_s: f64,
    pub io_cpu_s: f64,
    pub bricks_read: u64,
    pub bricks_skipped: u64,
    pub bytes_read: u64,
    pub bytes_fetched: u64,
}

impl Stages {
    fn of(stats: &[RenderStats]) -> Stages {
        let f = |g: fn(&RenderStats) -> f64| median(&stats.iter().map(g).collect::<Vec<_>>());
        let u = |g: fn(&RenderStats) -> u64| {
            median(&stats.iter().map(|s| g(s) as f64).collect::<Vec<_>>()).round() as u64
        };
        Stages {
            total_s: f(|s| s.total_s),
            render_busy_s: f(|s| s.render_busy_s),
            io_busy_s: f(|s| s.io_busy_s),
            stall_s: f(|s| s.stall_s),
            io_read_s: f(|s| s.io_read_s),
            io_decode_s: f(|s| s.io_decode_s),
            io_verify_s: f(|s| s.io_verify_s),
            io_cpu_s: f(|s| s.io_cpu_s),
            bricks_read: u(|s| s.bricks_read),
            bricks_skipped: u(|s| s.bricks_skipped),
            bytes_read: u(|s| s.bytes_read),
            bytes_fetched: u(|s| s.bytes_fetched),
        }
    }
}

/// First frames of one image against the store's.
#[derive(Clone, Debug, serde::Serialize)]
pub struct FirstFrameRow {
    pub image: String,
    /// Bytes of the image's files (every level).
    pub image_bytes: u64,
    /// Opening in place (metadata, index), seconds.
    pub open_s: Summary,
    /// The frame on a fresh renderer, open excluded, seconds.
    pub frame_s: Summary,
    /// Opening the store.
    pub store_open_s: Summary,
    pub store_frame_s: Summary,
    /// In place / store, per round.
    pub ratio: Summary,
    /// Open included, per round.
    pub ratio_with_open: Summary,
    pub stages: Stages,
    pub store_stages: Stages,
    /// Chunks fetched and decoded by one such frame (a separate, counted run).
    pub chunks_decoded: u64,
    /// Whether the image had an index (known brick ranges) when opened.
    pub indexed: bool,
    /// Every in-place image equal to the store's, bit for bit.
    pub identical: bool,
}

/// The turntable through one renderer each.
#[derive(Clone, Debug, serde::Serialize)]
pub struct TurntableRow {
    pub frames: u32,
    pub first_frame_s: f64,
    pub store_first_frame_s: f64,
    /// Frames 2..N.
    pub frame_s: Summary,
    pub store_frame_s: Summary,
    /// Per frame in place / store, frames 2..N.
    pub ratio: Summary,
    /// Over frames 2..N.
    pub bytes_fetched: u64,
    pub bytes_read: u64,
    pub store_bytes_read: u64,
    pub chunks_decoded: u64,
    /// Frames 2..N, medians.
    pub stages: Stages,
    pub store_stages: Stages,
    /// The source's chunk cache at the end (bytes).
    pub chunk_cache_bytes: u64,
    pub identical: bool,
}

/// Opening the image over HTTP through the first progressive image.
#[derive(Clone, Debug, serde::Serialize)]
pub struct HttpRow {
    pub url: String,
    pub readers: usize,
    /// Open included, seconds.
    pub first_image_s: Summary,
    pub first_level: u32,
    /// Fetched by then (median over runs).
    pub first_bytes_fetched: u64,
    pub open_s: Summary,
    /// The whole progressive render (level 0 last), open included.
    pub total_s: Summary,
    pub total_bytes_fetched: u64,
    pub indexed: bool,
    /// The last pass equal to the store's frame, bit for bit (without an index, only when
    /// the frame's value range is given: the default range is then the coarsest level's).
    pub identical: bool,
}

/// `brickcast index` against `brickcast convert`.
#[derive(Clone, Debug, serde::Serialize)]
pub struct IndexRow {
    pub index_s: Summary,
    pub convert_s: Summary,
    /// Convert / index per round (at least 1: the index is as fast or faster).
    pub speedup: Summary,
    pub index_bytes: u64,
    pub image_bytes: u64,
    pub store_bytes: u64,
    /// Index bytes / image bytes.
    pub share: f64,
    pub index_fetched: u64,
}

/// Everything `bench in-place` measured.
#[derive(Clone, Debug, serde::Serialize)]
pub struct InPlaceBenchResult {
    pub machine: String,
    pub command: String,
    pub store: String,
    pub store_bytes: u64,
    pub dims: [u64; 3],
    pub levels: u32,
    pub image_levels: u32,
    pub first_frames: Vec<FirstFrameRow>,
    pub turntable: Option<TurntableRow>,
    pub http: Option<HttpRow>,
    pub index: Option<IndexRow>,
}

impl InPlaceBenchOptions {
    /// The command line that runs this benchmark.
    pub fn command(&self) -> String {
        let mut c = format!("brickcast bench in-place {}", self.image.display());
        if let Some(s) = &self.store {
            c += &format!(" --store {}", s.display());
        }
        if let Some(p) = &self.planes {
            c += &format!(" --planes {}", p.display());
        }
        if let Some(u) = &self.url {
            c += &format!(" --url {u}");
        }
        c += &format!(
            " --size {} --frames {} --runs {} --index-runs {} --memory {} --view {} --tf {}",
            self.size,
            self.frames,
            self.runs,
            self.index_runs,
            self.memory.map_or("unbounded".into(), bytes_name),
            crate::format::view(self.view),
            self.tf
        );
        if let Some(r) = self.tf_range {
            c += &format!(" --tf-range {},{}", r[0], r[1]);
        }
        if !self.mmap.is_auto() {
            c += " --no-mmap";
        }
        c
    }

    /// The store path: given, or `NAME.bcs` beside the image.
    pub fn store_path(&self) -> PathBuf {
        if let Some(s) = &self.store {
            return s.clone();
        }
        let name = self
            .image
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_else(|| "image".into());
        let lower = name.to_ascii_lowercase();
        let stem = [".ome.zarr", ".zarr"]
            .iter()
            .find(|s| lower.ends_with(*s))
            .map_or(name.as_str(), |s| &name[..name.len() - s.len()]);
        self.image.with_file_name(format!("{stem}.bcs"))
    }
}

/// An image opened in place.
type InPlaceStore = Store<Box<dyn Storage>>;

fn in_place_err(e: InPlaceError) -> BenchError {
    match e {
        InPlaceError::Input(e) => BenchError::Input(e),
        InPlaceError::Store(e) => BenchError::Store(e),
        InPlaceError::Interrupted => BenchError::Interrupted,
    }
}

/// How the CLI opens an image in place: default bricks, the halo shading needs.
fn open_options() -> OpenOptions {
    OpenOptions {
        halo: DEFAULT_HALO.max(MIN_SHADING_HALO),
        ..OpenOptions::default()
    }
}

fn open_image(path: &Path) -> Result<InPlaceStore, BenchError> {
    brickcast_formats::open_in_place(path, &open_options()).map_err(in_place_err)
}

/// Whether every brick of level 0 has a known range right after opening (an index).
fn has_index<S: Storage>(store: &Store<S>) -> bool {
    (0..store.index().len() as u64).all(|b| store.brick_range(b).is_some())
}

/// The store [`open_in_place`](brickcast_formats::open_in_place) builds for `image`, over a
/// source whose chunk counter can be read: the same [`ZarrBricks`], the same layout with the
/// index's ranges and value range (taken from `opened`, the image opened in place).
fn counted(
    image: &Path,
    opened: &InPlaceStore,
) -> Result<(InPlaceStore, Arc<ZarrBricks>), BenchError> {
    let o = open_options();
    let opts = InPlaceOptions {
        brick: o.brick,
        halo: o.halo,
        ..InPlaceOptions::default()
    };
    let bricks = Arc::new(ZarrBricks::open(image, &opts)?);
    let mut layout = bricks.layout();
    let h = opened.header();
    layout.value_range = [h.value_min, h.value_max];
    if has_index(opened) {
        let mut ranges = Vec::new();
        for l in 0..opened.level_count() {
            let lv = opened.level(l)?;
            let r: Vec<BrickRange> = (0..lv.index().len() as u64)
                .map(|b| {
                    lv.brick_range(b)
                        .expect("an indexed level's ranges are known")
                })
                .collect();
            ranges.push(r);
        }
        layout.ranges = Some(ranges);
    }
    let source: Arc<dyn BrickSource> = bricks.clone();
    Ok((Store::from_source(layout, source)?, bricks))
}

fn session(memory: Option<u64>, readers: usize) -> SessionOptions {
    SessionOptions {
        memory,
        readers,
        ..SessionOptions::default()
    }
}

/// The frame every measurement starts from.
fn base_frame(opts: &InPlaceBenchOptions) -> Result<FrameRequest, BenchError> {
    let mut frame = FrameRequest::default();
    frame.camera.width = opts.size;
    frame.camera.height = opts.size;
    frame.camera.view = opts.view;
    let (tf, range) = match TransferFunction::named(&opts.tf) {
        Some(tf) => (tf, None),
        None => TransferFunction::from_file(Path::new(&opts.tf))?,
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
    f.camera.azimuth = 360.0 * i as f64 / n.max(1) as f64;
    f
}

fn same(a: &Image, b: &Image) -> bool {
    a.width == b.width
        && a.height == b.height
        && a.channels == b.channels
        && a.data.len() == b.data.len()
        && a.data
            .iter()
            .zip(&b.data)
            .all(|(x, y)| x.to_bits() == y.to_bits())
}

/// Bytes of the regular files under `path`.
fn dir_bytes(path: &Path) -> Result<u64, BenchError> {
    let meta = std::fs::symlink_metadata(path).map_err(BenchError::io(path))?;
    if !meta.is_dir() {
        return Ok(if meta.is_file() { meta.len() } else { 0 });
    }
    let mut total = 0;
    for e in std::fs::read_dir(path).map_err(BenchError::io(path))? {
        let e = e.map_err(BenchError::io(path))?;
        total += dir_bytes(&e.path())?;
    }
    Ok(total)
}

/// Converts `image` into `out` as `brickcast convert IMAGE -o OUT` does; seconds.
fn convert(image: &Path, out: &Path, cancel: &AtomicBool) -> Result<f64, BenchError> {
    let t = Instant::now();
    let mut src = brickcast_formats::open(image, &brickcast_formats::InputOptions::default())?;
    write_store_file(
        out,
        src.as_mut(),
        WriteOptions::default(),
        &mut |_, _| {},
        cancel,
    )?;
    Ok(t.elapsed().as_secs_f64())
}

/// Writes `image`'s index beside it as `brickcast index IMAGE` does.
fn index(image: &Path, cancel: &AtomicBool) -> Result<brickcast_formats::IndexReport, BenchError> {
    let opts = OpenOptions {
        no_index: true,
        ..open_options()
    };
    brickcast_formats::build_index(
        image,
        &opts,
        None,
        brickcast_formats::INDEX_CHUNK_CACHE,
        cancel,
        &mut |_| {},
    )
    .map_err(in_place_err)
}

/// Opens, makes a renderer and renders `frame` once: (open s, frame s, image, stats).
fn first_frame<S: Storage>(
    open: impl FnOnce() -> Result<Store<S>, BenchError>,
    frame: &FrameRequest,
    session: SessionOptions,
) -> Result<(f64, f64, Image, RenderStats), BenchError> {
    let t = Instant::now();
    let store = open()?;
    let open_s = t.elapsed().as_secs_f64();
    let r = Renderer::new(store, session)?;
    let t = Instant::now();
    let (image, stats) = r.render(frame, &CancelToken::new())?;
    Ok((open_s, t.elapsed().as_secs_f64(), image, stats))
}

/// Runs `bench in-place`, printing a report to `out`.
pub fn run(
    opts: &InPlaceBenchOptions,
    out: &mut dyn Write,
    cancel: &AtomicBool,
) -> Result<InPlaceBenchResult, BenchError> {
    if let Some(p) = &opts.json {
        output::check_output(p, "results")?;
    }
    let p = |out: &mut dyn Write, line: String| writeln!(out, "{line}").map_err(BenchError::Print);
    let stopped = || {
        if cancel.load(std::sync::atomic::Ordering::Relaxed) {
            Err(BenchError::Interrupted)
        } else {
            Ok(())
        }
    };
    let store_path = opts.store_path();
    if Store::open(&store_path).is_err() {
        eprintln!(
            "converting {} to {} ...",
            opts.image.display(),
            store_path.display()
        );
        let s = convert(&opts.image, &store_path, cancel)?;
        eprintln!("converted in {s:.1} s");
    }
    let store = Store::open(&store_path)?;
    let frame = base_frame(opts)?;
    p(
        out,
        format!("machine: {}", crate::machine::machine_description()),
    )?;
    p(out, format!("command: {}", opts.command()))?;
    let image_bytes = dir_bytes(&opts.image)?;
    let h = store.header();
    p(
        out,
        format!(
            "image: {} ({}, {}×{}×{} {}); store: {} ({}, {} levels); page cache warm; {}×{}, budget {}",
            opts.image.display(),
            human_bytes(image_bytes),
            h.dims[0],
            h.dims[1],
            h.dims[2],
            h.voxel_type,
            store_path.display(),
            human_bytes(store.file_size()),
            store.level_count(),
            opts.size,
            opts.size,
            opts.memory.map_or("unbounded".into(), bytes_name),
        ),
    )?;

    // T5: index against convert, interleaved (this also leaves the index in place).
    let index_row = if opts.index_runs > 0 {
        let tmp = store_path.with_file_name(format!(
            ".{}.convert-bench.bcs",
            store_path
                .file_name()
                .map_or("store".into(), |n| n.to_string_lossy())
        ));
        let (mut idx, mut conv, mut speed) = (Vec::new(), Vec::new(), Vec::new());
        let mut report = None;
        for r in 0..opts.index_runs {
            stopped()?;
            let run_convert = || -> Result<f64, BenchError> {
                let s = convert(&opts.image, &tmp, cancel);
                let _ = std::fs::remove_file(&tmp);
                s
            };
            let (c, i) = if r % 2 == 0 {
                let c = run_convert()?;
                let t = Instant::now();
                report = Some(index(&opts.image, cancel)?);
                (c, t.elapsed().as_secs_f64())
            } else {
                let t = Instant::now();
                report = Some(index(&opts.image, cancel)?);
                let i = t.elapsed().as_secs_f64();
                (run_convert()?, i)
            };
            conv.push(c);
            idx.push(i);
            speed.push(c / i);
        }
        let rep = report.expect("at least one index run");
        let row = IndexRow {
            index_s: Summary::of(&idx),
            convert_s: Summary::of(&conv),
            speedup: Summary::of(&speed),
            index_bytes: rep.bytes,
            image_bytes,
            store_bytes: store.file_size(),
            share: rep.bytes as f64 / image_bytes as f64,
            index_fetched: rep.fetched,
        };
        p(
            out,
            format!(
                "index: {:.2} s ({:.2}–{:.2}), {} fetched; convert: {:.2} s ({:.2}–{:.2}); convert/index {:.2} ({:.2}–{:.2}); index file {} = {:.4} % of the image ({})",
                row.index_s.median,
                row.index_s.min,
                row.index_s.max,
                human_bytes(row.index_fetched),
                row.convert_s.median,
                row.convert_s.min,
                row.convert_s.max,
                row.speedup.median,
                row.speedup.min,
                row.speedup.max,
                human_bytes(row.index_bytes),
                100.0 * row.share,
                rep.path.display()
            ),
        )?;
        Some(row)
    } else {
        None
    };

    // Every image indexed before it is measured.
    let mut images = vec![opts.image.clone()];
    images.extend(opts.planes.iter().cloned());
    for img in &images {
        if !has_index(&open_image(img)?) {
            eprintln!("indexing {} ...", img.display());
            index(img, cancel)?;
        }
    }

    // T1 and T3: first frames, rounds interleaved; a warm-up round first (page cache).
    let readers = DEFAULT_READERS;
    let sess = || session(opts.memory, readers);
    let open_store = || Store::open_with(&store_path, opts.mmap).map_err(BenchError::from);
    let (_, _, reference, _) = first_frame(open_store, &frame, sess())?;
    for img in &images {
        first_frame(|| open_image(img), &frame, sess())?;
    }
    struct Runs {
        open: Vec<f64>,
        frame: Vec<f64>,
        stats: Vec<RenderStats>,
        identical: bool,
        indexed: bool,
    }
    let fresh = || Runs {
        open: Vec::new(),
        frame: Vec::new(),
        stats: Vec::new(),
        identical: true,
        indexed: true,
    };
    let mut store_runs = fresh();
    let mut image_runs: Vec<Runs> = images.iter().map(|_| fresh()).collect();
    for r in 0..opts.runs.max(1) {
        stopped()?;
        let store_first = r % 2 == 0;
        let measure_store = |runs: &mut Runs| -> Result<(), BenchError> {
            let (o, f, _, s) = first_frame(open_store, &frame, sess())?;
            runs.open.push(o);
            runs.frame.push(f);
            runs.stats.push(s);
            Ok(())
        };
        if store_first {
            measure_store(&mut store_runs)?;
        }
        for (img, runs) in images.iter().zip(&mut image_runs) {
            let indexed = std::cell::Cell::new(true);
            let (o, f, image, s) = first_frame(
                || {
                    let s = open_image(img)?;
                    indexed.set(has_index(&s));
                    Ok(s)
                },
                &frame,
                sess(),
            )?;
            runs.open.push(o);
            runs.frame.push(f);
            runs.stats.push(s);
            runs.identical &= same(&image, &reference);
            runs.indexed &= indexed.get();
        }
        if !store_first {
            measure_store(&mut store_runs)?;
        }
    }
    let mut first_frames = Vec::new();
    for (img, runs) in images.iter().zip(&image_runs) {
        // Chunks one such frame decodes, counted on a separate run.
        let opened = open_image(img)?;
        let (counted_store, bricks) = counted(img, &opened)?;
        drop(opened);
        let before = bricks.chunks_decoded();
        Renderer::new(counted_store, sess())?.render(&frame, &CancelToken::new())?;
        let chunks_decoded = bricks.chunks_decoded() - before;
        let per_round =
            |a: &[f64], b: &[f64]| -> Vec<f64> { a.iter().zip(b).map(|(x, y)| x / y).collect() };
        let with_open = |runs: &Runs| -> Vec<f64> {
            runs.open
                .iter()
                .zip(&runs.frame)
                .map(|(o, f)| o + f)
                .collect()
        };
        let row = FirstFrameRow {
            image: img.display().to_string(),
            image_bytes: dir_bytes(img)?,
            open_s: Summary::of(&runs.open),
            frame_s: Summary::of(&runs.frame),
            store_open_s: Summary::of(&store_runs.open),
            store_frame_s: Summary::of(&store_runs.frame),
            ratio: Summary::of(&per_round(&runs.frame, &store_runs.frame)),
            ratio_with_open: Summary::of(&per_round(&with_open(runs), &with_open(&store_runs))),
            stages: Stages::of(&runs.stats),
            store_stages: Stages::of(&store_runs.stats),
            chunks_decoded,
            indexed: runs.indexed,
            identical: runs.identical,
        };
        print_first(out, &row)?;
        first_frames.push(row);
    }

    // T2: the turntable, through one renderer each, frame by frame interleaved.
    let turntable = if opts.frames > 0 {
        stopped()?;
        let opened = open_image(&opts.image)?;
        let (counted_store, bricks) = counted(&opts.image, &opened)?;
        drop(opened);
        let rin = Renderer::new(counted_store, sess())?;
        let rst = Renderer::new(Store::open_with(&store_path, opts.mmap)?, sess())?;
        let (mut tin, mut tst, mut ratios) = (Vec::new(), Vec::new(), Vec::new());
        let (mut sin, mut sst) = (Vec::new(), Vec::new());
        let (mut first_in, mut first_st) = (0.0, 0.0);
        let mut identical = true;
        let mut chunks = 0;
        for i in 0..opts.frames {
            stopped()?;
            let f = turn(&frame, i, opts.frames);
            let timed = |r: &dyn Fn() -> Result<(Image, RenderStats), BenchError>| {
                let t = Instant::now();
                let (img, s) = r()?;
                Ok::<_, BenchError>((t.elapsed().as_secs_f64(), img, s))
            };
            let before = bricks.chunks_decoded();
            let in_place = || -> Result<(Image, RenderStats), BenchError> {
                Ok(rin.render(&f, &CancelToken::new())?)
            };
            let from_store = || -> Result<(Image, RenderStats), BenchError> {
                Ok(rst.render(&f, &CancelToken::new())?)
            };
            let ((a, ia, sa), (b, ib, sb)) = if i % 2 == 0 {
                let x = timed(&in_place)?;
                (x, timed(&from_store)?)
            } else {
                let y = timed(&from_store)?;
                (timed(&in_place)?, y)
            };
            identical &= same(&ia, &ib);
            if i == 0 {
                first_in = a;
                first_st = b;
            } else {
                chunks += bricks.chunks_decoded() - before;
                tin.push(a);
                tst.push(b);
                ratios.push(a / b);
                sin.push(sa);
                sst.push(sb);
            }
        }
        let row = TurntableRow {
            frames: opts.frames,
            first_frame_s: first_in,
            store_first_frame_s: first_st,
            frame_s: Summary::of(&tin),
            store_frame_s: Summary::of(&tst),
            ratio: Summary::of(&ratios),
            bytes_fetched: sin.iter().map(|s| s.bytes_fetched).sum(),
            bytes_read: sin.iter().map(|s| s.bytes_read).sum(),
            store_bytes_read: sst.iter().map(|s| s.bytes_read).sum(),
            chunks_decoded: chunks,
            stages: Stages::of(&sin),
            store_stages: Stages::of(&sst),
            chunk_cache_bytes: bricks.cached_bytes(),
            identical,
        };
        print_turntable(out, &row)?;
        Some(row)
    } else {
        None
    };

    // T4: over HTTP, from opening to the first progressive image.
    let http = match &opts.url {
        Some(url) => {
            let row = http_start(url, &frame, opts, &reference, cancel)?;
            print_http(out, &row)?;
            Some(row)
        }
        None => None,
    };

    print_targets(
        out,
        &first_frames,
        turntable.as_ref(),
        http.as_ref(),
        index_row.as_ref(),
    )?;
    let image_levels = open_image(&opts.image)?.level_count();
    let result = InPlaceBenchResult {
        machine: crate::machine::machine_description(),
        command: opts.command(),
        store: store_path.display().to_string(),
        store_bytes: store.file_size(),
        dims: store.header().dims,
        levels: store.level_count(),
        image_levels,
        first_frames,
        turntable,
        http,
        index: index_row,
    };
    if let Some(p) = &opts.json {
        output::write_json(p, &result)?;
    }
    Ok(result)
}

/// Opening the image at `url` and rendering progressively: time to the first pass.
fn http_start(
    url: &str,
    frame: &FrameRequest,
    opts: &InPlaceBenchOptions,
    reference: &Image,
    cancel: &AtomicBool,
) -> Result<HttpRow, BenchError> {
    let path = Path::new(url);
    let readers = default_readers(path);
    let (mut first, mut open, mut total) = (Vec::new(), Vec::new(), Vec::new());
    let (mut first_fetched, mut total_fetched) = (Vec::new(), Vec::new());
    let (mut level, mut identical, mut indexed) = (0, true, true);
    for _ in 0..opts.runs.max(1) {
        if cancel.load(std::sync::atomic::Ordering::Relaxed) {
            return Err(BenchError::Interrupted);
        }
        let t = Instant::now();
        let store = open_image(path)?;
        open.push(t.elapsed().as_secs_f64());
        indexed &= has_index(&store);
        let source = store.source().cloned();
        let fetched = || source.as_ref().map_or(0, |s| s.bytes_fetched());
        let r = Renderer::new(store, session(opts.memory, readers))?;
        let seen = Mutex::new(None);
        let (image, _) = r.render_progressive(frame, &CancelToken::new(), |l, _, _| {
            let mut s = seen.lock().unwrap_or_else(|p| p.into_inner());
            if s.is_none() {
                *s = Some((t.elapsed().as_secs_f64(), l, fetched()));
            }
        })?;
        total.push(t.elapsed().as_secs_f64());
        total_fetched.push(fetched() as f64);
        let (s, l, b) = seen
            .into_inner()
            .unwrap_or_else(|p| p.into_inner())
            .expect("a progressive render has a pass");
        first.push(s);
        first_fetched.push(b as f64);
        level = l;
        identical &= same(&image, reference);
    }
    Ok(HttpRow {
        url: url.to_string(),
        readers,
        first_image_s: Summary::of(&first),
        first_level: level,
        first_bytes_fetched: median(&first_fetched).round() as u64,
        open_s: Summary::of(&open),
        total_s: Summary::of(&total),
        total_bytes_fetched: median(&total_fetched).round() as u64,
        indexed,
        identical,
    })
}

#[cfg(test)]
mod tests;
