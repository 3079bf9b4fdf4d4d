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
    let constant = store.constant_bricks();
    let frac = constant as f64 / g.brick_count() as f64;
    // Codecs over every level: bricks per codec, and decoded bytes over stored bytes.
    let mut codecs = [0u64; 3];
    let mut decoded = 0u64;
    for l in 0..store.level_count() {
        let v = store.level(l)?;
        for (n, c) in codecs.iter_mut().zip(v.codec_counts()) {
            *n += c;
        }
        decoded += v.decoded_sizes().iter().sum::<u64>();
    }
    let stored = store.file_header().data_bytes;
    let ratio = decoded as f64 / stored.max(1) as f64;
    let codec_list: Vec<(&str, u64)> = codecs
        .iter()
        .enumerate()
        .filter(|(_, &n)| n > 0)
        .map(|(c, &n)| (brickcast_store::codec_name(c as u8), n))
        .collect();
    if a.json {
        // The request layer's summary: the keys of Python's `Renderer.info` too.
        let v = brickcast_request::StoreSummary::of(&store)?.to_json();
        outln!("{}", serde_json::to_string_pretty(&v)?);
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
    outln!("constant       {} ({:.1} %)", constant, 100.0 * frac);
    outln!(
        "codec          {} (brick data {} bytes, {} decoded: {:.2}x)",
        codec_list
            .iter()
            .map(|(c, n)| format!("{c} {n}"))
            .collect::<Vec<_>>()
            .join(", "),
        stored,
        decoded,
        ratio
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
