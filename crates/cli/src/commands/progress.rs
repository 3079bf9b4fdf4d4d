//! Progress bars, Ctrl-C (and SIGTERM, SIGHUP), and store writing with both.

use super::*;

/// A progress bar on a terminal, nothing when stderr is piped.
pub(super) fn progress_bar(total: u64, what: &str) -> ProgressBar {
    let pb = ProgressBar::new(total);
    pb.set_style(
        ProgressStyle::with_template("{msg} [{bar:40}] {pos}/{len} slices ({eta} left)")
            .expect("valid template")
            .progress_chars("=> "),
    );
    pb.set_message(what.to_string());
    pb
}

/// The signals that interrupt a command as Ctrl-C does: SIGINT (Ctrl-C), SIGTERM (what `kill`,
/// `timeout`, systemd and `docker stop` send) and SIGHUP (the terminal went away). Each stops
/// the command at its next check, its temporary outputs are removed, and `main` exits with
/// 128 + the signal's number.
const INTERRUPTS: [i32; 3] = [
    signal_hook::consts::SIGINT,
    signal_hook::consts::SIGTERM,
    signal_hook::consts::SIGHUP,
];

/// The number of the last interrupting signal caught; 0 before any. Stored by the signal
/// handler itself, before it sets the flag.
static CAUGHT: std::sync::atomic::AtomicUsize = std::sync::atomic::AtomicUsize::new(0);

/// What an interrupting signal sets: a flag (for conversions, exports and benchmarks) and a
/// cancel token (for renders), installed once per process; later calls share them. The flag
/// (and [`CAUGHT`]) are set in the signal handler, so that a command that checks the flag
/// after the handler ran sees it; the token, which takes a lock, is cancelled by a thread of
/// its own, named `signals` and started last: once it exists every handler is in place (what
/// the interrupt tests wait for).
pub(super) fn ctrl_c() -> &'static (Arc<AtomicBool>, CancelToken) {
    static ON_SIGNAL: std::sync::OnceLock<(Arc<AtomicBool>, CancelToken)> =
        std::sync::OnceLock::new();
    ON_SIGNAL.get_or_init(|| {
        let flag = Arc::new(AtomicBool::new(false));
        let token = CancelToken::new();
        // Registration fails only for forbidden signals or without resources: the command
        // then runs without (as it would without a terminal).
        for sig in INTERRUPTS {
            let _ = signal_hook::flag::register_usize(sig, &CAUGHT, sig as usize);
            let _ = signal_hook::flag::register(sig, flag.clone());
        }
        if let Ok(mut signals) = signal_hook::iterator::Signals::new(INTERRUPTS) {
            let t = token.clone();
            let _ = std::thread::Builder::new()
                .name("signals".into())
                .spawn(move || {
                    for _ in signals.forever() {
                        t.cancel();
                    }
                });
        }
        (flag, token)
    })
}

/// The interrupting signal caught last, by number and name (`None` before any).
pub(super) fn caught_signal() -> Option<(i32, &'static str)> {
    let n = CAUGHT.load(Ordering::SeqCst) as i32;
    let name = match n {
        signal_hook::consts::SIGINT => "SIGINT",
        signal_hook::consts::SIGTERM => "SIGTERM",
        signal_hook::consts::SIGHUP => "SIGHUP",
        _ => return None,
    };
    Some((n, name))
}

/// Set by an interrupting signal.
pub(super) fn cancel_flag() -> Arc<AtomicBool> {
    ctrl_c().0.clone()
}

pub(super) fn write_with_progress(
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
pub(super) fn compression_note(
    opts: &WriteOptions,
    s: &brickcast_store::WriteSummary,
) -> Result<()> {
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
