//! The request layer seen from the command line: flags to `FrameSpec`, input and I/O
//! options, the mapping decision, and the renderer a subcommand opens.

use super::*;

pub(super) fn raw_options(a: &RawArgs) -> InputOptions {
    InputOptions {
        raw: RawOptions {
            dims: a.dims.map(|d| d.0),
            voxel_type: a.dtype,
            spacing: a.spacing.map(|s| s.0),
            byte_order: a.byte_order,
        },
        zarr_level: a.zarr_level,
        channel: a.channel,
        channels: a.channels.as_ref().map(|c| match c {
            ChannelsArg::All => brickcast_formats::Channels::All,
            ChannelsArg::List(l) => brickcast_formats::Channels::These(l.clone()),
        }),
        time: a.time,
        series: a.series.clone(),
    }
}

/// The I/O options of `a` for a store at `input` rendered under `budget` (bytes of bricks).
pub(super) fn io_options(a: &IoArgs, input: &Path, budget: Option<u64>) -> IoOptions {
    IoOptions {
        cold: a.cold,
        direct: a.direct,
        throttle: a.io_throttle.map(|b| b.0),
        latency: a.io_latency.map(|l| l.0),
        mmap: mmap_choice(
            !a.no_mmap,
            budget,
            std::slice::from_ref(&input.to_path_buf()),
        ),
    }
}

/// The mapping of the store files `paths` rendered under `budget` when mapping is `wanted`
/// (`render` and `orbit` unless `--no-mmap`; `serve` only with `--mmap`): the request layer
/// decides ([`brickcast_request::mmap_wanted`]), the CLI makes the promise mapping needs.
pub(super) fn mmap_choice(wanted: bool, budget: Option<u64>, paths: &[PathBuf]) -> MmapChoice {
    let paths: Vec<&Path> = paths.iter().map(PathBuf::as_path).collect();
    if brickcast_request::mmap_wanted(wanted, budget, &paths) {
        mmap_auto()
    } else {
        MmapChoice::never()
    }
}

/// Mapping store files for rendering (bricks read in place from the page cache).
pub(super) fn mmap_auto() -> MmapChoice {
    // SAFETY: brickcast never modifies or truncates a store in place: its store writers
    // (`convert`, `generate`, `demo`, all through `write_store_file`) write a temporary file
    // and rename it over the old one, which leaves a mapping of the old file intact. A store
    // changed in place by another program while brickcast renders it breaks this promise (the
    // user's responsibility, as with ripgrep's memory maps); `--no-mmap` reads with pread.
    unsafe { MmapChoice::auto() }
}

/// The frame a set of view arguments (and, for `render` and `orbit`, execution arguments)
/// asks for, in the request layer's terms: the CLI's flags map one to one onto
/// [`FrameSpec`]'s fields, and [`FrameSpec::build`] checks them as it checks Python's
/// keywords and the viewer's messages.
pub(crate) fn frame_spec(v: &ViewArgs, e: Option<&ExecArgs>) -> FrameSpec {
    let defaults = FrameSpec::default();
    let (mode, prefetch, group, skip_empty, skip_occluded) = match e {
        Some(e) => (e.mode, e.prefetch, e.group, !e.no_skip, !e.no_occlusion),
        None => (
            defaults.mode,
            defaults.prefetch,
            defaults.group,
            defaults.skip_empty,
            defaults.skip_occluded,
        ),
    };
    FrameSpec {
        view: v.view.0,
        up: v.up.0,
        size: [v.size.width, v.size.height],
        step: v.step,
        zoom: v.zoom,
        focus: v.focus.map(|f| f.0),
        azimuth: v.azimuth,
        elevation: v.elevation,
        crop: v.crop.map(|c| c.0),
        perspective: v.perspective,
        tf: TransferSpec::Name(v.tf.clone()),
        tf_range: v.tf_range,
        opacity: 1.0,
        compositing: match v.compositing {
            CompositingArg::Ea => CompositingSpec::Ea,
            CompositingArg::Mip => CompositingSpec::Mip,
            CompositingArg::Minip => CompositingSpec::Minip,
            CompositingArg::Average => CompositingSpec::Average,
            CompositingArg::AttenuatedMip => CompositingSpec::AttenuatedMip,
            CompositingArg::Additive => CompositingSpec::Additive,
            CompositingArg::Iso => CompositingSpec::Iso,
        },
        attenuation: v.attenuation,
        iso_threshold: v.iso_threshold,
        shading: v.shading,
        shading_params: v
            .shading_params
            .map(|p| [p.0.ka, p.0.kd, p.0.ks, p.0.shininess]),
        background: v.background.map(|b| b.0),
        level: v.level,
        lod: v.lod.map(|l| l.0),
        mode,
        prefetch,
        group,
        kernel: v.kernel,
        skip_empty,
        skip_occluded,
        channels: crate::args::channel_specs(&v.channel_tf),
    }
}

