//! Command-line syntax: the options, and the typed values clap parses them into. Every value
//! parser's error says what is wrong in brickcast's own words, without the option or the value
//! (`main` prefixes both, so that a bad option is one line: `--size `0x9`: `0` is not a
//! positive integer`).

use std::num::IntErrorKind;
use std::path::PathBuf;
use std::str::FromStr;
use std::time::Duration;

use brickcast_exec::{Mode, PrefetchOrder};
use brickcast_render::{BlinnPhong, Simd, ValueRange};
use brickcast_store::input::ByteOrder;
use brickcast_store::{Levels, VoxelType};
use clap::{Args, Parser, Subcommand, ValueEnum};

#[derive(Parser, Debug)]
#[command(
    name = "brickcast",
    version,
    about = "Render volumes that live on disk: bricked stores, overlapped I/O, exact images",
    propagate_version = true
)]
pub struct Cli {
    #[command(subcommand)]
    pub command: Command,
}

#[derive(Subcommand, Debug)]
pub enum Command {
    /// Generate a head phantom, store it in a temporary directory, render it from disk.
    Demo(DemoArgs),
    /// Convert a raw, NRRD, NIfTI-1 or MetaImage volume into a brick store.
    ///
    /// Streams slab by slab, building the coarser levels as it goes: memory stays below
    /// (K + 2·halo) z-slices of every level plus one brick, about 4/3 of level 0's slices, e.g.
    /// 4/3 × 66 × 2048 × 2048 × 2 B ≈ 700 MiB for a 2048² u16 volume with K = 64 (printed
    /// before converting). The output appears only when complete.
    Convert(ConvertArgs),
    /// Print a store's header, brick count, levels, file size and constant-brick fraction.
    Info(InfoArgs),
    /// Render a store (or a volume file, bricked in memory first) to PNG.
    Render(Box<RenderArgs>),
    /// Render N views around the focus (a turntable) through one renderer: a directory of
    /// PNG frames, an animated GIF, an APNG or an MP4 (with ffmpeg).
    ///
    /// Frame i is the render options' view turned by 360°·i/N about the axis through the
    /// focus (docs/rendering.md § Orbits); frame 0 is exactly `brickcast render` of the same
    /// options, and each frame's line `frame I: --view … --up …` gives the options that
    /// render it alone.
    Orbit(Box<OrbitArgs>),
    /// Write a procedural head-phantom volume straight into a store, slab by slab.
    Generate(GenerateArgs),
    /// Export a store as an OME-Zarr 0.5 image (Zarr v3, one array per store level), for
    /// napari, Neuroglancer or any NGFF reader.
    ///
    /// Written chunk row by chunk row into a hidden directory beside the output, renamed into
    /// place when complete; an existing output is refused.
    Export(ExportArgs),
    /// Benchmarks.
    #[command(subcommand)]
    Bench(BenchCommand),
    /// Serve a browser viewer of one or more stores: drag to turn, wheel to zoom, window the
    /// transfer function; frames stream from one long-lived renderer per store.
    ///
    /// Prints the URL to open, which carries a random token that every request must present
    /// (docs/viewer.md: protocol and security). Listens on 127.0.0.1 unless --bind names
    /// another address. Ctrl-C stops it cleanly.
    Serve(ServeArgs),
}

#[derive(Args, Debug, Clone)]
pub struct RawArgs {
    /// Dimensions of a headerless raw input.
    #[arg(long, value_name = "X,Y,Z", allow_hyphen_values = true)]
    pub dims: Option<Dims>,
    /// Voxel type of a headerless raw input.
    #[arg(long, value_name = "u8|u16|i16|f32")]
    pub dtype: Option<VoxelType>,
    /// Voxel spacing of a headerless raw input, a plain Zarr array or a TIFF without spacing
    /// metadata (default 1,1,1); overrides an OME-Zarr image's scale.
    #[arg(long, value_name = "SX,SY,SZ", allow_hyphen_values = true)]
    pub spacing: Option<Spacing>,
    /// Byte order of a headerless raw input.
    #[arg(long, value_name = "little|big", default_value = "little")]
    pub byte_order: ByteOrder,
    /// Multiscale level of an OME-Zarr input (0, the finest, by default).
    #[arg(long, value_name = "N", default_value_t = 0, value_parser = whole_u32)]
    pub zarr_level: u32,
    /// Channel of an input with a channel axis (OME-Zarr, OME-TIFF, ImageJ TIFF; default 0).
    #[arg(long, value_name = "C")]
    pub channel: Option<u64>,
    /// Time point of an input with a time axis (OME-Zarr, OME-TIFF, ImageJ TIFF; default 0).
    #[arg(long, value_name = "T")]
    pub time: Option<u64>,
    /// DICOM series to read when the directory holds several (its SeriesInstanceUID).
    #[arg(long, value_name = "UID")]
    pub series: Option<String>,
}

#[derive(Args, Debug)]
pub struct ConvertArgs {
    /// Input volume: .raw (with --dims and --dtype), .nrrd/.nhdr, .nii/.nii.gz, .mhd/.mha,
    /// .tif/.tiff (multi-page, BigTIFF, OME-TIFF), a directory or glob of TIFF slices, an
    /// OME-Zarr or Zarr directory, or a directory holding a DICOM series.
    pub input: PathBuf,
    /// Output store file.
    #[arg(short, long)]
    pub output: PathBuf,
    /// Brick size K (core voxels per axis, 4..=256).
    #[arg(long, default_value_t = brickcast_store::DEFAULT_BRICK, value_parser = whole_u32, allow_hyphen_values = true)]
    pub brick: u32,
    /// Halo width in voxels (1..=4).
    #[arg(long, default_value_t = brickcast_store::DEFAULT_HALO, value_parser = whole_u32, allow_hyphen_values = true)]
    pub halo: u32,
    /// Coarser levels to add (each halves the resolution): a number (0: none) or `auto`
    /// (until a level fits in one brick).
    #[arg(long, default_value = "auto", value_name = "N|auto", value_parser = levels, allow_hyphen_values = true)]
    pub levels: Levels,
    /// How to store the bricks: `none` (as is), `lz4`, `zstd` or `zstd:LEVEL` (1..=22,
    /// default 3). Bricks a codec does not shrink are stored as is.
    #[arg(long, default_value = "none", value_name = "none|lz4|zstd[:LEVEL]", value_parser = compression)]
    pub compression: brickcast_store::Compression,
    #[command(flatten)]
    pub raw: RawArgs,
}

