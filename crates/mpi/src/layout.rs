//! What a frame's partial images hold, how a rank's region frame produces them, and how rank
//! 0 turns the composited values into the frame's image.
//!
//! The renderer's grey emission–absorption and iso images keep `C` alone, but compositing
//! needs `A` too: a rank renders its grey region over the background `(0, 1, 0)`, whose
//! image is `[C, C + (1 − A), C]` (`docs/rendering.md` § Output), and takes `A = 1 − (o₁ − o₀)`
//! (exact to half an f32 ulp of `o₁`). Colour images are premultiplied `[C_r, C_g, C_b, A]`
//! already. A frame's own background is applied once, by rank 0, after compositing, with the
//! renderer's formula `C + (1 − A)·bg` in f32.
//!
//! MinIP and average need to know which rays take samples in a region, which their images do
//! not tell (a ray without samples is 0, as a minimum or mean of 0 is): the rank counts each
//! pixel's samples in its region from the ray itself ([`brickcast_render::Ray::sample_count`]
//! of the region frame's view: the renderer's own sample placement). MinIP keeps
//! `(1 − M, has samples)` under [`Op::Max`] (all zeros: no sample, the identity); average
//! keeps `(S, n)` with `S = mean·n` under [`Op::Sum`]. Attenuated MIP keeps `(M, T)` under
//! [`Op::Attenuated`], `T = S·h` the region's sum of `s·h`, from a second pass of the region
//! frame composited as average (its mean times its count).

use brickcast_exec::FrameRequest;
use brickcast_render::{Classifier, Compositing, Image};

use crate::composite::{Op, Partial};
use crate::error::MpiError;
use crate::rect::Rect;

/// The background a grey region frame is rendered over to keep its opacity.
const ALPHA_PROBE: [f64; 3] = [0.0, 1.0, 0.0];

/// The partials of a frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Layout {
    /// Grey emission–absorption or iso: `(C, A)` per pixel, [`Op::Over`].
    GreyOver { background: Option<[f32; 3]> },
    /// Colour emission–absorption or iso: `(C_r, C_g, C_b, A)`, [`Op::Over`].
    ColourOver { background: Option<[f32; 3]> },
    /// MIP: the maximum, [`Op::Max`].
    Max,
    /// Additive: 1 (grey) or 4 (colour) values, [`Op::Screen`].
    Screen { k: usize },
    /// MinIP: `(1 − M, 1)` for a ray with samples in the region, `(0, 0)` without,
    /// [`Op::Max`].
    Min,
    /// Average: `(S, n)`, the sum of the region's samples and their count, [`Op::Sum`].
    Mean,
    /// Attenuated MIP: `(M, T)`, the region's attenuated maximum and its sum of `s·h`,
    /// [`Op::Attenuated`] with `−A`; `step` is `h`.
    Attenuated { neg_attenuation: f32, step: f32 },
}

impl Layout {
    /// The layout of `frame` rendered with `classifier` (its level's); distributed
    /// compositing that does not split by region is refused.
    /// `float`: the store's voxels are floating point (they may hold non-finite values).
    pub fn of(
        frame: &FrameRequest,
        classifier: &Classifier,
        float: bool,
    ) -> Result<Layout, MpiError> {
        let background = frame.background.map(|b| b.map(|c| c as f32));
        let grey = classifier.grey();
        if let Some(set) = classifier.channel_set() {
            // Several channels: emission–absorption gives premultiplied RGBA; a projection's
            // pixel adds every channel's colour at its own extremum, which partial images of
            // the sum do not split.
            return if set.projection().is_none() {
                Ok(Layout::ColourOver { background })
            } else {
                Err(MpiError::Unsupported(
                    "a projection of several channels over more than one rank (each channel's \
                     extremum is kept apart along the ray; render it with one rank)"
                        .into(),
                ))
            };
        }
        Ok(match frame.compositing {
            Compositing::EmissionAbsorption | Compositing::Iso if grey => {
                Layout::GreyOver { background }
            }
            Compositing::EmissionAbsorption | Compositing::Iso => Layout::ColourOver { background },
            Compositing::Mip => Layout::Max,
            Compositing::Additive => Layout::Screen {
                k: if grey { 1 } else { 4 },
            },
            Compositing::MinIp => Layout::Min,
            Compositing::Average | Compositing::AttenuatedMip if float => {
                return Err(MpiError::Unsupported(
                    "--compositing average or attenuated-mip of a float store over more than \
                     one rank (a non-finite sample is not counted, and a rank cannot count its \
                     region's finite samples from its image; render it with one rank)"
                        .into(),
                ))
            }
            Compositing::Average => Layout::Mean,
            Compositing::AttenuatedMip => {
                let (step, neg_attenuation) = classifier.attenuation_terms();
                Layout::Attenuated {
                    neg_attenuation,
                    step,
                }
            }
        })
    }

