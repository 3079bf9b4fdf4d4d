//! Each subcommand: turn arguments into library calls and print the result, one file per
//! subcommand (or family); the policy — what a flag means for a frame, a session, a mapping —
//! is the request layer's (`brickcast_request`), reached through [`options`].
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
#[cfg(feature = "bench")]
use brickcast_bench::{e2e::E2eOptions, kernel::KernelOptions, paper::PaperOptions, BenchError};
use brickcast_exec::{
    image_channels, render_orbit, CancelToken, ExecError, FrameRequest, IoOptions, Orbit,
    OrbitAxis, Renderer, SessionOptions, MIN_SHADING_HALO,
};
use brickcast_formats::InputOptions;
use brickcast_render::{AnimationFormat, AnimationWriter, Camera, FrameShape, Image};
use brickcast_request::{CompositingSpec, FrameSpec, Param, TransferSpec};
use brickcast_store::input::RawOptions;
use brickcast_store::{
    check_output, memory_bound, write_store_file, MmapChoice, Phantom, Store, VolumeSource,
    VoxelType, WriteError, WriteOptions, DEFAULT_HALO,
};
use indicatif::{ProgressBar, ProgressStyle};

use crate::args::*;

/// Marker error: a signal interrupted the command — SIGINT (Ctrl-C), SIGTERM or SIGHUP — and
/// its temporary outputs were removed. The message names the signal; the exit code is 128 +
/// its number ([`Interrupted::exit_code`]).
#[derive(Debug)]
pub struct Interrupted;
impl Interrupted {
    /// 130 for SIGINT, 143 for SIGTERM, 129 for SIGHUP (the shell's convention for a command
    /// ended by that signal); 130 if no signal was caught.
    pub fn exit_code(&self) -> i32 {
        128 + caught_signal().map_or(2, |(n, _)| n)
    }
}
impl std::fmt::Display for Interrupted {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match caught_signal() {
            Some((_, name)) => write!(f, "interrupted by {name}; nothing was written"),
            None => f.write_str("interrupted; nothing was written"),
        }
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
        Command::Index(a) => index_cmd(a),
        // >>> mpi: `render`, `orbit` and `serve` under mpirun or srun (brickcast-mpi) >>>
        #[cfg(feature = "mpi")]
        Command::Render(a) if brickcast_mpi::launched() && !a.print_request => {
            render_mpi::render_mpi_cmd(*a)
        }
        #[cfg(feature = "mpi")]
        Command::Orbit(a) if brickcast_mpi::launched() => orbit_mpi::orbit_mpi_cmd(*a),
        #[cfg(feature = "mpi")]
        Command::Serve(a) if brickcast_mpi::launched() => serve_mpi::serve_mpi_cmd(a),
        // <<< mpi <<<
        Command::Render(a) => render_cmd(*a),
        Command::Orbit(a) => orbit_cmd(*a),
        Command::Generate(a) => generate(a),
        Command::Export(a) => export_cmd(a),
        #[cfg(feature = "bench")]
        Command::Bench(BenchCommand::Kernel(a)) => bench_kernel_cmd(a),
        #[cfg(feature = "bench")]
        Command::Bench(BenchCommand::E2e(a)) => bench_e2e_cmd(a),
        #[cfg(feature = "bench")]
        Command::Bench(BenchCommand::Paper(a)) => bench_paper_cmd(a),
        #[cfg(feature = "bench")]
        Command::Bench(BenchCommand::Session(a)) => bench_session_cmd(a),
        #[cfg(feature = "bench")]
        Command::Bench(BenchCommand::Io(a)) => bench_io_cmd(a),
        #[cfg(feature = "bench")]
        Command::Bench(BenchCommand::InPlace(a)) => bench_in_place_cmd(a),
        #[cfg(not(feature = "bench"))]
        Command::Bench(_) => bail!(
            "this brickcast was built without the benchmarks: build it with `cargo build \
             --release --features bench` (the shipped binary leaves out the benchmarks and the \
             paper's ablation kernels)"
        ),
        Command::Serve(a) => serve_cmd(a),
    }
}

#[cfg(feature = "bench")]
mod bench;
mod convert_channels;
mod demo;
pub(crate) mod options;
mod orbit;
#[cfg(feature = "mpi")]
mod orbit_mpi;
mod progress;
mod render;
#[cfg(feature = "mpi")]
mod render_mpi;
mod serve;
#[cfg(feature = "mpi")]
mod serve_mpi;
mod store;

#[cfg(feature = "bench")]
use self::bench::*;
use self::demo::*;
use self::options::*;
use self::orbit::*;
use self::progress::*;
use self::render::*;
use self::serve::*;
use self::store::*;
