//! Frames of a store of several channels (`docs/rendering.md` § Channels): which channels a
//! frame shows, each with its own transfer function and range, the frame's classifier and the
//! bricks that are transparent in every shown channel.

use brickcast_render::{Classifier, Compositing, RenderError, ValueRange};
use brickcast_store::{Storage, Store};

use crate::frame::{ChannelTransfer, FrameRequest};

/// The channels a frame shows on a store of `planes` channels: `frame.channels` where given
/// (those turned on), else every channel with its default colour and range.
pub fn shown_channels(frame: &FrameRequest, planes: u32) -> Vec<ChannelTransfer> {
    match &frame.channels {
        Some(list) => list.iter().filter(|c| c.on).cloned().collect(),
        None => (0..planes).map(ChannelTransfer::default_for).collect(),
    }
}

/// Channels of the image of `frame` on a store of `planes` channels, as its classifier decides
/// ([`Classifier::channels`]): [`FrameRequest::channels`] for one channel (or one shown channel
/// composited by emission–absorption, with that channel's transfer function); 4 (RGBA) for
/// several shown channels and for every projection of a store of several, 3 (RGB) over a
/// background.
pub fn image_channels(frame: &FrameRequest, planes: u32) -> usize {
    if planes <= 1 {
        return frame.channels();
    }
    let shown = shown_channels(frame, planes);
    match shown.as_slice() {
        [one] if frame.compositing == Compositing::EmissionAbsorption => {
            frame.channels_with(&one.transfer)
        }
        _ if frame.background.is_some() => 3,
        _ => 4,
    }
}

/// The classifier of `frame` for `store` (a view of the level rendered) sampled `factor`
/// times the camera's step apart: [`FrameRequest::classifier_for`] for a store of one channel
/// (where a channel list may name channel 0 alone, giving its function and range), else the
/// shown channels' classifiers combined ([`Classifier::for_channels`]): emission–absorption,
/// or a MIP or minimum intensity projection of every shown channel. What the renderer
/// classifies the frame's bricks with (so that a front end that plans a frame, such as the
/// distributed renderer's split, sees the same transparency and image channels).
pub fn classifier<S: Storage>(
    frame: &FrameRequest,
    store: &Store<S>,
    factor: u32,
) -> Result<Classifier, RenderError> {
    let planes = store.channels();
    let h = store.header();
    if planes == 1 {
        let Some(list) = &frame.channels else {
            return frame.classifier_for(h, factor);
        };
        let shown = shown_channels(frame, 1);
        if let Some(c) = list.iter().find(|c| c.channel != 0) {
            return Err(RenderError::Transfer(format!(
                "channel {} does not exist (the store has one channel, 0)",
                c.channel
            )));
        }
        let [one] = shown.as_slice() else {
            return Err(RenderError::Transfer(
                "no channel is shown (turn channel 0 on)".into(),
            ));
        };
        let f = FrameRequest {
            transfer: one.transfer.clone(),
            range: one.range.or(frame.range),
            channels: None,
            ..frame.clone()
        };
        return f.classifier_for(h, factor);
    }
    let projection = matches!(frame.compositing, Compositing::Mip | Compositing::MinIp);
    if !(projection || frame.compositing == Compositing::EmissionAbsorption)
        || frame.shading.is_some()
    {
        return Err(RenderError::Transfer(
            "a store of several channels renders with emission-absorption, mip or minip \
             compositing only (not the other modes, not --shading); show one channel of it \
             with --channel-tf for nothing else"
                .into(),
        ));
    }
    let mut list = Vec::new();
    for c in shown_channels(frame, planes) {
        if c.channel >= planes {
            return Err(RenderError::Transfer(format!(
                "channel {} does not exist (the store has {planes} channels, 0..={})",
                c.channel,
                planes - 1
            )));
        }
        let (lo, hi) = store.channel_range(c.channel);
        let range = c.range.unwrap_or_else(|| ValueRange::default_for(lo, hi));
        let cl = Classifier::new(
            &c.transfer,
            range,
            frame.compositing,
            frame.camera.step * factor as f64,
            h.voxel_type,
        )?;
        list.push((c.channel, cl));
    }
    Classifier::for_channels(list, planes)?.with_background(frame.background)
}