#[derive(Args, Debug)]
pub struct ExportArgs {
    /// The store to export.
    pub store: PathBuf,
    /// Output directory (`out.zarr`); must not exist.
    #[arg(short, long)]
    pub output: PathBuf,
    /// Chunk compression: `zstd` (level 3), `zstd:LEVEL` (1..=22) or `none`.
    #[arg(long, default_value = "zstd", value_name = "none|zstd[:LEVEL]")]
    pub compression: brickcast_formats::export::ExportCodec,
    /// Chunk edge in voxels (default: the smallest multiple of the brick size that is at
    /// least 64).
    #[arg(long, value_name = "N", value_parser = whole_u32)]
    pub chunk: Option<u32>,
}

#[derive(Args, Debug)]
pub struct InfoArgs {
    pub store: PathBuf,
    /// Print one JSON object instead of text.
    #[arg(long)]
    pub json: bool,
}

#[derive(Copy, Clone, Debug, ValueEnum, PartialEq, Eq)]
pub enum CompositingArg {
    /// Front-to-back emission–absorption.
    Ea,
    /// Maximum intensity projection.
    Mip,
}

#[derive(Args, Debug, Clone)]
pub struct ViewArgs {
    /// View direction, from the camera into the volume.
    #[arg(
        long,
        default_value = "0,0,1",
        allow_hyphen_values = true,
        value_name = "X,Y,Z"
    )]
    pub view: Vector,
    /// Up hint.
    #[arg(
        long,
        default_value = "0,1,0",
        allow_hyphen_values = true,
        value_name = "X,Y,Z"
    )]
    pub up: Vector,
    /// Image size.
    #[arg(
        long,
        default_value = "512x512",
        allow_hyphen_values = true,
        value_name = "WxH"
    )]
    pub size: Size,
    /// Sample distance as a multiple of the smallest voxel spacing.
    #[arg(long, default_value = "1", allow_hyphen_values = true, value_parser = step)]
    pub step: f64,
    /// Perspective camera with this field of view in degrees (default: orthographic).
    #[arg(
        long,
        value_name = "FOV_DEGREES",
        allow_hyphen_values = true,
        value_parser = field_of_view
    )]
    pub perspective: Option<f64>,
    /// Transfer function: linear, grey, hot, bone, viridis, coolwarm, or a file.
    #[arg(long, default_value = "linear", value_name = "NAME|FILE")]
    pub tf: String,
    /// Value range mapped to [0,1] (default: [min(0, vmin), vmax]).
    #[arg(long, allow_hyphen_values = true, value_name = "LO,HI")]
    pub tf_range: Option<TfRange>,
    /// Compositing.
    #[arg(long, value_enum, default_value_t = CompositingArg::Ea)]
    pub compositing: CompositingArg,
    /// Ray-marching kernel: auto (the widest SIMD this CPU has), scalar, avx2 (8 rays per
    /// packet) or avx512 (16). Images are bit-identical whichever runs.
    #[arg(
        long,
        default_value = "auto",
        value_name = "auto|scalar|avx2|avx512",
        value_parser = kernel
    )]
    pub kernel: Simd,
    /// Gradient shading: Blinn–Phong with a headlight (emission–absorption only; a store
    /// needs a halo of at least 2: `brickcast convert --halo 2`).
    #[arg(long)]
    pub shading: bool,
    /// Shading coefficients with --shading: ambient, diffuse, specular, shininess [default:
    /// 0.3,0.7,0.3,32].
    #[arg(long, value_name = "KA,KD,KS,SHININESS", allow_hyphen_values = true)]
    pub shading_params: Option<ShadingParams>,
    /// Magnification: 1 fits the whole volume to the image, 2 shows half as much.
    #[arg(long, default_value = "1", value_parser = zoom, allow_hyphen_values = true)]
    pub zoom: f64,
    /// The point the camera looks at, zooms into and turns about, in world units (default:
    /// the volume centre).
    #[arg(long, value_name = "X,Y,Z", allow_hyphen_values = true)]
    pub focus: Option<Vector>,
    /// Turn the view about the camera's up vector by this many degrees (after --view/--up).
    #[arg(long, default_value = "0", value_name = "DEG", value_parser = angle, allow_hyphen_values = true)]
    pub azimuth: f64,
    /// Then tilt it about the camera's right vector by this many degrees.
    #[arg(long, default_value = "0", value_name = "DEG", value_parser = angle, allow_hyphen_values = true)]
    pub elevation: f64,
    /// Composite the image over this background colour, each component in [0,1] (emission–
    /// absorption only; the PNG is then opaque). Default: none (transparent black).
    #[arg(long, value_name = "R,G,B", allow_hyphen_values = true)]
    pub background: Option<Rgb>,
    /// Take samples only inside this box of voxel coordinates (closed); bricks entirely
    /// outside it are never read.
    #[arg(long, value_name = "X0,X1,Y0,Y1,Z0,Z1", allow_hyphen_values = true)]
    pub crop: Option<Crop>,
    /// Render this level of a multiresolution store (0: full resolution; `brickcast info`
    /// lists them).
    #[arg(long, value_name = "L", value_parser = whole_u32, allow_hyphen_values = true, conflicts_with = "lod")]
    pub level: Option<u32>,
    /// Pick the level per frame: `auto` takes the finest level whose voxels are not smaller
    /// on screen than a pixel, `auto:BIAS` than BIAS pixels (2 is coarser, 0.5 finer).
    #[arg(long, value_name = "auto[:BIAS]")]
    pub lod: Option<Lod>,
}

