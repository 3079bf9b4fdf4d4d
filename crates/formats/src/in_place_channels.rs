//! An OME-Zarr image of several channels rendered where it lies, as one store of C channels
//! (`docs/format.md` § Channels): one [`ZarrBricks`] per channel (each cut to its channel, as
//! `--channel C` opens one), a brick's planes assembled one after another, channel 0 first.
//!
//! Each channel's default value range is its own — from its sidecar index (`brickcast index
//! IMAGE --channel C`) when one matches, else as for one channel (the coarsest level's range,
//! or the type's, with a note). Brick ranges are not known before a brick is read, so no
//! brick of such a store is skipped as transparent (one channel's index ranges would not say
//! whether every shown channel is transparent); images are what the converted store of the
//! same channels renders, where their value ranges agree. Each channel keeps its own chunk
//! cache (the budget split evenly): a chunk holding several channels is decoded once per
//! channel.

use std::path::Path;
use std::sync::Arc;

use brickcast_store::{
    BrickBox, BrickSource, InputError, ReadStages, Storage, Store, StoreError, MAX_CHANNELS,
};

use crate::in_place::{
    default_range, find_index, open_bricks, open_channel_in_place, Channels, InPlaceError,
    OpenOptions,
};
use crate::zarr::ZarrBricks;

/// The bricks of several channels: channel `j`'s plane from `inner[j]`.
struct ChannelBricks {
    inner: Vec<Arc<ZarrBricks>>,
    notes: Vec<String>,
}

impl BrickSource for ChannelBricks {
    fn read_brick(
        &self,
        level: u32,
        brick: u64,
        bbox: &BrickBox,
        out: &mut Vec<u8>,
        stages: &mut ReadStages,
    ) -> Result<u64, StoreError> {
        out.clear();
        let mut plane = Vec::new();
        let mut fetched = 0;
        for b in &self.inner {
            fetched += b.read_brick(level, brick, bbox, &mut plane, stages)?;
            out.extend_from_slice(&plane);
        }
        Ok(fetched)
    }
    fn set_cache_budget(&self, bytes: u64) {
        let each = bytes / self.inner.len().max(1) as u64;
        for b in &self.inner {
            b.set_cache_budget(each);
        }
    }
    fn cached_bytes(&self) -> u64 {
        self.inner.iter().map(|b| b.cached_bytes()).sum()
    }
    fn bytes_fetched(&self) -> u64 {
        self.inner.iter().map(|b| b.bytes_fetched()).sum()
    }
    fn notes(&self) -> Vec<String> {
        let mut n: Vec<String> = self.inner.iter().flat_map(|b| b.notes()).collect();
        n.extend(self.notes.iter().cloned());
        n
    }
}

/// Opens `path` (a local OME-Zarr image or Zarr array, or a URL of one) in place: one channel
/// ([`open_channel_in_place`]), or with [`OpenOptions::channels`] a store of those channels
/// (see the module documentation).
pub fn open_in_place(
    path: &Path,
    opts: &OpenOptions,
) -> Result<Store<Box<dyn Storage>>, InPlaceError> {
    match &opts.channels {
        Some(which) => open_channels_in_place(path, opts, which),
        None => open_channel_in_place(path, opts),
    }
}

/// Opens `path` in place as a store of the channels `which`; one channel picked is
/// [`open_channel_in_place`] of that channel.
fn open_channels_in_place(
    path: &Path,
    opts: &OpenOptions,
    which: &Channels,
) -> Result<Store<Box<dyn Storage>>, InPlaceError> {
    let err = |what: String| {
        InPlaceError::Input(InputError::Format {
            path: path.to_path_buf(),
            what,
        })
    };
    if opts.channel.is_some() {
        return Err(err(
            "--channel and --channels exclude each other (--channels C picks one channel too)"
                .into(),
        ));
    }
    let one = |c: u64| OpenOptions {
        channel: Some(c),
        channels: None,
        ..opts.clone()
    };
    let mut bricks = Vec::new();
    match which {
        Channels::These(list) => {
            for (i, &c) in list.iter().enumerate() {
                if list[..i].contains(&c) {
                    return Err(err(format!("--channels: channel {c} is given twice")));
                }
            }
            if list.len() > MAX_CHANNELS as usize {
                return Err(err(format!(
                    "--channels: {} channels (a store holds at most {MAX_CHANNELS})",
                    list.len()
                )));
            }
            if let [c] = list.as_slice() {
                return open_channel_in_place(path, &one(*c));
            }
            for &c in list {
                bricks.push((c, open_bricks(path, &one(c))?));
            }
        }
        Channels::All => {
            // Channel 0, then 1, 2, … until the image says it has no such channel.
            bricks.push((0, open_bricks(path, &one(0))?));
            for c in 1..=MAX_CHANNELS as u64 {
                match open_bricks(path, &one(c)) {
                    Ok(b) if c < MAX_CHANNELS as u64 => bricks.push((c, b)),
                    Ok(_) => {
                        return Err(err(format!(
                            "more than {MAX_CHANNELS} channels (a store holds at most \
                             {MAX_CHANNELS}): pick some with --channels C,C,…"
                        )))
                    }
                    Err(e) if e.to_string().contains("channel") => break,
                    Err(e) => return Err(e.into()),
                }
            }
            if bricks.len() == 1 {
                return Err(err(
                    "--channels all: the image has one channel (render it without --channels)"
                        .into(),
                ));
            }
        }
    }
    let mut notes = Vec::new();
    let mut ranges = Vec::new();
    let mut inner = Vec::new();
    for (c, b) in bricks {
        let b = Arc::new(b);
        let range = match find_index(path, &b, &one(c), &mut notes) {
            Some(i) => i.value_range,
            None => default_range(path, &b, &mut notes)?,
        };
        ranges.push(range);
        inner.push(b);
    }
    let mut layout = inner[0].layout();
    layout.value_range = [
        ranges.iter().map(|r| r[0]).fold(f64::INFINITY, f64::min),
        ranges
            .iter()
            .map(|r| r[1])
            .fold(f64::NEG_INFINITY, f64::max),
    ];
    layout.channel_ranges = ranges;
    let source = Arc::new(ChannelBricks { inner, notes });
    Ok(Store::from_source(layout, source)?)
}
