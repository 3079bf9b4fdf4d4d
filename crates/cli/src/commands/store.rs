//! `convert`, `export`, `info` and `generate`: making and inspecting stores.

use super::*;

pub(super) fn convert(a: ConvertArgs) -> Result<()> {
    check_output(&a.output, "store")?;
    let raw = raw_options(&a.raw);
    let (mut src, notes) = brickcast_formats::open_noted(&a.input, &raw)?;
    for n in notes {
        note!("note: {n}");
    }
    let opts = WriteOptions {
        brick: a.brick,
        halo: a.halo,
        levels: a.levels,
        compression: a.compression,
    };
    let m = src.meta().clone();
    let levels = opts
        .levels
        .resolve(m.dims, opts.brick)
        .map_err(|e| anyhow!("{}: {e}", a.input.display()))?
        + 1;
    let bound = memory_bound(m.dims, m.voxel_type.size(), opts);
    note!(
        "converting {} ({}x{}x{} {}, spacing {},{},{}) with {}³ bricks, {levels} level{}; memory \
         bound {:.1} MiB",
        a.input.display(),
        m.dims[0],
        m.dims[1],
        m.dims[2],
        m.voxel_type,
        num(m.spacing[0]),
        num(m.spacing[1]),
        num(m.spacing[2]),
        a.brick,
        if levels == 1 { "" } else { "s" },
        bound as f64 / (1u64 << 20) as f64
    );
    let t = Instant::now();
    let s = write_with_progress(&a.output, &mut src, opts, "converting")?;
    outln!(
        "wrote {} ({} bricks, {} bytes) in {:.2} s",
        a.output.display(),
        s.header.brick_count,
        s.file_bytes,
        t.elapsed().as_secs_f64()
    );
    compression_note(&opts, &s)?;
    Ok(())
}

/// Opens a store file, or a store on an HTTP server (`http://HOST:PORT/path/store.bcs`).
pub(super) fn open_store(path: &Path) -> Result<Store<Box<dyn brickcast_store::Storage>>> {
    Ok(brickcast_request::open_store_only(path)?)
}

pub(super) fn export_cmd(a: ExportArgs) -> Result<()> {
    use brickcast_formats::export::{export_store, ExportError, ExportOptions};
    let store = open_store(&a.store)?;
    let opts = ExportOptions {
        codec: a.compression,
        chunk: a.chunk,
    };
    let pb = ProgressBar::new(0);
    pb.set_style(
        ProgressStyle::with_template("{msg} [{bar:40}] {pos}/{len} chunks ({eta} left)")
            .expect("valid template")
            .progress_chars("=> "),
    );
    pb.set_message("exporting");
    let cancel = cancel_flag();
    let t = Instant::now();
    let r = export_store(
        &store,
        &a.output,
        opts,
        &mut |done, total| {
            pb.set_length(total);
            pb.set_position(done);
        },
        &cancel,
    );
    pb.finish_and_clear();
    let s = match r {
        Err(ExportError::Interrupted) => return Err(Interrupted.into()),
        Err(e) => return Err(e.into()),
        Ok(s) => s,
    };
    outln!(
        "wrote {} (OME-Zarr 0.5, {} level{}, {}³ chunks, {}) in {:.2} s",
        a.output.display(),
        s.levels,
        if s.levels == 1 { "" } else { "s" },
        s.chunk,
        a.compression,
        t.elapsed().as_secs_f64()
    );
    Ok(())
}

pub(super) fn info(a: InfoArgs) -> Result<()> {
    let store = open_store(&a.store)?;
    let h = store.header();
    let g = store.grid();
    // The request layer's summary: `--json` prints it (the keys of Python's `Renderer.info`),
    // the text below is its counts in words.
    let summary = brickcast_request::StoreSummary::of(&store)?;
    if a.json {
        outln!("{}", serde_json::to_string_pretty(&summary.to_json())?);
        return Ok(());
    }
    let voxel_bytes = g.voxel_count() * h.voxel_type.size() as u64;
    outln!("store          {}", a.store.display());
    outln!("format         brickcast v{}", h.version);
    outln!(
        "dims           {} x {} x {}",
        h.dims[0],
        h.dims[1],
        h.dims[2]
    );
    outln!("voxel type     {}", h.voxel_type);
    let v3 = |v: [f64; 3]| format!("{}, {}, {}", num(v[0]), num(v[1]), num(v[2]));
    outln!("spacing        {}", v3(h.spacing));
    outln!("origin         {}", v3(h.origin));
    outln!(
        "value range    [{}, {}]",
        num(h.value_min),
        num(h.value_max)
    );
    outln!(
        "brick size     {}³ core + halo {} ({}³ stored)",
        h.brick,
        h.halo,
        h.brick + 2 * h.halo
    );
    outln!(
        "brick grid     {} x {} x {}",
        g.counts[0],
        g.counts[1],
        g.counts[2]
    );
    outln!("bricks         {}", g.brick_count());
    outln!(
        "constant       {} ({:.1} %)",
        summary.constant_bricks,
        100.0 * summary.constant_fraction
    );
    outln!(
        "codec          {} (brick data {} bytes, {} decoded: {:.2}x)",
        summary
            .codecs
            .iter()
            .map(|(c, n)| format!("{c} {n}"))
            .collect::<Vec<_>>()
            .join(", "),
        store.file_header().data_bytes,
        summary.decoded_bytes,
        summary.compression_ratio
    );
    outln!(
        "levels         {} ({} bricks in all)",
        store.level_count(),
        store.file_header().brick_count
    );
    for l in store.levels() {
        outln!(
            "  level {:<6} {} x {} x {}, spacing {}: {} brick{}, {} bytes",
            l.level,
            l.dims[0],
            l.dims[1],
            l.dims[2],
            v3(l.spacing),
            l.brick_count,
            if l.brick_count == 1 { "" } else { "s" },
            l.bytes
        );
    }
    outln!(
        "file size      {} bytes ({:.2}x the {} voxel bytes)",
        store.file_size(),
        store.file_size() as f64 / voxel_bytes as f64,
        voxel_bytes
    );
    Ok(())
}

pub(super) fn generate(a: GenerateArgs) -> Result<()> {
    check_output(&a.output, "store")?;
    let mut src = Phantom::new(a.dims.0, a.dtype, a.seed);
    let opts = WriteOptions {
        brick: a.brick,
        levels: a.levels,
        compression: a.compression,
        ..WriteOptions::default()
    };
    opts.levels
        .resolve(a.dims.0, opts.brick)
        .map_err(|e| anyhow!("{}: {e}", a.output.display()))?;
    let t = Instant::now();
    let s = write_with_progress(&a.output, &mut src, opts, "generating")?;
    outln!(
        "wrote {} ({} bricks, {} bytes) in {:.2} s",
        a.output.display(),
        s.header.brick_count,
        s.file_bytes,
        t.elapsed().as_secs_f64()
    );
    compression_note(&opts, &s)?;
    Ok(())
}
