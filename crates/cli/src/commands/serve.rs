//! `serve`: the browser viewer.

use super::*;

/// `brickcast serve`: the browser viewer (docs/viewer.md) until Ctrl-C.
pub(super) fn serve_cmd(a: ServeArgs) -> Result<()> {
    run_server(serve_options(a))
}

/// The server's options from the command line (warning when it listens beyond loopback).
pub(super) fn serve_options(a: ServeArgs) -> brickcast_server::ServeOptions {
    if !a.bind.is_loopback() {
        note!(
            "warning: listening on {}: other machines can reach the viewer (anyone with the \
             token can render the stores served)",
            a.bind
        );
    }
    brickcast_server::ServeOptions {
        // A server outlives changes to its files: map only when asked (see `--mmap`).
        mmap: mmap_choice(a.mmap, Some(a.memory.0), &a.stores),
        stores: a.stores,
        image: image_options(&a.image),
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
    }
}

/// Runs the server until Ctrl-C (SIGTERM, SIGHUP), printing its URL once it listens.
pub(super) fn run_server(opts: brickcast_server::ServeOptions) -> Result<()> {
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