#[derive(Args, Debug)]
pub struct RenderArgs {
    /// A store, or a volume file (bricked in memory first; raw needs --dims and --dtype).
    pub input: PathBuf,
    /// Output PNG.
    #[arg(short, long)]
    pub output: PathBuf,
    #[command(flatten)]
    pub view: ViewArgs,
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
    /// Memory budget for bricks, e.g. 64MiB or 1GiB (default: unbounded).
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
    #[command(flatten)]
    pub io: IoArgs,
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
    /// Brick size when bricking a volume file in memory.
    #[arg(long, default_value_t = brickcast_store::DEFAULT_BRICK, value_parser = whole_u32, allow_hyphen_values = true)]
    pub brick: u32,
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
    /// Memory budget for bricks, e.g. 64MiB or 1GiB (default: unbounded).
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

#[derive(Args, Debug)]
pub struct GenerateArgs {
    /// Output store file.
    #[arg(short, long)]
    pub output: PathBuf,
    /// Volume size.
    #[arg(
        long,
        default_value = "256,256,256",
        value_name = "X,Y,Z",
        allow_hyphen_values = true
    )]
    pub dims: Dims,
    /// Voxel type.
    #[arg(long, default_value = "u8", value_name = "u8|u16|i16|f32")]
    pub dtype: VoxelType,
    /// Brick size K.
    #[arg(long, default_value_t = brickcast_store::DEFAULT_BRICK, value_parser = whole_u32, allow_hyphen_values = true)]
    pub brick: u32,
    /// Noise seed.
    #[arg(long, default_value_t = 1, value_parser = whole_u64, allow_hyphen_values = true)]
    pub seed: u64,
    /// Coarser levels to add (each halves the resolution): a number (0: none) or `auto`
    /// (until a level fits in one brick).
    #[arg(long, default_value = "auto", value_name = "N|auto", value_parser = levels, allow_hyphen_values = true)]
    pub levels: Levels,
    /// How to store the bricks (as `convert --compression`).
    #[arg(long, default_value = "none", value_name = "none|lz4|zstd[:LEVEL]", value_parser = compression)]
    pub compression: brickcast_store::Compression,
}

#[derive(Args, Debug)]
pub struct ServeArgs {
    /// Stores to serve (the page picks among them by their order here).
    #[arg(required = true, value_name = "STORE")]
    pub stores: Vec<PathBuf>,
    /// Address to listen on. Anything but a loopback address lets other machines reach the
    /// viewer (with the token): a warning is printed.
    #[arg(long, default_value = "127.0.0.1", value_name = "ADDR")]
    pub bind: std::net::IpAddr,
    /// Port to listen on (0: any free port; the URL printed names it).
    #[arg(long, default_value_t = 0, value_name = "P")]
    pub port: u16,
    /// Memory budget for the bricks of each store's renderer, e.g. 512MiB or 2GiB.
    #[arg(
        long,
        default_value = "1GiB",
        value_name = "SIZE",
        allow_hyphen_values = true
    )]
    pub memory: Bytes,
    /// Render threads of each renderer (default: every core).
    #[arg(long, default_value_t = 0, value_parser = threads, allow_hyphen_values = true)]
    pub threads: usize,
    /// Prefetcher reader threads of each renderer.
    #[arg(long, default_value_t = brickcast_exec::DEFAULT_READERS, value_parser = readers, allow_hyphen_values = true)]
    pub readers: usize,
    /// A transfer-function file to offer besides the named maps (repeatable; the first is the
    /// page's initial choice).
    #[arg(long, value_name = "FILE")]
    pub tf: Vec<PathBuf>,
    /// Read the stores with pread instead of memory-mapping them (never mapped when a store
    /// file is larger than --memory).
    #[arg(long)]
    pub no_mmap: bool,
}

#[derive(Subcommand, Debug)]
pub enum BenchCommand {
    /// Memory-resident kernel speed (samples per second per thread).
    Kernel(BenchKernelArgs),
    /// End-to-end time from a cold store: conventional vs program vs data vs the bound.
    E2e(BenchE2eArgs),
    /// Regenerate the paper's Tables 1–6 on this machine and write docs/reproduction.md.
    Paper(BenchPaperArgs),
    /// The long-lived renderer on a large store: a turntable against the memory-resident
    /// render, memory under a budget, the first progressive image cold, cancel latency.
    Session(BenchSessionArgs),
    /// What getting a brick from the page cache costs the CPU: read, CRC and decode, in
    /// core-seconds per GB.
    Io(BenchIoArgs),
}

/// A memory budget or `unbounded`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Budget(pub Option<u64>);

impl FromStr for Budget {
    type Err = String;
    fn from_str(s: &str) -> Result<Budget, String> {
        if s.trim() == "unbounded" {
            return Ok(Budget(None));
        }
        s.parse::<Bytes>().map(|b| Budget(Some(b.0)))
    }
}

