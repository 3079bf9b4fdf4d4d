//! `demo`: the embedded default — a phantom written as a store and rendered from disk.

use super::*;

/// The demo's transfer function (the file format of `--tf FILE`).
pub(super) const DEMO_TF: &str = "range 0 255
0.00 0.00  0
0.12 0.00  0.2
0.20 0.012 0.45
0.26 0.015 0.5
0.30 0.35  1.0
0.36 0.35  1.0
0.45 0.00  0.8
0.85 0.00  0.8
1.00 0.05  0.9
";

pub(super) fn demo(a: DemoArgs) -> Result<()> {
    if !(8..=1024).contains(&a.size) {
        bail!(
            "--size {}: the demo phantom must be 8..=1024 voxels per axis",
            a.size
        );
    }
    let dir = a
        .dir
        .unwrap_or_else(|| std::env::temp_dir().join("brickcast-demo"));
    std::fs::create_dir_all(&dir).with_context(|| format!("{}: cannot create", dir.display()))?;
    let store_path = dir.join("phantom.bcs");
    let png = dir.join("phantom.png");
    let n = a.size;
    outln!("generating a {n}³ u8 Shepp–Logan head phantom with noise ...");
    let t = Instant::now();
    let mut src = Phantom::new([n; 3], VoxelType::U8, 1);
    let s = write_with_progress(&store_path, &mut src, WriteOptions::default(), "generating")?;
    outln!(
        "wrote store {} ({} bricks, {:.1} MiB) in {:.2} s",
        store_path.display(),
        s.header.brick_count,
        s.file_bytes as f64 / (1u64 << 20) as f64,
        t.elapsed().as_secs_f64()
    );
    // A faint skull and brain, with the denser internal features opaque.
    let frame = FrameSpec {
        view: [1.0, 0.6, 0.8],
        tf: TransferSpec::Text(DEMO_TF.into()),
        ..FrameSpec::default()
    }
    .build()
    .map_err(|err| anyhow!(err.spelled(Param::flag)))?;
    let started = Instant::now();
    let store = Store::open(&store_path)?;
    let session = SessionOptions {
        threads: a.threads,
        ..SessionOptions::default()
    };
    let renderer = Renderer::new(store, session)?;
    let (image, stats) = match renderer.render_from(&frame, &ctrl_c().1, started) {
        Err(ExecError::Interrupted) => return Err(Interrupted.into()),
        r => r?,
    };
    image.write_png(&png)?;
    outln!("rendered from disk (view 1,0.6,0.8, data-driven, grey transfer function):");
    out!("{}", stats.table());
    outln!("image: {}", png.display());
    Ok(())
}
