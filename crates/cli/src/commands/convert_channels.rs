//! `brickcast convert` of several channels into one store (`docs/format.md` § Channels): the
//! channels of an input with a channel axis (OME-Zarr, OME-TIFF, ImageJ hyperstack) chosen with
//! `--channels all|C,C,…`, or several single-channel files, one channel each (`--channels`
//! then picks among them, in the order given).

use brickcast_store::{
    memory_bound_channels, write_store_file_channels, VolumeSource, MAX_CHANNELS,
};

use super::*;

/// Whether `a` asks for several channels (more than one input, or `--channels`).
pub(super) fn wants_channels(a: &ConvertArgs) -> bool {
    !a.more_inputs.is_empty() || a.raw.channels.is_some()
}

/// Opens every channel `a` asks for, each a source of one channel.
fn open_channels(a: &ConvertArgs) -> Result<Vec<Box<dyn VolumeSource + Send>>> {
    let base = raw_options(&a.raw);
    let open = |path: &Path, channel: Option<u64>| {
        let opts = InputOptions {
            channel,
            ..base.clone()
        };
        brickcast_formats::open_noted(path, &opts).map(|(src, notes)| {
            for n in notes {
                note!("note: {n}");
            }
            src
        })
    };
    if !a.more_inputs.is_empty() {
        if a.raw.channel.is_some() {
            bail!(
                "--channel picks a channel of one input; with several inputs each is one channel"
            );
        }
        let files: Vec<&PathBuf> = std::iter::once(&a.input).chain(&a.more_inputs).collect();
        let picked: Vec<usize> = match &a.raw.channels {
            None | Some(ChannelsArg::All) => (0..files.len()).collect(),
            Some(ChannelsArg::List(l)) => l
                .iter()
                .map(|&c| {
                    usize::try_from(c)
                        .ok()
                        .filter(|&c| c < files.len())
                        .ok_or_else(|| {
                            anyhow!(
                                "--channels {c}: there are {} inputs (channels 0..={})",
                                files.len(),
                                files.len() - 1
                            )
                        })
                })
                .collect::<Result<_>>()?,
        };
        return picked
            .into_iter()
            .map(|c| open(files[c], None).map_err(|e| anyhow!("{e}")))
            .collect();
    }
    if a.raw.channel.is_some() {
        bail!("--channel and --channels exclude each other (--channels C picks one channel too)");
    }
    use brickcast_formats::InputKind;
    if !matches!(
        brickcast_formats::detect(&a.input),
        Some(InputKind::Zarr | InputKind::Tiff)
    ) {
        bail!(
            "{}: --channels needs an input with a channel axis (OME-Zarr, OME-TIFF, ImageJ \
             hyperstack) or several inputs, one channel each",
            a.input.display()
        );
    }
    match a.raw.channels.as_ref().expect("wants_channels") {
        ChannelsArg::List(l) => l
            .iter()
            .map(|&c| open(&a.input, Some(c)).map_err(|e| anyhow!("{e}")))
            .collect(),
        ChannelsArg::All => {
            // Channel 0, then 1, 2, … until the input says it has no such channel.
            let mut out = vec![open(&a.input, Some(0))?];
            for c in 1..=MAX_CHANNELS as u64 {
                match open(&a.input, Some(c)) {
                    Ok(src) if c < MAX_CHANNELS as u64 => out.push(src),
                    Ok(_) => bail!(
                        "{}: more than {MAX_CHANNELS} channels (a store holds at most \
                         {MAX_CHANNELS}): pick some with --channels C,C,…",
                        a.input.display()
                    ),
                    Err(e) if e.to_string().contains("channel") => break,
                    Err(e) => return Err(e.into()),
                }
            }
            Ok(out)
        }
    }
}

/// Converts the channels `a` asks for into one store.
pub(super) fn convert_channels(a: &ConvertArgs) -> Result<()> {
    let mut srcs = open_channels(a)?;
    let opts = WriteOptions {
        brick: a.brick,
        halo: a.halo,
        levels: a.levels,
        compression: a.compression,
    };
    let m = srcs[0].meta().clone();
    let n = srcs.len() as u32;
    let bound = memory_bound_channels(m.dims, m.voxel_type.size(), n, opts);
    note!(
        "converting {} channel{} of {} ({}x{}x{} {}) with {}³ bricks; memory bound {:.1} MiB",
        n,
        if n == 1 { "" } else { "s" },
        a.input.display(),
        m.dims[0],
        m.dims[1],
        m.dims[2],
        m.voxel_type,
        a.brick,
        bound as f64 / (1u64 << 20) as f64
    );
    let t = Instant::now();
    let nz = m.dims[2];
    let pb = progress_bar(nz, "converting");
    let cancel = cancel_flag();
    let mut refs: Vec<&mut dyn VolumeSource> = srcs
        .iter_mut()
        .map(|s| s.as_mut() as &mut dyn VolumeSource)
        .collect();
    let r = write_store_file_channels(
        &a.output,
        &mut refs,
        opts,
        &mut |done, _| pb.set_position(done),
        &cancel,
    );
    pb.finish_and_clear();
    let s = match r {
        Err(brickcast_store::WriteError::Interrupted) => return Err(Interrupted.into()),
        r => r?,
    };
    outln!(
        "wrote {} ({} channel{}, {} bricks, {} bytes) in {:.2} s",
        a.output.display(),
        n,
        if n == 1 { "" } else { "s" },
        s.header.brick_count,
        s.file_bytes,
        t.elapsed().as_secs_f64()
    );
    compression_note(&opts, &s)?;
    Ok(())
}