#[derive(Args, Debug)]
pub struct BenchSessionArgs {
    /// The store (default: a generated u16 phantom of --dims in --dir, made once).
    #[arg(long)]
    pub store: Option<PathBuf>,
    /// Size of the generated phantom.
    #[arg(long, default_value = "1024,1024,768", allow_hyphen_values = true)]
    pub dims: Dims,
    /// Directory for the generated store.
    #[arg(long, default_value = "target/bench")]
    pub dir: PathBuf,
    /// Image size.
    #[arg(long, default_value_t = 512)]
    pub size: u32,
    /// Frames of the turntable.
    #[arg(long, default_value_t = 36, value_parser = clap::builder::RangedU64ValueParser::<u32>::new().range(2..))]
    pub frames: u32,
    /// Session budgets, comma-separated (e.g. unbounded,256MiB).
    #[arg(long, default_value = "unbounded,256MiB", value_delimiter = ',')]
    pub memory: Vec<Budget>,
    /// The first view of the turntable.
    #[arg(long, default_value = "1,1,1", allow_hyphen_values = true)]
    pub view: Vector,
    /// Transfer function: a preset or a file.
    #[arg(long, default_value = "docs/examples/phantom-u16.tf")]
    pub tf: String,
    /// Value range mapped to [0,1] (default: the file's, or the store's).
    #[arg(long, allow_hyphen_values = true, value_name = "LO,HI")]
    pub tf_range: Option<TfRange>,
    /// Repeats of the cold progressive start.
    #[arg(long, default_value_t = 5, value_parser = at_least_one())]
    pub runs: usize,
    /// Cancels at random points.
    #[arg(long, default_value_t = 20, value_parser = at_least_one())]
    pub cancels: usize,
    /// Write the results as JSON.
    #[arg(long, value_name = "FILE")]
    pub json: Option<PathBuf>,
}

/// A count of at least one (runs, threads).
fn at_least_one() -> clap::builder::RangedU64ValueParser<usize> {
    clap::builder::RangedU64ValueParser::new().range(1..)
}

#[derive(Args, Debug)]
pub struct BenchE2eArgs {
    /// Rounds per configuration (each round runs every mode once, cold).
    #[arg(long, default_value_t = 3, value_parser = at_least_one())]
    pub runs: usize,
    /// Directory for the benchmark stores (created; stores are reused between runs).
    #[arg(long, default_value = "target/bench")]
    pub dir: PathBuf,
    /// Volumes: cthead, embryo (from ../shared/data) and phantomN (generated N³ u8).
    #[arg(
        long,
        default_value = "cthead,embryo,phantom1024",
        value_delimiter = ','
    )]
    pub volumes: Vec<String>,
    /// Views, separated by `;`.
    #[arg(
        long,
        default_value = "0,0,1;1,1,1",
        allow_hyphen_values = true,
        value_delimiter = ';',
        value_name = "X,Y,Z;…"
    )]
    pub views: Vec<Vector>,
    /// Emulated slow device for the second set of runs (`none` to skip).
    #[arg(long, default_value = "100MB", value_name = "SIZE|none")]
    pub throttle: Throttle,
    /// Image size.
    #[arg(long, default_value_t = 512)]
    pub size: u32,
    /// Directory with volumes.json (default: ../shared/data if present).
    #[arg(long)]
    pub data: Option<PathBuf>,
    /// Write the rows as JSON.
    #[arg(long, value_name = "FILE")]
    pub json: Option<PathBuf>,
}

#[derive(Args, Debug)]
pub struct BenchKernelArgs {
    /// Timed runs per case (after one warm-up).
    #[arg(long, default_value_t = 5, value_parser = at_least_one())]
    pub runs: usize,
    /// Threads (default: 1 and every core).
    #[arg(long, value_parser = at_least_one())]
    pub threads: Option<usize>,
    /// Image size.
    #[arg(long, default_value_t = 512)]
    pub size: u32,
    /// Brick size.
    #[arg(long, default_value_t = brickcast_store::DEFAULT_BRICK)]
    pub brick: u32,
    /// Comma-separated volume sizes of generated phantoms (the embryo and CThead are added
    /// when ../shared/data is found).
    #[arg(long, default_value = "128,256,512", value_delimiter = ',')]
    pub phantoms: Vec<u64>,
    /// Voxel types of the generated phantoms, comma-separated (u8, u16, i16).
    #[arg(long, default_value = "u8", value_delimiter = ',')]
    pub types: Vec<brickcast_store::VoxelType>,
    /// Kernels to compare, comma-separated: scalar, avx2, avx512, auto (those this CPU cannot
    /// run are skipped with a note).
    #[arg(long, default_value = "scalar,avx2,avx512", value_delimiter = ',')]
    pub kernels: Vec<brickcast_render::Simd>,
    /// Directory with volumes.json (default: ../shared/data if present).
    #[arg(long)]
    pub data: Option<PathBuf>,
    /// Shade with gradients (phantoms and volumes are bricked with a halo of 2).
    #[arg(long)]
    pub shading: bool,
    /// Write the rows as JSON.
    #[arg(long, value_name = "FILE")]
    pub json: Option<PathBuf>,
}

// ---- typed values -------------------------------------------------------------------------

/// User text as a message quotes it: at most 40 characters, so that every message stays one
/// short line whatever was typed.
pub fn clip(s: &str) -> String {
    const MAX: usize = 40;
    if s.chars().count() <= MAX {
        s.to_string()
    } else {
        let head: String = s.chars().take(MAX - 1).collect();
        format!("{head}…")
    }
}

/// Most threads a command may ask for (render threads, readers).
pub const MAX_THREADS: usize = 1024;

/// A whole number of at most `max`.
fn whole(t: &str, max: u64) -> Result<u64, String> {
    let t = t.trim();
    let v = t.parse::<u64>().map_err(|e| match e.kind() {
        IntErrorKind::Empty => "a number is missing".to_string(),
        IntErrorKind::PosOverflow => format!("`{}` is too large (at most {max})", clip(t)),
        _ if t.starts_with('-') => "must not be negative".to_string(),
        _ => format!("`{}` is not a whole number", clip(t)),
    })?;
    if v > max {
        return Err(format!("`{}` is too large (at most {max})", clip(t)));
    }
    Ok(v)
}