    pub fn op(&self) -> Op {
        match self {
            Layout::GreyOver { .. } | Layout::ColourOver { .. } => Op::Over,
            Layout::Max | Layout::Min => Op::Max,
            Layout::Screen { .. } => Op::Screen,
            Layout::Mean => Op::Sum,
            Layout::Attenuated {
                neg_attenuation, ..
            } => Op::Attenuated {
                neg_attenuation: *neg_attenuation,
            },
        }
    }

    /// Values per pixel of a partial.
    pub fn k(&self) -> usize {
        match self {
            Layout::GreyOver { .. } => 2,
            Layout::ColourOver { .. } => 4,
            Layout::Max => 1,
            Layout::Screen { k } => *k,
            Layout::Min | Layout::Mean | Layout::Attenuated { .. } => 2,
        }
    }

    /// Whether [`Layout::partial`] needs each pixel's sample count in the region.
    pub fn counts_samples(&self) -> bool {
        matches!(self, Layout::Min | Layout::Mean | Layout::Attenuated { .. })
    }

    /// The frame a rank renders for its region: `frame` with the probe background (grey
    /// over) or without its background (colour over); the crop is the caller's.
    pub fn region_frame(&self, frame: &FrameRequest) -> FrameRequest {
        let mut f = frame.clone();
        match self {
            Layout::GreyOver { .. } => f.background = Some(ALPHA_PROBE),
            Layout::ColourOver { .. } => f.background = None,
            _ => {}
        }
        f
    }

    /// The partial of `rect` from a region frame's image; `samples(x, y)` is the number of
    /// samples pixel `(x, y)`'s ray takes in the region, and `mean(x, y)` the region's mean
    /// there (its average pass), each called only where [`Layout::counts_samples`] and
    /// attenuated MIP.
    pub fn partial(
        &self,
        image: &Image,
        rect: Rect,
        samples: impl Fn(u32, u32) -> u32,
        mean: impl Fn(u32, u32) -> f32,
    ) -> Result<Partial, MpiError> {
        let want = match self {
            Layout::GreyOver { .. } => 3,
            Layout::Min | Layout::Mean | Layout::Attenuated { .. } => 1,
            l => l.k(),
        };
        if image.channels != want {
            return Err(MpiError::Internal(format!(
                "a region image has {} channels, compositing expects {want}",
                image.channels
            )));
        }
        let raw = Partial::from_image(rect, image.width, want, &image.data);
        Ok(match self {
            Layout::GreyOver { .. } => {
                let mut p = Partial::zeros(rect, 2);
                for (o, i) in p.data.chunks_mut(2).zip(raw.data.chunks(3)) {
                    o[0] = i[0];
                    o[1] = 1.0 - (i[1] - i[0]);
                }
                p
            }
            Layout::Min | Layout::Mean | Layout::Attenuated { .. } => {
                let h = match self {
                    Layout::Attenuated { step, .. } => *step,
                    _ => 0.0,
                };
                let mut p = Partial::zeros(rect, 2);
                let mut i = 0;
                for y in rect.y0..rect.y1 {
                    for x in rect.x0..rect.x1 {
                        let n = samples(x, y);
                        if n > 0 {
                            let v = raw.data[i / 2];
                            p.data[i..i + 2].copy_from_slice(&match self {
                                Layout::Min => [1.0 - v, 1.0],
                                Layout::Mean => [v * n as f32, n as f32],
                                _ => [v, mean(x, y) * n as f32 * h],
                            });
                        }
                        i += 2;
                    }
                }
                p
            }
            _ => raw,
        })
    }

