//! The classification table: step-corrected opacity and premultiplied colour of a transfer
//! function, tabulated over the normalised value s and interpolated linearly.

use crate::transfer::TransferFunction;

/// Table resolution: entries at s = i / LUT_SIZE for i = 0..=LUT_SIZE.
pub const LUT_SIZE: usize = 4096;

/// Step-corrected opacity and premultiplied colour, tabulated over s.
///
/// A `Lut` always holds exactly `LUT_SIZE + 1` entries (the packet kernels gather from it
/// without bounds checks): the length is part of its type, its entries are private, and only
/// [`Lut::new`] makes one.
///
/// ```compile_fail
/// // A table of the wrong length cannot be built by hand.
/// let lut = brickcast_render::Lut { entries: Box::new([[0.0f32; 4]; 3]) };
/// ```
#[derive(Clone, Debug, PartialEq)]
pub struct Lut {
    /// `[α', α'·r, α'·g, α'·b]` per entry.
    entries: Box<[[f32; 4]; LUT_SIZE + 1]>,
}

impl Lut {
    /// Tabulates `tf` with opacities corrected for a step of `exponent` unit steps
    /// ([`corrected_opacity`]).
    pub fn new(tf: &TransferFunction, exponent: f64) -> Lut {
        let mut entries = Box::new([[0.0f32; 4]; LUT_SIZE + 1]);
        for (i, e) in entries.iter_mut().enumerate() {
            let s = i as f64 / LUT_SIZE as f64;
            let (alpha, rgb) = tf.eval(s);
            let a = corrected_opacity(alpha, exponent);
            *e = [
                a as f32,
                (a * rgb[0]) as f32,
                (a * rgb[1]) as f32,
                (a * rgb[2]) as f32,
            ];
        }
        Lut { entries }
    }

    /// The `LUT_SIZE + 1` entries `[α', α'·r, α'·g, α'·b]`.
    pub fn entries(&self) -> &[[f32; 4]; LUT_SIZE + 1] {
        &self.entries
    }

    /// The entry at `s` (in [0, 1]), interpolated linearly between table entries.
    #[inline(always)]
    pub fn lookup(&self, s: f32) -> [f32; 4] {
        let t = s * LUT_SIZE as f32;
        let i = (t as usize).min(LUT_SIZE - 1);
        let f = t - i as f32;
        let a = self.entries[i];
        let b = self.entries[i + 1];
        [
            a[0] + (b[0] - a[0]) * f,
            a[1] + (b[1] - a[1]) * f,
            a[2] + (b[2] - a[2]) * f,
            a[3] + (b[3] - a[3]) * f,
        ]
    }
}

/// `α' = 1 − (1 − α)^e`, with e = Δ / min spacing.
pub fn corrected_opacity(alpha: f64, exponent: f64) -> f64 {
    if exponent == 1.0 {
        alpha
    } else {
        1.0 - (1.0 - alpha).powf(exponent)
    }
}