/// A whole number that fits a `u32`.
pub fn whole_u32(t: &str) -> Result<u32, String> {
    whole(t, u32::MAX as u64).map(|v| v as u32)
}

/// A whole number that fits a `u64`.
pub fn whole_u64(t: &str) -> Result<u64, String> {
    whole(t, u64::MAX)
}

/// `--compression`: `none`, `lz4`, `zstd` or `zstd:LEVEL`.
pub fn compression(t: &str) -> Result<brickcast_store::Compression, String> {
    t.parse()
}

/// `--levels`: `auto` or a whole number of coarser levels.
pub fn levels(t: &str) -> Result<Levels, String> {
    if t.trim().eq_ignore_ascii_case("auto") {
        return Ok(Levels::Auto);
    }
    whole_u32(t)
        .map(Levels::Count)
        .map_err(|e| format!("{e} (expected a number of coarser levels or `auto`)"))
}

/// A positive whole number of at most `max`.
fn positive(t: &str, max: u64) -> Result<u64, String> {
    match whole(t, max) {
        Ok(0) => Err(format!("`{}` is not a positive integer", clip(t.trim()))),
        Err(e) if !e.contains("too large") && !e.contains("missing") => {
            Err(format!("`{}` is not a positive integer", clip(t.trim())))
        }
        r => r,
    }
}

/// `--threads`: 0 (every core) to [`MAX_THREADS`].
pub fn threads(t: &str) -> Result<usize, String> {
    let v = whole(t, u64::MAX)?;
    if v > MAX_THREADS as u64 {
        return Err(format!("at most {MAX_THREADS} (0 uses every core)"));
    }
    Ok(v as usize)
}

/// `--readers`: 1 to [`MAX_THREADS`].
pub fn readers(t: &str) -> Result<usize, String> {
    match whole(t, u64::MAX)? {
        v if (1..=MAX_THREADS as u64).contains(&v) => Ok(v as usize),
        _ => Err(format!("must be between 1 and {MAX_THREADS}")),
    }
}

/// `--group`: at least 1.
pub fn groups(t: &str) -> Result<u32, String> {
    match whole_u32(t)? {
        0 => Err("must be at least 1 (1 renders the image as one group)".into()),
        v => Ok(v),
    }
}

/// `N` comma-separated finite numbers.
fn numbers<const N: usize>(s: &str) -> Result<[f64; N], String> {
    let parts: Vec<&str> = s.split(',').map(str::trim).collect();
    if parts.len() != N {
        return Err(format!("expected {N} comma-separated numbers"));
    }
    let mut out = [0.0; N];
    for (o, p) in out.iter_mut().zip(&parts) {
        *o = p
            .parse::<f64>()
            .ok()
            .filter(|v| v.is_finite())
            .ok_or_else(|| format!("`{}` is not a finite number", clip(p)))?;
    }
    Ok(out)
}

/// `WxH` (`x` or `X`), both positive.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Size {
    pub width: u32,
    pub height: u32,
}

impl FromStr for Size {
    type Err = String;
    fn from_str(s: &str) -> Result<Size, String> {
        let (w, h) = s
            .split_once(['x', 'X'])
            .ok_or("expected WxH, e.g. 512x512")?;
        let side = |v: &str| positive(v, u32::MAX as u64).map(|v| v as u32);
        Ok(Size {
            width: side(w)?,
            height: side(h)?,
        })
    }
}

/// `X,Y,Z` of finite numbers (a direction).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Vector(pub [f64; 3]);

impl FromStr for Vector {
    type Err = String;
    fn from_str(s: &str) -> Result<Vector, String> {
        numbers::<3>(s).map(Vector)
    }
}

/// `SX,SY,SZ` voxel spacing: finite and positive.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Spacing(pub [f64; 3]);

impl FromStr for Spacing {
    type Err = String;
    fn from_str(s: &str) -> Result<Spacing, String> {
        let v = numbers::<3>(s)?;
        if v.iter().any(|x| *x <= 0.0) {
            return Err("every spacing must be positive".into());
        }
        Ok(Spacing(v))
    }
}

/// `X,Y,Z` volume dimensions: positive integers.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Dims(pub [u64; 3]);

impl FromStr for Dims {
    type Err = String;
    fn from_str(s: &str) -> Result<Dims, String> {
        let parts: Vec<&str> = s.split(',').collect();
        if parts.len() != 3 {
            return Err("expected X,Y,Z, e.g. 256,256,113".into());
        }
        let mut out = [0u64; 3];
        for (o, p) in out.iter_mut().zip(&parts) {
            *o = positive(p, u64::MAX)?;
        }
        Ok(Dims(out))
    }
}

/// `LO,HI`: finite, LO below HI.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TfRange(pub ValueRange);

impl FromStr for TfRange {
    type Err = String;
    fn from_str(s: &str) -> Result<TfRange, String> {
        let [lo, hi] = numbers::<2>(s)?;
        if hi <= lo {
            return Err("LO must be below HI".into());
        }
        Ok(TfRange(ValueRange { lo, hi }))
    }
}

/// `SIZE` bytes per second, or `none`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Throttle(pub Option<u64>);

impl FromStr for Throttle {
    type Err = String;
    fn from_str(s: &str) -> Result<Throttle, String> {
        if s.trim() == "none" {
            return Ok(Throttle(None));
        }
        s.parse::<Bytes>().map(|b| Throttle(Some(b.0)))
    }
}

/// `auto` or `auto:BIAS` (BIAS finite and positive).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Lod(pub f64);

