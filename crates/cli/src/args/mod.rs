//! Command-line syntax: the options, and the typed values clap parses them into. Every value
//! parser's error says what is wrong in brickcast's own words, without the option or the value
//! (`main` prefixes both, so that a bad option is one line: `--size `0x9`: `0` is not a
//! positive integer`).

mod bench;
mod channels;
mod render;
mod serve;
mod store;
#[cfg(test)]
mod tests;
mod values;
mod view;

pub use bench::*;
pub use channels::*;
pub use render::*;
pub use serve::*;
pub use store::*;
pub use values::*;
pub use view::*;

use clap::{Parser, Subcommand};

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
    /// Print a store's header, brick count, levels, file size and constant-brick fraction
    /// (of an OME-Zarr image read in place: its levels and whether it has an index).
    Info(InfoArgs),
    /// Compute the sidecar index of an OME-Zarr image (every brick's value range at every
    /// level) so that renders in place skip transparent bricks and default to the data's
    /// value range.
    ///
    /// One streaming pass over the image's chunks with a progress bar, in bounded memory;
    /// the index (a small file, docs/format.md § Sidecar index) is written beside the image,
    /// never inside it, and renders find and check it by themselves.
    Index(IndexArgs),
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
    /// Serve a browser viewer of one or more stores or OME-Zarr images (read in place): drag to turn, wheel to zoom, window the
    /// transfer function; frames stream from one long-lived renderer per store.
    ///
    /// Prints the URL to open, which carries a random token that every request must present
    /// (docs/viewer.md: protocol and security). Listens on 127.0.0.1 unless --bind names
    /// another address. Ctrl-C stops it cleanly.
    Serve(ServeArgs),
}
