//! The arguments of `render`, `orbit` and `demo`, with the execution and I/O options of a
//! render.

use std::path::PathBuf;

use brickcast_exec::{Mode, PrefetchOrder};
use clap::Args;

use super::store::RawArgs;
use super::values::*;
use super::view::ViewArgs;

#[derive(Args, Debug)]
pub struct RenderArgs {
    /// A store, or a volume file (bricked in memory first; raw needs --dims and --dtype).
    pub input: PathBuf,
    /// Output PNG.
    #[arg(short, long, required_unless_present = "print_request")]
    pub output: Option<PathBuf>,
    #[command(flatten)]
    pub view: ViewArgs,
    #[command(flatten)]
    pub exec: ExecArgs,
    #[command(flatten)]
    pub io: IoArgs,
    /// Check the frame's options and print them as the request layer's JSON (a FrameSpec:
    /// what Python's `Renderer.render` keywords and the viewer's messages become too), then
    /// exit without opening the input or rendering.
    #[arg(long, conflicts_with_all = ["output", "progressive", "stats", "stats_json", "out_npy", "physical_bound"])]
    pub print_request: bool,
    /// Print a table of timings and counts.
    #[arg(long)]
    pub stats: bool,
    /// Write the stats as one flat JSON object. Written straight into FILE (not replaced), so
    /// it may be /dev/stdout or a FIFO.
    #[arg(long, value_name = "FILE")]
    pub stats_json: Option<PathBuf>,
    /// After the frame, measure its physical bound for the stats: the same frame rendered
    /// from memory (median of 3) and the store read sequentially once; then the frame again
    /// from the renderer's cache (median of 3) (docs/performance.md).
    #[arg(long)]
    pub physical_bound: bool,
    /// Also write the float image as NumPy .npy.
    #[arg(long, value_name = "FILE")]
    pub out_npy: Option<PathBuf>,
    /// Render progressively: a pass at every level from the coarsest down to the one asked
    /// for (--level, --lod); -o gets the last, exact pass.
    #[arg(long)]
    pub progressive: bool,
    /// With --progressive: also write each pass as DIR/pass-LEVEL.png.
    #[arg(long, value_name = "DIR", requires = "progressive")]
    pub passes_dir: Option<PathBuf>,
    #[command(flatten)]
    pub raw: RawArgs,
}

#[derive(Args, Debug)]
pub struct OrbitArgs {
    /// A store, or a volume file (bricked in memory first; raw needs --dims and --dtype).
    pub input: PathBuf,
    /// Output: a directory of PNG frames (created; a path without an extension), or a file
    /// whose extension picks the format: .gif, .apng or .mp4 (needs ffmpeg).
    #[arg(short, long)]
    pub output: PathBuf,
    /// Number of frames N (one full turn).
    #[arg(long, value_name = "N", value_parser = frames, allow_hyphen_values = true)]
    pub frames: u32,
    /// Axis to turn about, through the focus: `up` (the camera's true up vector) or a world
    /// direction X,Y,Z (one along the view direction rolls the camera).
    #[arg(
        long,
        default_value = "up",
        value_name = "up|X,Y,Z",
        allow_hyphen_values = true
    )]
    pub axis: Axis,
    /// Frames per second of a GIF, APNG or MP4 (GIF delays are whole centiseconds).
    #[arg(long, default_value = "24", value_name = "F", value_parser = fps, allow_hyphen_values = true)]
    pub fps: f64,
    #[command(flatten)]
    pub view: ViewArgs,
    #[command(flatten)]
    pub exec: ExecArgs,
    #[command(flatten)]
    pub io: IoArgs,
    /// Write the stats as a JSON list of one flat object per frame (the keys of `render
    /// --stats-json`, plus frame, view, up, azimuth and elevation). Written straight into
    /// FILE (not replaced), so it may be /dev/stdout or a FIFO.
    #[arg(long, value_name = "FILE")]
    pub stats_json: Option<PathBuf>,
    #[command(flatten)]
    pub raw: RawArgs,
}