impl FromStr for Lod {
    type Err = String;
    fn from_str(s: &str) -> Result<Lod, String> {
        let bias = match s.trim().split_once(':') {
            None if s.trim() == "auto" => 1.0,
            Some(("auto", b)) => {
                let [b] = numbers::<1>(b)?;
                if b <= 0.0 {
                    return Err("the bias must be positive".into());
                }
                b
            }
            _ => return Err("expected auto or auto:BIAS, e.g. auto:2".into()),
        };
        Ok(Lod(bias))
    }
}

/// `--frames`: a positive whole number.
pub fn frames(t: &str) -> Result<u32, String> {
    positive(t, u32::MAX as u64).map(|v| v as u32)
}

/// `--fps`: frames per second, from [`brickcast_render::MIN_FPS`] to
/// [`brickcast_render::MAX_FPS`].
pub fn fps(t: &str) -> Result<f64, String> {
    let [f] = numbers::<1>(t)?;
    if !(brickcast_render::MIN_FPS..=brickcast_render::MAX_FPS).contains(&f) {
        return Err(format!(
            "must be between {} and {} frames per second",
            brickcast_render::MIN_FPS,
            brickcast_render::MAX_FPS
        ));
    }
    Ok(f)
}

/// `--axis`: `up` or a non-zero world direction `X,Y,Z`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Axis {
    Up,
    World([f64; 3]),
}

impl FromStr for Axis {
    type Err = String;
    fn from_str(s: &str) -> Result<Axis, String> {
        if s.trim().eq_ignore_ascii_case("up") {
            return Ok(Axis::Up);
        }
        let v = numbers::<3>(s).map_err(|e| format!("{e} (or `up`)"))?;
        if v.iter().all(|c| *c == 0.0) {
            return Err("the axis must not be the zero vector".into());
        }
        Ok(Axis::World(v))
    }
}

/// `--zoom`: finite and positive.
pub fn zoom(t: &str) -> Result<f64, String> {
    let [z] = numbers::<1>(t)?;
    if z <= 0.0 {
        return Err("must be positive".into());
    }
    Ok(z)
}

/// An angle in degrees: finite, at most ±1e6.
pub fn angle(t: &str) -> Result<f64, String> {
    let [a] = numbers::<1>(t)?;
    if a.abs() > 1e6 {
        return Err("must be within ±1e6 degrees".into());
    }
    Ok(a)
}

/// `R,G,B`: each in [0, 1].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Rgb(pub [f64; 3]);

impl FromStr for Rgb {
    type Err = String;
    fn from_str(s: &str) -> Result<Rgb, String> {
        let v = numbers::<3>(s)?;
        if v.iter().any(|c| !(0.0..=1.0).contains(c)) {
            return Err("each component must be in [0, 1]".into());
        }
        Ok(Rgb(v))
    }
}

/// `X0,X1,Y0,Y1,Z0,Z1`: finite, each low bound at most its high bound.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Crop(pub [f64; 6]);

impl FromStr for Crop {
    type Err = String;
    fn from_str(s: &str) -> Result<Crop, String> {
        let v = numbers::<6>(s)?;
        for (a, name) in ["X", "Y", "Z"].iter().enumerate() {
            if v[2 * a] > v[2 * a + 1] {
                return Err(format!("{name}0 must not be above {name}1"));
            }
        }
        Ok(Crop(v))
    }
}

/// `KA,KD,KS,SHININESS`: coefficients finite and non-negative, shininess positive.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ShadingParams(pub BlinnPhong);

impl FromStr for ShadingParams {
    type Err = String;
    fn from_str(s: &str) -> Result<ShadingParams, String> {
        let [ka, kd, ks, shininess] = numbers::<4>(s)?;
        if [ka, kd, ks].iter().any(|k| *k < 0.0) {
            return Err("the coefficients KA, KD and KS must be non-negative".into());
        }
        if shininess <= 0.0 {
            return Err("the shininess must be positive".into());
        }
        let p = BlinnPhong {
            ka,
            kd,
            ks,
            shininess,
        };
        // Whatever else the library requires of the coefficients.
        p.validate().map_err(|e| e.to_string())?;
        Ok(ShadingParams(p))
    }
}

/// A byte count: `4096`, `64KiB`, `1.5GiB`, `100MB` (units B, K/KB, KiB, M/MB, MiB, G/GB, GiB,
/// T/TB, TiB, case-insensitive); at least one byte and at most `u64::MAX`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Bytes(pub u64);

impl FromStr for Bytes {
    type Err = String;
    fn from_str(s: &str) -> Result<Bytes, String> {
        let t = s.trim();
        let split = t
            .find(|c: char| !(c.is_ascii_digit() || c == '.'))
            .unwrap_or(t.len());
        let (num, unit) = t.split_at(split);
        let mult: u64 = match unit.trim().to_ascii_lowercase().as_str() {
            "" | "b" => 1,
            "k" | "kb" => 1_000,
            "kib" => 1 << 10,
            "m" | "mb" => 1_000_000,
            "mib" => 1 << 20,
            "g" | "gb" => 1_000_000_000,
            "gib" => 1 << 30,
            "t" | "tb" => 1_000_000_000_000,
            "tib" => 1 << 40,
            _ if num.is_empty() => {
                return Err("expected a size such as 64MiB, 1GiB or 100MB".into())
            }
            u => {
                return Err(format!(
                    "unknown unit `{}` (use B, KB, KiB, MB, MiB, GB, GiB, TB or TiB)",
                    clip(u)
                ))
            }
        };
        let too_large = || format!("too large (at most {} bytes)", u64::MAX);
        let bytes = if num.contains('.') {
            let v: f64 = num
                .parse()
                .map_err(|_| "expected a size such as 64MiB, 1GiB or 100MB".to_string())?;
            let b = (v * mult as f64).floor();
            // 2^64 is the first value that does not fit.
            if b >= 18446744073709551616.0 {
                return Err(too_large());
            }
            b as u64
        } else {
            let v = num.parse::<u64>().map_err(|e| match e.kind() {
                IntErrorKind::PosOverflow => too_large(),
                _ => "expected a size such as 64MiB, 1GiB or 100MB".to_string(),
            })?;
            v.checked_mul(mult).ok_or_else(too_large)?
        };
        if bytes == 0 {
            return Err("must be at least one byte".into());
        }
        Ok(Bytes(bytes))
    }
}

