//! Opening what the user names: a store file, a store over HTTP, an OME-Zarr image (local or
//! over HTTP) read in place, or a volume file (NIfTI, NRRD, MetaImage, TIFF, DICOM, raw)
//! bricked in memory.

use std::path::Path;

use brickcast_exec::{open_store, AnyStore, ExecError, IoOptions};

use brickcast_store::{store_in_memory, CacheResidency, WriteOptions};

pub use brickcast_exec::HTTP_READERS;
pub use brickcast_formats::{is_in_place, Channels, InputOptions};

/// The reader threads to use for `input` when none are given: [`HTTP_READERS`] for a store
/// over HTTP, [`brickcast_exec::DEFAULT_READERS`] otherwise.
pub fn default_readers(input: &Path) -> usize {
    brickcast_exec::default_readers(input)
}

/// Opens `path`: a store (file or URL) with `io`, or a volume file read with `raw` and
/// bricked in memory with `write`. Returns the page-cache residency when `io.cold` evicted
/// the file.
pub fn open_input(
    path: &Path,
    raw: &InputOptions,
    write: WriteOptions,
    io: &IoOptions,
) -> Result<(AnyStore, Option<CacheResidency>), ExecError> {
    if brickcast_formats::is_in_place(path) {
        return Ok((open_zarr_in_place(path, raw, write, io)?, None));
    }
    if raw.channels.is_some() {
        return Err(ExecError::Invalid(format!(
            "{}: --channels renders several channels of an OME-Zarr image read in place; \
             convert other inputs with `brickcast convert --channels` (a store's channels are \
             its own)",
            path.display()
        )));
    }
    let url = path.to_str().is_some_and(brickcast_store::is_url);
    if !url && brickcast_formats::is_volume_input(path, raw) {
        if io.cold || io.direct {
            return Err(ExecError::Invalid(format!(
                "{}: --cold and --direct apply to store files; convert the volume first",
                path.display()
            )));
        }
        let mut src = brickcast_formats::open(path, raw)?;
        let store = store_in_memory(path, &mut src, write)?;
        let storage = store
            .into_storage()
            .expect("a store just opened has no other views");
        let storage: Box<dyn brickcast_store::Storage> =
            if io.throttle.is_some() || io.latency.is_some() {
                Box::new(
                    brickcast_store::ThrottledStorage::new(storage)
                        .with_params(io.throttle, io.latency),
                )
            } else {
                Box::new(storage)
            };
        return Ok((brickcast_store::Store::from_storage(storage)?, None));
    }
    open_store(path, io)
}

/// The halo of an image read in place: at least [`brickcast_exec::MIN_SHADING_HALO`], so that
/// one index serves shaded and unshaded frames alike (its bricks are assembled in memory, so
/// the wider halo costs memory, not storage).
pub fn in_place_halo(halo: u32) -> u32 {
    halo.max(brickcast_exec::MIN_SHADING_HALO)
}

/// Opens an OME-Zarr image or Zarr array (`path` local or a URL) in place with `write`'s
/// brick size and [`in_place_halo`], and `raw`'s level, channel, time and spacing.
pub fn open_zarr_in_place(
    path: &Path,
    raw: &InputOptions,
    write: WriteOptions,
    io: &IoOptions,
) -> Result<AnyStore, ExecError> {
    if io.cold || io.direct || io.throttle.is_some() || io.latency.is_some() {
        return Err(ExecError::Invalid(format!(
            "{}: --cold, --direct, --io-throttle and --io-latency apply to store files, not to              an image read in place",
            path.display()
        )));
    }
    let opts = brickcast_formats::OpenOptions {
        brick: write.brick,
        halo: in_place_halo(write.halo),
        first_level: raw.zarr_level,
        channel: raw.channel,
        channels: raw.channels.clone(),
        time: raw.time,
        spacing: raw.raw.spacing,
        ..brickcast_formats::OpenOptions::default()
    };
    brickcast_formats::open_in_place(path, &opts).map_err(|e| match e {
        brickcast_formats::InPlaceError::Input(e) => ExecError::Input(e),
        brickcast_formats::InPlaceError::Store(e) => ExecError::Store(e),
        brickcast_formats::InPlaceError::Interrupted => ExecError::Interrupted,
    })
}

/// Opens a store file or URL (never a volume file) with default I/O: what `info` and
/// `export` read.
pub fn open_store_only(path: &Path) -> Result<AnyStore, ExecError> {
    open_store(path, &IoOptions::default()).map(|(s, _)| s)
}

/// What `path`'s own metadata says about the range to show ([`crate::RangeHints`]): an
/// OME-Zarr image's `omero.channels[c].window` (`c` the channel chosen, default 0; Zarr v3
/// `zarr.json` `attributes.ome.omero`, v2 `.zattrs` `omero`), for a local image read in place;
/// a DICOM series' `Modality` (0008,0060), for a series rendered from its files. Stores record
/// nothing of the kind: a store converted from a CT series keeps its Hounsfield units, which the
/// automatic range recognises from the values.
pub fn range_hints(path: &Path, raw: &InputOptions) -> crate::RangeHints {
    let mut hints = crate::RangeHints::default();
    if path.to_str().is_some_and(brickcast_store::is_url) {
        return hints;
    }
    if brickcast_formats::detect(path) == Some(brickcast_formats::InputKind::Dicom) {
        hints.modality = brickcast_formats::dicom::dicom_modality(path, raw);
        return hints;
    }
    if !is_in_place(path) {
        return hints;
    }
    let read = |name: &str| -> Option<serde_json::Value> {
        let meta = std::fs::metadata(path.join(name)).ok()?;
        // Metadata, not data: a file far larger than any group's attributes is not read.
        if !meta.is_file() || meta.len() > 16 << 20 {
            return None;
        }
        serde_json::from_slice(&std::fs::read(path.join(name)).ok()?).ok()
    };
    let omero = read("zarr.json")
        .and_then(|v| v.pointer("/attributes/ome/omero").cloned())
        .or_else(|| read(".zattrs").and_then(|v| v.get("omero").cloned()));
    let channel = raw.channel.unwrap_or(0) as usize;
    if let Some(w) = omero
        .as_ref()
        .and_then(|o| o.pointer(&format!("/channels/{channel}/window")))
    {
        let num = |k: &str| w.get(k).and_then(serde_json::Value::as_f64);
        if let (Some(a), Some(b)) = (num("start"), num("end")) {
            hints.window = Some([a, b]);
        }
    }
    hints
}
