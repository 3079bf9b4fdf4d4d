//! The float64 reference of several channels in one image, written from `docs/rendering.md`
//! § Channels alone: at each sample every shown channel c gives (rgb_c, α_c) from its own
//! transfer function over its own range, opacity-corrected for the step; the sample's opacity is
//! `α = 1 − Π_c (1 − α_c)` and its premultiplied colour `α·Σ_c α_c·rgb_c / Σ_c α_c` (zero where
//! every α_c is zero); then front to back, as one channel. Camera and samples are the
//! one-channel reference's ([`Rays`]), at level 0, emission–absorption, without shading.

use std::path::Path;

use brickcast_render::{TransferFunction, ValueRange};
use brickcast_store::{store_in_memory_channels, MemStorage, Store, VolumeSource, WriteOptions};

use super::reference::{
    level_offset, reference_channels, trilinear, Rays, RefImage, Scene, Volume,
};

/// One shown channel: its volume, transfer function and range.
pub struct RefChannel<'a> {
    pub volume: &'a Volume,
    pub tf: TransferFunction,
    pub range: ValueRange,
}

/// The volumes as one store of several channels (channel c is `vols[c]`).
pub fn channel_store(vols: &[&Volume], opts: WriteOptions) -> Store<MemStorage> {
    let mut srcs: Vec<_> = vols.iter().map(|v| v.raw().source()).collect();
    let mut refs: Vec<&mut dyn VolumeSource> = srcs
        .iter_mut()
        .map(|s| s as &mut dyn VolumeSource)
        .collect();
    store_in_memory_channels(Path::new("channels"), &mut refs, opts).expect("channel store")
}

/// The reference's rays of `scene` through the shown channels' grid (channel 0's: they share
/// one), at level 0.
fn channel_rays(shown: &[RefChannel], scene: &Scene) -> Rays {
    let vol = shown[0].volume;
    Rays::new(
        vol.dims,
        vol.spacing,
        &scene.camera,
        level_offset(vol.spacing, 0),
        1,
    )
}

/// Calls `f` with the voxel-space position of every sample of pixel `(px, py)`'s ray inside
/// `vol`'s box and the crop, front to back, until `f` returns false.
fn each_sample(rays: &Rays, vol: &Volume, px: u32, py: u32, mut f: impl FnMut([f64; 3]) -> bool) {
    let (o, w) = rays.ray(px, py);
    let (s, n, og) = (vol.spacing, vol.dims, rays.origin);
    for k in 0..=rays.k_max {
        let t = k as f64 * rays.delta;
        let p = [0, 1, 2].map(|i| o[i] + t * w[i]);
        let q = [0, 1, 2].map(|i| (p[i] - og[i]) / s[i]);
        if !(0..3).all(|i| q[i] >= 0.0 && q[i] <= (n[i] - 1) as f64) || !rays.in_crop(p) {
            continue;
        }
        if !f(q) {
            break;
        }
    }
}

/// The reference image of the shown channels under `scene`'s camera (and background); RGBA, or
/// RGB over a background; with one shown channel, the one-channel reference's channels.
pub fn render_reference_channels(shown: &[RefChannel], scene: &Scene) -> RefImage {
    let rays = channel_rays(shown, scene);
    let (w, h) = (scene.camera.width, scene.camera.height);
    let channels = if shown.len() == 1 {
        reference_channels(&Scene {
            tf: shown[0].tf.clone(),
            ..scene.clone()
        })
    } else if scene.background.is_some() {
        3
    } else {
        4
    };
    let mut data = vec![0.0; w as usize * h as usize * channels];
    for (p, out) in data.chunks_mut(channels).enumerate() {
        let (px, py) = ((p % w as usize) as u32, (p / w as usize) as u32);
        pixel(shown, scene, &rays, px, py, out);
    }
    RefImage {
        width: w,
        height: h,
        channels,
        data,
    }
}