/// A duration: `2ms`, `500us` (or `µs`), `100ns`, `0.01s`, `1.5` (seconds); non-negative and
/// representable as a `Duration`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Latency(pub Duration);

impl FromStr for Latency {
    type Err = String;
    fn from_str(s: &str) -> Result<Latency, String> {
        let t = s.trim();
        if t.starts_with('-') {
            return Err("must not be negative".into());
        }
        let split = t
            .find(|c: char| !(c.is_ascii_digit() || c == '.'))
            .unwrap_or(t.len());
        let (num, unit) = t.split_at(split);
        let v: f64 = num
            .parse()
            .map_err(|_| "expected a duration such as 2ms, 500us or 0.01s".to_string())?;
        let secs = match unit.trim() {
            "" | "s" => v,
            "ms" => v * 1e-3,
            "us" | "µs" => v * 1e-6,
            "ns" => v * 1e-9,
            u => return Err(format!("unknown unit `{}` (use s, ms, us, ns)", clip(u))),
        };
        Duration::try_from_secs_f64(secs)
            .map(Latency)
            .map_err(|_| format!("too long (at most {} s)", u64::MAX))
    }
}

/// `--step`: positive and finite, and at least 2^-25: below that every ray of every volume
/// would take more than the 2^24 samples the renderer supports.
pub fn step(t: &str) -> Result<f64, String> {
    let v = t
        .trim()
        .parse::<f64>()
        .ok()
        .filter(|v| v.is_finite() && *v > 0.0)
        .ok_or("must be a positive number")?;
    if v < 1.0 / (1u64 << 25) as f64 {
        return Err(
            "below 3e-8 (2^-25): a ray would take more than 2^24 samples, the most supported"
                .into(),
        );
    }
    Ok(v)
}

/// `--perspective`: a field of view in (0, 180) degrees.
pub fn field_of_view(t: &str) -> Result<f64, String> {
    t.trim()
        .parse::<f64>()
        .ok()
        .filter(|v| *v > 0.0 && *v < 180.0)
        .ok_or_else(|| "the field of view must be between 0 and 180 degrees (exclusive)".into())
}

