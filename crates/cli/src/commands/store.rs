//! `convert`, `export`, `info` and `generate`: making and inspecting stores.

use super::*;

pub(super) fn convert(a: ConvertArgs) -> Result<()> {
    check_output(&a.output, "store")?;
    if super::convert_channels::wants_channels(&a) {
        return super::convert_channels::convert_channels(&a);
    }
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
    if store.channels() > 1 {
        bail!(
            "{}: a store of {} channels; export writes stores of one channel only",
            a.store.display(),
            store.channels()
        );
    }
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
    let store = open_store_or_image(&a.store, &a.image)?;
    let h = store.header();
    let g = store.grid();
    // The request layer's summary: `--json` prints it (the keys of Python's `Renderer.info`),
    // the text below is its counts in words.
    let summary = brickcast_request::StoreSummary::of(&store)?;
    if a.json {
        outln!("{}", serde_json::to_string_pretty(&summary.to_json())?);
        return Ok(());
    }
    let hints = brickcast_request::range_hints(&a.store, &image_options(&a.image));
    // The histogram reads bricks: a corrupt one is reported there, after what the header and
    // index say (opening checks those only).
    let defaults = brickcast_request::StoreDefaults::of(&store, &hints);
    if store.source().is_some() {
        info_in_place(&a.store, &store)?;
        return print_defaults(&defaults);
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
    if store.channels() > 1 {
        outln!("channels       {}", store.channels());
        for c in 0..store.channels() {
            let (lo, hi) = store.channel_range(c);
            outln!("  channel {c:<4} [{}, {}]", num(lo), num(hi));
        }
    }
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
    print_defaults(&defaults)
}

/// `info`'s histogram and automatic range: a bar chart (log scale, 32 rows of 4 display bins,
/// `*` on the rows inside the automatic range) when standard output is a terminal, else one
/// line of the 128 counts.
fn print_defaults(
    d: &Result<brickcast_request::StoreDefaults, brickcast_store::StoreError>,
) -> Result<()> {
    use std::io::IsTerminal;
    let d = match d {
        Ok(d) => d,
        Err(e) => {
            outln!("histogram      cannot be read: {e}");
            return Ok(());
        }
    };
    let h = &d.histogram;
    let [lo, hi] = h.range;
    let sampled = if h.bricks_read < h.bricks {
        format!(", {} of its {} bricks", h.bricks_read, h.bricks)
    } else {
        String::new()
    };
    outln!(
        "histogram      level {}{sampled}: {} voxels in {} bins over [{}, {}]",
        h.level,
        h.total(),
        h.display.len(),
        num(lo),
        num(hi)
    );
    if std::io::stdout().is_terminal() {
        let rows: Vec<u64> = h.display.chunks(4).map(|c| c.iter().sum()).collect();
        let top = rows.iter().copied().max().unwrap_or(0) as f64;
        let width = (hi - lo) / rows.len() as f64;
        let [alo, ahi] = d.auto.range;
        for (i, &c) in rows.iter().enumerate() {
            let (a, b) = (lo + i as f64 * width, lo + (i + 1) as f64 * width);
            let bar = if top > 0.0 {
                ((c as f64).ln_1p() / top.ln_1p() * 40.0).round() as usize
            } else {
                0
            };
            let inside = if b > alo && a < ahi { '*' } else { ' ' };
            outln!(
                "  {:>10} {inside} {:<40} {c}",
                format!("{:.0}", a),
                "#".repeat(bar)
            );
        }
    } else {
        outln!(
            "histogram bins {}",
            h.display
                .iter()
                .map(|c| c.to_string())
                .collect::<Vec<_>>()
                .join(" ")
        );
    }
    outln!(
        "tf range auto  [{}, {}] (preset {}; {:.1} ms)",
        num(d.auto.range[0]),
        num(d.auto.range[1]),
        d.auto.preset,
        d.elapsed.as_secs_f64() * 1e3
    );
    outln!("  because      {}", d.auto.reason);
    outln!(
        "tf range full  [{}, {}] (--tf-range full)",
        num(lo),
        num(hi)
    );
    Ok(())
}

/// `info` of an OME-Zarr image read in place: what the renderer sees of it.
fn info_in_place(path: &Path, store: &brickcast_exec::AnyStore) -> Result<()> {
    let h = store.header();
    let v3 = |v: [f64; 3]| format!("{}, {}, {}", num(v[0]), num(v[1]), num(v[2]));
    let indexed = store.index().iter().all(|e| e.max.is_finite());
    outln!("image          {}", path.display());
    outln!("format         OME-Zarr, read in place");
    outln!(
        "dims           {} x {} x {}",
        h.dims[0],
        h.dims[1],
        h.dims[2]
    );
    outln!("voxel type     {}", h.voxel_type);
    outln!("spacing        {}", v3(h.spacing));
    outln!("origin         {}", v3(h.origin));
    outln!(
        "value range    [{}, {}]{}",
        num(h.value_min),
        num(h.value_max),
        if indexed {
            ""
        } else {
            " (no index: see the note)"
        }
    );
    outln!(
        "brick size     {}³ core + halo {} (assembled from the chunks)",
        h.brick,
        h.halo
    );
    outln!(
        "index          {}",
        if indexed {
            "present: every brick's value range is known"
        } else {
            "none: bricks are not skipped as transparent until read (brickcast index IMAGE)"
        }
    );
    outln!(
        "levels         {} (the image's own datasets)",
        store.level_count()
    );
    for l in store.levels() {
        outln!(
            "  level {:<6} {} x {} x {}, spacing {}, voxel 0 at {}: {} brick{}",
            l.level,
            l.dims[0],
            l.dims[1],
            l.dims[2],
            v3(l.spacing),
            v3(l.offset),
            l.brick_count,
            if l.brick_count == 1 { "" } else { "s" },
        );
    }
    Ok(())
}

/// `brickcast index`: the sidecar index of an OME-Zarr image, with a progress bar.
pub(super) fn index_cmd(a: IndexArgs) -> Result<()> {
    let image = image_options(&a.image_args);
    let opts = brickcast_formats::OpenOptions {
        brick: a.brick,
        halo: brickcast_request::in_place_halo(brickcast_store::DEFAULT_HALO),
        first_level: image.zarr_level,
        channel: image.channel,
        time: image.time,
        no_index: true,
        ..brickcast_formats::OpenOptions::default()
    };
    if !brickcast_request::is_in_place(&a.image) {
        bail!(
            "{}: not an OME-Zarr image or Zarr array (index applies to images read in place; a \
             store file has its index inside)",
            a.image.display()
        );
    }
    if let Some(out) = &a.output {
        check_output(out, "index")?;
    }
    let in_place = |e: brickcast_formats::InPlaceError| match e {
        brickcast_formats::InPlaceError::Interrupted => anyhow!(Interrupted),
        e => anyhow!(e),
    };
    let total = brickcast_formats::index_bricks(&a.image, &opts).map_err(in_place)?;
    let bar = progress_bar(total, "indexing");
    let cancel = ctrl_c().0.clone();
    let t = Instant::now();
    let report = brickcast_formats::build_index(
        &a.image,
        &opts,
        a.output.as_deref(),
        a.memory.0,
        &cancel,
        &mut |n| bar.inc(n),
    )
    .map_err(in_place);
    bar.finish_and_clear();
    let report = report?;
    outln!(
        "wrote {} ({} bricks in {} level{}, {} bytes; value range [{}, {}]) in {:.2} s, {} bytes \
         fetched",
        report.path.display(),
        report.bricks,
        report.levels,
        if report.levels == 1 { "" } else { "s" },
        report.bytes,
        num(report.value_range[0]),
        num(report.value_range[1]),
        t.elapsed().as_secs_f64(),
        report.fetched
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
