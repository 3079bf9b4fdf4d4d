//! The arguments of the `bench` subcommands.

use std::path::PathBuf;
use std::str::FromStr;

use clap::{Args, Subcommand};

use super::values::*;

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
    /// An OME-Zarr image rendered in place against the store converted from it: first
    /// frames, a turntable, the first image over HTTP, `index` against `convert`.
    InPlace(BenchInPlaceArgs),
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
    /// Kernels to compare, comma-separated: scalar, avx2, avx2-loads, avx512, auto (those this
    /// CPU cannot run are skipped with a note).
    #[arg(
        long,
        default_value = "scalar,avx2,avx2-loads,avx512",
        value_delimiter = ','
    )]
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

#[derive(Args, Debug)]
pub struct BenchInPlaceArgs {
    /// The OME-Zarr image (a local directory).
    pub image: PathBuf,
    /// The store converted from it, made as `convert` makes it when it cannot be opened
    /// (default: NAME.bcs beside the image).
    #[arg(long)]
    pub store: Option<PathBuf>,
    /// A second image of the same voxels in other chunks (e.g. one z-plane per chunk): its
    /// first frames against the store's too.
    #[arg(long)]
    pub planes: Option<PathBuf>,
    /// The image over HTTP (e.g. served by `cargo run -p brickcast-testkit --example
    /// range_server`): the first progressive image and the bytes fetched.
    #[arg(long)]
    pub url: Option<String>,
    /// Image size.
    #[arg(long, default_value_t = 512)]
    pub size: u32,
    /// Frames of the turntable (0: none).
    #[arg(long, default_value_t = 36)]
    pub frames: u32,
    /// Rounds of first frames (in place and store interleaved) and of the HTTP start.
    #[arg(long, default_value_t = 5, value_parser = at_least_one())]
    pub runs: usize,
    /// Rounds of `index` against `convert` (0: none; the index is still made when missing).
    #[arg(long, default_value_t = 3)]
    pub index_runs: usize,
    /// Session budget of every renderer (or unbounded).
    #[arg(long, default_value = "unbounded")]
    pub memory: Budget,
    /// The first view of the turntable.
    #[arg(long, default_value = "1,1,1", allow_hyphen_values = true)]
    pub view: Vector,
    /// Transfer function: a preset or a file.
    #[arg(long, default_value = "viridis")]
    pub tf: String,
    /// Value range mapped to [0,1] (default: the file's, or the data's).
    #[arg(long, allow_hyphen_values = true, value_name = "LO,HI")]
    pub tf_range: Option<TfRange>,
    /// Read the store with pread instead of mapping it (as `render --no-mmap`).
    #[arg(long)]
    pub no_mmap: bool,
    /// Write the results as JSON.
    #[arg(long, value_name = "FILE")]
    pub json: Option<PathBuf>,
}