    /// The frame's image from the composited values of every pixel (`values` covers the
    /// whole `w`×`h` image).
    pub fn finish(&self, w: u32, h: u32, values: &Partial) -> Image {
        let n = w as usize * h as usize;
        let v = &values.data;
        let k = self.k();
        let over = |bg: [f32; 3], grey: bool| -> Image {
            let grey_bg = bg[0] == bg[1] && bg[1] == bg[2];
            let ch = if grey && grey_bg { 1 } else { 3 };
            let mut data = Vec::with_capacity(n * ch);
            for px in v.chunks(k) {
                let t = 1.0 - px[k - 1];
                for (c, b) in bg.iter().enumerate().take(ch) {
                    let col = if grey { px[0] } else { px[c] };
                    data.push(col + t * b);
                }
            }
            Image {
                width: w,
                height: h,
                channels: ch,
                data,
            }
        };
        match *self {
            Layout::GreyOver {
                background: Some(bg),
            } => over(bg, true),
            Layout::ColourOver {
                background: Some(bg),
            } => over(bg, false),
            Layout::GreyOver { background: None } => Image {
                width: w,
                height: h,
                channels: 1,
                data: v.chunks(2).map(|p| p[0]).collect(),
            },
            // As the renderer: 0 for a ray without samples.
            Layout::Min => Image {
                width: w,
                height: h,
                channels: 1,
                data: v
                    .chunks(2)
                    .map(|p| if p[1] > 0.0 { 1.0 - p[0] } else { 0.0 })
                    .collect(),
            },
            Layout::Attenuated { .. } => Image {
                width: w,
                height: h,
                channels: 1,
                data: v.chunks(2).map(|p| p[0]).collect(),
            },
            Layout::Mean => Image {
                width: w,
                height: h,
                channels: 1,
                data: v
                    .chunks(2)
                    .map(|p| if p[1] > 0.0 { p[0] / p[1] } else { 0.0 })
                    .collect(),
            },
            _ => Image {
                width: w,
                height: h,
                channels: k,
                data: v.clone(),
            },
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn grey_partial_recovers_alpha_from_the_probe_background() {
        let layout = Layout::GreyOver { background: None };
        // One pixel with C = 0.3, A = 0.6 over (0, 1, 0): [0.3, 0.3 + 0.4, 0.3].
        let (c, a) = (0.3f32, 0.6f32);
        let image = Image {
            width: 1,
            height: 1,
            channels: 3,
            data: vec![c, c + (1.0 - a), c],
        };
        let p = layout
            .partial(&image, Rect::full(1, 1), |_, _| 1, |_, _| 0.0)
            .unwrap();
        assert_eq!(p.data[0], c);
        assert!((p.data[1] - a).abs() < 1e-7, "{}", p.data[1]);
        // A wrong channel count is an error, not a panic.
        let grey = Image {
            width: 1,
            height: 1,
            channels: 1,
            data: vec![c],
        };
        assert!(layout
            .partial(&grey, Rect::full(1, 1), |_, _| 1, |_, _| 0.0)
            .is_err());
    }

    #[test]
    fn finish_applies_the_background_as_the_renderer_does() {
        let values = Partial {
            rect: Rect::full(2, 1),
            k: 2,
            data: vec![0.25, 0.5, 0.0, 0.0],
        };
        let bg = [0.2f32, 0.4, 0.6];
        let img = Layout::GreyOver {
            background: Some(bg),
        }
        .finish(2, 1, &values);
        assert_eq!(img.channels, 3);
        assert_eq!(
            img.data[..3],
            [0.25 + 0.5 * 0.2, 0.25 + 0.5 * 0.4, 0.25 + 0.5 * 0.6]
        );
        assert_eq!(img.data[3..], bg);
        let plain = Layout::GreyOver { background: None }.finish(2, 1, &values);
        assert_eq!((plain.channels, plain.data.clone()), (1, vec![0.25, 0.0]));
    }
}