/// Builds the frame of [`frame_spec`], its errors spelled with the CLI's flags.
pub(super) fn frame_request(v: &ViewArgs, e: &ExecArgs) -> Result<FrameRequest> {
    frame_spec(v, Some(e))
        .build()
        .map_err(|err| anyhow::anyhow!(err.spelled(Param::flag)))
}

/// Opens `input` (a store, or a volume bricked in memory with `e.brick`, and the halo `frame`'s
/// shading needs) and a renderer on it with `e`'s session options.
pub(super) fn open_renderer(
    input: &Path,
    raw: &RawArgs,
    e: &ExecArgs,
    io: &IoArgs,
    frame: &FrameRequest,
) -> Result<Renderer<Box<dyn brickcast_store::Storage>>> {
    let memory = e.memory.map(|m| m.0);
    let session = SessionOptions {
        memory,
        threads: e.threads,
        readers: e
            .readers
            .unwrap_or_else(|| brickcast_exec::default_readers(input)),
        supersede: false,
    };
    let (store, residency) = brickcast_request::open_input(
        input,
        &raw_options(raw),
        WriteOptions {
            brick: e.brick,
            // Shading needs a wider halo; a volume bricked here gets it.
            halo: if frame.shading.is_some() {
                MIN_SHADING_HALO
            } else {
                DEFAULT_HALO
            },
            ..WriteOptions::default()
        },
        &io_options(io, input, memory),
    )?;
    if let Some(r) = residency {
        note!("cold: page cache for {}: {r}", input.display());
    }
    print_source_notes(&store);
    Ok(Renderer::new(store, session)?)
}

/// Gives `frame` (built from `v`) the automatic range of `renderer`'s store when `v` leaves
/// the range to the store (no `--tf-range` and no `range` line in the transfer file, or
/// `--tf-range auto`): the request layer's [`brickcast_request::FrameSpec::build_for`].
pub(super) fn resolve_range<S: brickcast_store::Storage>(
    v: &ViewArgs,
    e: &ExecArgs,
    frame: &mut FrameRequest,
    renderer: &Renderer<S>,
    input: &Path,
    raw: &RawArgs,
) -> Result<()> {
    let spec = frame_spec(v, Some(e));
    let origin = spec
        .range_origin()
        .map_err(|err| anyhow::anyhow!(err.spelled(Param::flag)))?;
    if origin == brickcast_request::RangeOrigin::Auto {
        let hints = brickcast_request::range_hints(input, &raw_options(raw));
        let defaults = brickcast_request::StoreDefaults::of(renderer.store(), &hints)?;
        let [lo, hi] = defaults.tf_range();
        frame.range = Some(brickcast_render::ValueRange { lo, hi });
    }
    Ok(())
}

/// Prints what opening an image in place noted (an index ignored, a guessed value range).
pub(super) fn print_source_notes<S: brickcast_store::Storage>(store: &brickcast_store::Store<S>) {
    if let Some(src) = store.source() {
        for n in src.notes() {
            note!("note: {n}");
        }
    }
}

/// The input options of the OME-Zarr selection flags.
pub(super) fn image_options(a: &ImageArgs) -> InputOptions {
    InputOptions {
        zarr_level: a.zarr_level,
        channel: a.channel,
        time: a.time,
        ..InputOptions::default()
    }
}

/// Opens a store (file or URL) or an OME-Zarr image in place, for `info`.
pub(super) fn open_store_or_image(
    path: &Path,
    image: &ImageArgs,
) -> Result<brickcast_exec::AnyStore> {
    if brickcast_request::is_in_place(path) {
        let store = brickcast_request::open_zarr_in_place(
            path,
            &image_options(image),
            WriteOptions::default(),
            &IoOptions::default(),
        )?;
        print_source_notes(&store);
        return Ok(store);
    }
    Ok(brickcast_request::open_store_only(path)?)
}