fn pixel(shown: &[RefChannel], scene: &Scene, rays: &Rays, px: u32, py: u32, out: &mut [f64]) {
    let (mut c, mut a) = ([0.0f64; 3], 0.0f64);
    each_sample(rays, shown[0].volume, px, py, |q| {
        let (mut keep, mut sum_a, mut sum_c) = (1.0f64, 0.0f64, [0.0f64; 3]);
        for ch in shown {
            let v = trilinear(ch.volume, q);
            // A channel whose sample reads a non-finite voxel is transparent in it.
            if !v.is_finite() {
                continue;
            }
            let (alpha, rgb) = ch.tf.eval(ch.range.normalise(v));
            let alpha = 1.0 - (1.0 - alpha).powf(rays.exponent);
            keep *= 1.0 - alpha;
            sum_a += alpha;
            for i in 0..3 {
                sum_c[i] += alpha * rgb[i];
            }
        }
        if sum_a == 0.0 {
            return true;
        }
        let alpha = 1.0 - keep;
        for i in 0..3 {
            c[i] += (1.0 - a) * alpha * sum_c[i] / sum_a;
        }
        a += (1.0 - a) * alpha;
        a <= 1.0 - 1.0 / 512.0
    });
    match (scene.background, out.len()) {
        (Some(bg), ch) => {
            for (i, o) in out.iter_mut().enumerate().take(ch) {
                *o = c[i] + (1.0 - a) * bg[i];
            }
        }
        (None, 1) => out[0] = c[0],
        (None, _) => out.copy_from_slice(&[c[0], c[1], c[2], a]),
    }
}

/// How the reference projects several channels: the largest or the smallest `s` per channel.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum RefProjection {
    Max,
    Min,
}

/// The reference image of a MIP or minimum intensity projection of the shown channels
/// (`docs/rendering.md` § Channels): per channel the extremum of `s` over the ray's samples
/// whose corners are finite (a minimum starts at 1 for a ray with samples, a maximum at 0);
/// at it, the channel's opacity and premultiplied colour from its transfer function at a unit
/// step — nothing for a maximum of 0 — added over the channels and clamped at 1. RGBA; a ray
/// without samples is 0.
pub fn render_reference_channel_projection(
    shown: &[RefChannel],
    scene: &Scene,
    projection: RefProjection,
) -> RefImage {
    let rays = channel_rays(shown, scene);
    let (w, h) = (scene.camera.width, scene.camera.height);
    let mut data = vec![0.0; w as usize * h as usize * 4];
    for (p, out) in data.chunks_mut(4).enumerate() {
        let (px, py) = ((p % w as usize) as u32, (p / w as usize) as u32);
        let start = match projection {
            RefProjection::Max => 0.0,
            RefProjection::Min => 1.0,
        };
        let mut ext: Vec<f64> = vec![start; shown.len()];
        let mut any = false;
        each_sample(&rays, shown[0].volume, px, py, |q| {
            any = true;
            for (e, ch) in ext.iter_mut().zip(shown) {
                let v = trilinear(ch.volume, q);
                if !v.is_finite() {
                    continue;
                }
                let sv = ch.range.normalise(v);
                *e = match projection {
                    RefProjection::Max => e.max(sv),
                    RefProjection::Min => e.min(sv),
                };
            }
            true
        });
        if !any {
            continue;
        }
        let mut sum = [0.0f64; 4];
        for (&e, ch) in ext.iter().zip(shown) {
            if projection == RefProjection::Max && e == 0.0 {
                continue;
            }
            let (alpha, rgb) = ch.tf.eval(e);
            for i in 0..3 {
                sum[i] += alpha * rgb[i];
            }
            sum[3] += alpha;
        }
        for (o, v) in out.iter_mut().zip(sum) {
            *o = v.min(1.0);
        }
    }
    RefImage {
        width: w,
        height: h,
        channels: 4,
        data,
    }
}