/// How frames reach the kernel and the renderer's resources: the options of `render` besides
/// the view and the outputs, with the same names, defaults and help (a test checks).
#[derive(Args, Debug, Clone)]
pub struct ExecArgs {
    /// Render threads (default: every core).
    #[arg(long, default_value_t = 0, value_parser = threads, allow_hyphen_values = true)]
    pub threads: usize,
    /// Execution mode: data (data-driven, overlapped I/O), program (program-driven), or
    /// conventional (load everything, then render).
    #[arg(long, default_value = "data")]
    pub mode: Mode,
    /// Prefetch order of the data and program modes: front-to-back or rays.
    #[arg(long, default_value = "front-to-back")]
    pub prefetch: PrefetchOrder,
    /// Split the image into N×N ray groups rendered one after another.
    #[arg(long, default_value_t = 1, value_name = "N", value_parser = groups, allow_hyphen_values = true)]
    pub group: u32,
    /// Memory budget for bricks, e.g. 64MiB or 1GiB (default: unbounded). KiB, MiB, GiB, TiB
    /// are powers of 1024; K/KB, M/MB, G/GB, T/TB powers of 1000 (512M is 512,000,000 bytes).
    #[arg(long, value_name = "SIZE", allow_hyphen_values = true)]
    pub memory: Option<Bytes>,
    /// Prefetcher reader threads (default 4; 32 for a store over HTTP, where each read waits
    /// on the network's latency).
    #[arg(long, value_parser = readers, allow_hyphen_values = true)]
    pub readers: Option<usize>,
    /// No skipping at all: neither fully transparent bricks nor occluded ones (skipping is
    /// exact; this is for comparisons).
    #[arg(long)]
    pub no_skip: bool,
    /// Read bricks behind opaque material too: do not skip bricks that no live ray can reach
    /// any more (occlusion skipping is exact; this is for comparisons).
    #[arg(long)]
    pub no_occlusion: bool,
    /// Brick size when bricking a volume file in memory.
    #[arg(long, default_value_t = brickcast_store::DEFAULT_BRICK, value_parser = whole_u32, allow_hyphen_values = true)]
    pub brick: u32,
}

#[derive(Args, Debug, Clone, Default)]
pub struct IoArgs {
    /// Evict the store from the page cache first (fsync + fadvise DONTNEED, checked with
    /// mincore), so reads reach the device.
    #[arg(long)]
    pub cold: bool,
    /// Read with O_DIRECT.
    #[arg(long)]
    pub direct: bool,
    /// Emulate a slower device: at most this many bytes per second (e.g. 100MB).
    #[arg(long, value_name = "BYTES_PER_SECOND", allow_hyphen_values = true)]
    pub io_throttle: Option<Bytes>,
    /// Emulate network storage: add this latency to every read (e.g. 2ms).
    #[arg(long, value_name = "DURATION", allow_hyphen_values = true)]
    pub io_latency: Option<Latency>,
    /// Read store files with pread instead of memory-mapping them (mapped bricks are read in
    /// place from the page cache; never mapped with --direct, --io-throttle, --io-latency or a
    /// --memory budget smaller than the file).
    #[arg(long)]
    pub no_mmap: bool,
}

#[derive(Args, Debug)]
pub struct DemoArgs {
    /// Phantom size (voxels per axis, 8..=1024).
    #[arg(long, default_value_t = 256, value_parser = whole_u64, allow_hyphen_values = true)]
    pub size: u64,
    /// Directory for the store and image (default: <temp>/brickcast-demo).
    #[arg(long)]
    pub dir: Option<PathBuf>,
    /// Render threads (default: every core).
    #[arg(long, default_value_t = 0, value_parser = threads, allow_hyphen_values = true)]
    pub threads: usize,
}
