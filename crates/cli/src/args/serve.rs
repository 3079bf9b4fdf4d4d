//! The arguments of `serve` (the browser viewer).

use std::path::PathBuf;

use clap::Args;

use super::values::*;

#[derive(Args, Debug)]
pub struct ServeArgs {
    /// Stores to serve (the page picks among them by their order here): store files or URLs,
    /// and OME-Zarr images (directories or URLs), read in place.
    #[arg(required = true, value_name = "STORE")]
    pub stores: Vec<PathBuf>,
    #[command(flatten)]
    pub image: super::store::ImageArgs,
    /// Address to listen on. Anything but a loopback address lets other machines reach the
    /// viewer (with the token): a warning is printed.
    #[arg(long, default_value = "127.0.0.1", value_name = "ADDR")]
    pub bind: std::net::IpAddr,
    /// Port to listen on (0: any free port; the URL printed names it).
    #[arg(long, default_value_t = 0, value_name = "P")]
    pub port: u16,
    /// Memory budget for the bricks of each store's renderer, e.g. 512MiB or 2GiB (KiB, MiB,
    /// GiB are powers of 1024; K/KB, M/MB, G/GB powers of 1000).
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
    /// Memory-map the stores (bricks read in place from the page cache) instead of reading
    /// them with pread. Off by default: a mapped store file that another program truncates or
    /// rewrites in place while the viewer runs can crash the server (SIGBUS), and bricks it has
    /// already cached are not read again. brickcast's own writers replace a store by renaming a
    /// new file over it, which is safe. Never mapped when a store file is larger than --memory.
    #[arg(long, overrides_with = "no_mmap")]
    pub mmap: bool,
    /// Read the stores with pread (the default; undoes an earlier --mmap).
    #[arg(long, overrides_with = "mmap")]
    pub no_mmap: bool,
}
