//! Progress bars, Ctrl-C, and store writing with both.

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

/// What Ctrl-C sets: a flag (for conversions and benchmarks) and a cancel token (for
/// renders), installed once per process; later calls share them.
pub(super) fn ctrl_c() -> &'static (Arc<AtomicBool>, CancelToken) {
    static ON_CTRL_C: std::sync::OnceLock<(Arc<AtomicBool>, CancelToken)> =
        std::sync::OnceLock::new();
    ON_CTRL_C.get_or_init(|| {
        let flag = Arc::new(AtomicBool::new(false));
        let token = CancelToken::new();
        let (f, t) = (flag.clone(), token.clone());
        let _ = ctrlc::set_handler(move || {
            f.store(true, Ordering::SeqCst);
            t.cancel();
        });
        (flag, token)
    })
}

/// Set on Ctrl-C.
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
