//! Command-line syntax.

use std::path::PathBuf;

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
    /// Streams slab by slab: memory stays below (K + 2·halo) z-slices plus one brick, e.g.
    /// about 66 × 2048 × 2048 × 2 B ≈ 530 MiB for a 2048² u16 volume with K = 64 (printed
    /// before converting). The output appears only when complete.
    Convert(ConvertArgs),
    /// Print a store's header, brick count, file size and constant-brick fraction.
    Info(InfoArgs),
    /// Render a store (or a volume file, bricked in memory first) to PNG.
    Render(Box<RenderArgs>),
    /// Write a procedural head-phantom volume straight into a store, slab by slab.
    Generate(GenerateArgs),
    /// Benchmarks.
    #[command(subcommand)]
    Bench(BenchCommand),
}

#[derive(Args, Debug, Clone, Default)]
pub struct RawArgs {
    /// Dimensions of a headerless raw input.
    #[arg(long, value_name = "X,Y,Z")]
    pub dims: Option<String>,
    /// Voxel type of a headerless raw input.
    #[arg(long, value_name = "u8|u16|i16|f32")]
    pub dtype: Option<String>,
    /// Voxel spacing of a headerless raw input (default 1,1,1).
    #[arg(long, value_name = "SX,SY,SZ")]
    pub spacing: Option<String>,
    /// Byte order of a headerless raw input.
    #[arg(long, value_name = "little|big", default_value = "little")]
    pub byte_order: String,
}

#[derive(Args, Debug)]
pub struct ConvertArgs {
    /// Input volume: .raw (with --dims and --dtype), .nrrd/.nhdr, .nii/.nii.gz, .mhd/.mha.
    pub input: PathBuf,
    /// Output store file.
    #[arg(short, long)]
    pub output: PathBuf,
    /// Brick size K (core voxels per axis, 4..=256).
    #[arg(long, default_value_t = brickcast_store::DEFAULT_BRICK)]
    pub brick: u32,
    /// Halo width in voxels (1..=4).
    #[arg(long, default_value_t = brickcast_store::DEFAULT_HALO)]
    pub halo: u32,
    #[command(flatten)]
    pub raw: RawArgs,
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
    pub view: String,
    /// Up hint.
    #[arg(
        long,
        default_value = "0,1,0",
        allow_hyphen_values = true,
        value_name = "X,Y,Z"
    )]
    pub up: String,
    /// Image size.
    #[arg(long, default_value = "512x512", value_name = "WxH")]
    pub size: String,
    /// Sample distance as a multiple of the smallest voxel spacing.
    #[arg(long, default_value_t = 1.0, allow_negative_numbers = true)]
    pub step: f64,
    /// Perspective camera with this field of view in degrees (default: orthographic).
    #[arg(long, value_name = "FOV_DEGREES", allow_negative_numbers = true)]
    pub perspective: Option<f64>,
    /// Transfer function: linear, grey, hot, bone, viridis, coolwarm, or a file.
    #[arg(long, default_value = "linear", value_name = "NAME|FILE")]
    pub tf: String,
    /// Value range mapped to [0,1] (default: [min(0, vmin), vmax]).
    #[arg(long, allow_hyphen_values = true, value_name = "LO,HI")]
    pub tf_range: Option<String>,
    /// Compositing.
    #[arg(long, value_enum, default_value_t = CompositingArg::Ea)]
    pub compositing: CompositingArg,
    /// Ray-marching kernel: auto (the widest SIMD this CPU has), scalar, avx2 (8 rays per
    /// packet) or avx512 (16). Images are bit-identical whichever runs.
    #[arg(long, default_value = "auto", value_name = "auto|scalar|avx2|avx512")]
    pub kernel: String,
    /// Gradient shading: Blinn–Phong with a headlight (emission–absorption only; a store
    /// needs a halo of at least 2: `brickcast convert --halo 2`).
    #[arg(long)]
    pub shading: bool,
    /// Shading coefficients with --shading: ambient, diffuse, specular, shininess [default:
    /// 0.3,0.7,0.3,32].
    #[arg(long, value_name = "KA,KD,KS,SHININESS")]
    pub shading_params: Option<String>,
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
    #[arg(long, default_value_t = 0)]
    pub threads: usize,
    /// Execution mode: data (data-driven, overlapped I/O), program (program-driven), or
    /// conventional (load everything, then render).
    #[arg(long, default_value = "data")]
    pub mode: String,
    /// Prefetch order of the data and program modes: front-to-back or rays.
    #[arg(long, default_value = "front-to-back")]
    pub prefetch: String,
    /// Split the image into N×N ray groups rendered one after another.
    #[arg(long, default_value_t = 1, value_name = "N")]
    pub group: u32,
    /// Memory budget for bricks, e.g. 64MiB or 1GiB (default: unbounded).
    #[arg(long, value_name = "SIZE")]
    pub memory: Option<String>,
    /// Prefetcher reader threads.
    #[arg(long, default_value_t = brickcast_exec::DEFAULT_READERS)]
    pub readers: usize,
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
    /// Write the stats as one flat JSON object.
    #[arg(long, value_name = "FILE")]
    pub stats_json: Option<PathBuf>,
    /// Also write the float image as NumPy .npy.
    #[arg(long, value_name = "FILE")]
    pub out_npy: Option<PathBuf>,
    /// Brick size when bricking a volume file in memory.
    #[arg(long, default_value_t = brickcast_store::DEFAULT_BRICK)]
    pub brick: u32,
    #[command(flatten)]
    pub raw: RawArgs,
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
    #[arg(long, value_name = "BYTES_PER_SECOND")]
    pub io_throttle: Option<String>,
    /// Emulate network storage: add this latency to every read (e.g. 2ms).
    #[arg(long, value_name = "DURATION")]
    pub io_latency: Option<String>,
}

#[derive(Args, Debug)]
pub struct DemoArgs {
    /// Phantom size (voxels per axis).
    #[arg(long, default_value_t = 256)]
    pub size: u64,
    /// Directory for the store and image (default: <temp>/brickcast-demo).
    #[arg(long)]
    pub dir: Option<PathBuf>,
    /// Render threads (default: every core).
    #[arg(long, default_value_t = 0)]
    pub threads: usize,
}

#[derive(Args, Debug)]
pub struct GenerateArgs {
    /// Output store file.
    #[arg(short, long)]
    pub output: PathBuf,
    /// Volume size.
    #[arg(long, default_value = "256,256,256", value_name = "X,Y,Z")]
    pub dims: String,
    /// Voxel type.
    #[arg(long, default_value = "u8")]
    pub dtype: String,
    /// Brick size K.
    #[arg(long, default_value_t = brickcast_store::DEFAULT_BRICK)]
    pub brick: u32,
    /// Noise seed.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
}

#[derive(Subcommand, Debug)]
pub enum BenchCommand {
    /// Memory-resident kernel speed (samples per second per thread).
    Kernel(BenchKernelArgs),
    /// End-to-end time from a cold store: conventional vs program vs data vs the bound.
    E2e(BenchE2eArgs),
    /// Regenerate the paper's Tables 1–6 on this machine and write docs/reproduction.md.
    Paper(BenchPaperArgs),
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
    #[arg(long, default_value = "0,0,1;1,1,1", allow_hyphen_values = true)]
    pub views: String,
    /// Emulated slow device for the second set of runs (`none` to skip).
    #[arg(long, default_value = "100MB")]
    pub throttle: String,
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