/// `--kernel`: a kernel this CPU can run.
pub fn kernel(t: &str) -> Result<Simd, String> {
    let k = t
        .parse::<Simd>()
        .map_err(|_| "unknown kernel (expected auto, scalar, avx2 or avx512)".to_string())?;
    if !k.available() {
        return Err("this CPU does not support it (try auto or scalar)".into());
    }
    Ok(k)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sizes_accept_both_separators_and_refuse_zero_and_overflow() {
        assert_eq!(
            "24x20".parse::<Size>(),
            Ok(Size {
                width: 24,
                height: 20
            })
        );
        assert_eq!("8X9".parse::<Size>().unwrap().height, 9);
        assert_eq!(
            "0x10".parse::<Size>().unwrap_err(),
            "`0` is not a positive integer"
        );
        assert!("4294967296x1"
            .parse::<Size>()
            .unwrap_err()
            .contains("too large (at most 4294967295)"));
        assert_eq!(
            "10".parse::<Size>().unwrap_err(),
            "expected WxH, e.g. 512x512"
        );
    }

    #[test]
    fn byte_sizes_are_exact_and_refuse_what_does_not_fit() {
        for (t, b) in [
            ("4096", 4096),
            ("64MiB", 64 << 20),
            ("100MB", 100_000_000),
            ("1.5GiB", 3 << 29),
            ("16kib", 16 << 10),
            ("18446744073709551615", u64::MAX),
        ] {
            assert_eq!(t.parse::<Bytes>(), Ok(Bytes(b)), "{t}");
        }
        for (t, why) in [
            ("99999999999999999999", "too large"),
            ("18446744073709551616", "too large"),
            ("17179869184GiB", "too large"),
            ("20000000000000000000.5", "too large"),
            ("0", "at least one byte"),
            ("0.1", "at least one byte"),
            ("lots", "expected a size"),
            ("5 parsecs", "unknown unit"),
            ("-5MB", "expected a size"),
        ] {
            let e = t.parse::<Bytes>().unwrap_err();
            assert!(e.contains(why), "{t}: {e}");
        }
    }

    #[test]
    fn latencies_refuse_negative_nan_and_overlong_values() {
        assert_eq!(
            "2ms".parse::<Latency>(),
            Ok(Latency(Duration::from_millis(2)))
        );
        assert_eq!(
            "1.5".parse::<Latency>(),
            Ok(Latency(Duration::from_millis(1500)))
        );
        for (t, why) in [
            ("18446744073709551615s", "too long"),
            ("1e300", "unknown unit `e300`"),
            ("-1ms", "negative"),
            ("nan", "expected a duration"),
            ("5 fortnights", "unknown unit"),
        ] {
            let e = t.parse::<Latency>().unwrap_err();
            assert!(e.contains(why), "{t}: {e}");
        }
    }

    #[test]
    fn lists_dims_ranges_and_shading_params() {
        assert_eq!("1, -2,3e1".parse::<Vector>(), Ok(Vector([1.0, -2.0, 30.0])));
        assert!("1,2".parse::<Vector>().unwrap_err().contains("expected 3"));
        assert_eq!("4,5,6".parse::<Dims>(), Ok(Dims([4, 5, 6])));
        assert_eq!(
            "-1,7,5".parse::<Dims>().unwrap_err(),
            "`-1` is not a positive integer"
        );
        assert!("1,0,1".parse::<Spacing>().is_err());
        assert_eq!("5,1".parse::<TfRange>().unwrap_err(), "LO must be below HI");
        assert!("1e308,1e309"
            .parse::<TfRange>()
            .unwrap_err()
            .contains("`1e309` is not a finite number"));
        assert!("0.3,0.7,0.3,0"
            .parse::<ShadingParams>()
            .unwrap_err()
            .contains("shininess"));
        assert!("-0.3,0.7,0.3,32"
            .parse::<ShadingParams>()
            .unwrap_err()
            .contains("non-negative"));
    }

    #[test]
    fn counts_steps_and_fields_of_view() {
        assert_eq!(threads("0"), Ok(0));
        assert!(threads("1025").unwrap_err().contains("at most 1024"));
        assert_eq!(readers("0").unwrap_err(), "must be between 1 and 1024");
        assert!(groups("0").is_err());
        assert_eq!(whole_u32("-1").unwrap_err(), "must not be negative");
        assert_eq!(whole_u32("abc").unwrap_err(), "`abc` is not a whole number");
        assert_eq!(step("0.5"), Ok(0.5));
        for bad in ["0", "-1", "NaN", "inf", "1e-300"] {
            assert!(step(bad).is_err(), "{bad}");
        }
        assert!(field_of_view("180").is_err() && field_of_view("1e-300").is_ok());
        assert!(kernel("neon").unwrap_err().contains("unknown kernel"));
        assert_eq!(kernel("scalar"), Ok(Simd::Scalar));
    }

    #[test]
    fn orbit_values() {
        assert_eq!(frames("36"), Ok(36));
        assert_eq!(frames("0").unwrap_err(), "`0` is not a positive integer");
        assert!(frames("-3").is_err());
        assert_eq!(fps("24"), Ok(24.0));
        assert_eq!(fps("29.97"), Ok(29.97));
        for bad in ["0", "-1", "1001", "nan", "0.001"] {
            assert!(fps(bad).is_err(), "{bad}");
        }
        assert_eq!("up".parse::<Axis>(), Ok(Axis::Up));
        assert_eq!("UP".parse::<Axis>(), Ok(Axis::Up));
        assert_eq!("0,0,-1".parse::<Axis>(), Ok(Axis::World([0.0, 0.0, -1.0])));
        assert_eq!(
            "0,-0,0".parse::<Axis>().unwrap_err(),
            "the axis must not be the zero vector"
        );
        assert!("down".parse::<Axis>().unwrap_err().contains("or `up`"));
    }

    /// `orbit` takes every option of `render` but those of its outputs (`-o`, `--out-npy`,
    /// `--stats`, progressive passes), with the same help, default and value name, so the two
    /// cannot drift apart.
    #[test]
    fn orbit_takes_the_render_options() {
        use clap::CommandFactory;
        let cli = Cli::command();
        let render = cli.find_subcommand("render").unwrap();
        let orbit = cli.find_subcommand("orbit").unwrap();
        let own = [
            "output",
            "out_npy",
            "stats",
            "progressive",
            "passes_dir",
            "stats_json",
            "physical_bound",
        ];
        let describe = |a: &clap::Arg| {
            format!(
                "{:?} {:?} {:?} {:?}",
                a.get_long(),
                a.get_help().map(|h| h.to_string()),
                a.get_default_values(),
                a.get_value_names()
            )
        };
        let mut checked = 0;
        for a in render.get_arguments() {
            let id = a.get_id().as_str();
            if own.contains(&id) {
                continue;
            }
            let o = orbit
                .get_arguments()
                .find(|o| o.get_id() == a.get_id())
                .unwrap_or_else(|| panic!("orbit lacks render's --{id}"));
            assert_eq!(describe(o), describe(a), "--{id}");
            checked += 1;
        }
        assert!(checked > 30, "only {checked} options compared");
    }

    #[test]
    fn long_text_is_clipped() {
        let long = "9".repeat(300);
        let c = clip(&long);
        assert_eq!(c.chars().count(), 40);
        assert!(c.ends_with('…'));
        let e = format!("{}x1", long).parse::<Size>().unwrap_err();
        assert!(e.len() < 100, "{e}");
    }
}

#[derive(Args, Debug)]
pub struct BenchPaperArgs {
    /// Repeats of every measurement (medians and min–max over them).
    #[arg(long, default_value_t = 3, value_parser = at_least_one())]
    pub runs: usize,
    /// Directory for the benchmark stores (created; stores are reused between runs).
    #[arg(long, default_value = "target/bench")]
    pub dir: PathBuf,
    /// Directory for reproduction.md and reproduction/ (CSV, JSON, SVG).
    #[arg(long, default_value = "docs")]
    pub out: PathBuf,
    /// Smoke test: 1 run, small volumes, fewer configurations.
    #[arg(long)]
    pub quick: bool,
    /// Directory with volumes.json and raw/ (default: ../shared/data if present).
    #[arg(long)]
    pub data: Option<PathBuf>,
    /// Measure nothing: rewrite the CSVs, plots and reproduction.md under --out from this
    /// results.json of an earlier run.
    #[arg(long, value_name = "RESULTS_JSON", conflicts_with_all = ["runs", "quick", "dir"])]
    pub from_results: Option<PathBuf>,
}

#[derive(Args, Debug)]
pub struct BenchIoArgs {
    /// The store.
    pub store: PathBuf,
    /// Repeats of each stage.
    #[arg(long, default_value_t = 5)]
    pub runs: usize,
    /// Write the results as JSON.
    #[arg(long, value_name = "FILE")]
    pub json: Option<PathBuf>,
}
