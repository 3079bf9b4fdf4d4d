//! Compositing one classified sample into a ray's state: one monomorphised operation per
//! [`crate::Classification`] case, so the scalar kernel's inner loop has no dispatch.

use crate::exp::exp_f32;
use crate::lut::Lut;
use crate::ray::{RayState, TERMINATION_ALPHA};

/// One case of compositing, monomorphised into the scalar kernel's inner loop.
pub(crate) trait Composite {
    /// Adds a sample with normalised value `s`; returns true when the ray is done (opaque).
    fn add(&self, st: &mut RayState, s: f32) -> bool;
    /// [`Composite::add`] with gradient shading: `light` gives the colour factor and the
    /// highlight ([`crate::GradientShading::factors`]); it is called only for samples with
    /// `α' > 0` (the others add exactly nothing, shaded or not).
    fn add_lit(&self, st: &mut RayState, s: f32, light: impl FnOnce() -> [f32; 2]) -> bool;
}

pub(crate) struct LinearGreyOp;
pub(crate) struct TableGreyOp<'a>(pub &'a Lut);
pub(crate) struct TableRgbOp<'a>(pub &'a Lut);
pub(crate) struct MipOp;
pub(crate) struct MinIpOp;
pub(crate) struct AverageOp;
pub(crate) struct AdditiveGreyOp<'a>(pub &'a Lut);
pub(crate) struct AdditiveRgbOp<'a>(pub &'a Lut);
/// Attenuated MIP with the step and minus the attenuation (f32).
pub(crate) struct AttenuatedMipOp {
    pub step: f32,
    pub neg_attenuation: f32,
}

impl Composite for LinearGreyOp {
    #[inline(always)]
    fn add(&self, st: &mut RayState, s: f32) -> bool {
        let t = (1.0 - st.a) * s;
        st.c[0] += t * s;
        st.a += t;
        st.a > TERMINATION_ALPHA
    }
    #[inline(always)]
    fn add_lit(&self, st: &mut RayState, s: f32, light: impl FnOnce() -> [f32; 2]) -> bool {
        if s == 0.0 {
            return false;
        }
        let [m, sp] = light();
        let t = (1.0 - st.a) * s;
        st.c[0] += t * (s * m + sp);
        st.a += t;
        st.a > TERMINATION_ALPHA
    }
}

impl Composite for TableGreyOp<'_> {
    #[inline(always)]
    fn add(&self, st: &mut RayState, s: f32) -> bool {
        let e = self.0.lookup(s);
        let t = 1.0 - st.a;
        st.c[0] += t * e[1];
        st.a += t * e[0];
        st.a > TERMINATION_ALPHA
    }
    #[inline(always)]
    fn add_lit(&self, st: &mut RayState, s: f32, light: impl FnOnce() -> [f32; 2]) -> bool {
        let e = self.0.lookup(s);
        if e[0] == 0.0 {
            return false;
        }
        let [m, sp] = light();
        let t = 1.0 - st.a;
        st.c[0] += t * (e[1] * m + e[0] * sp);
        st.a += t * e[0];
        st.a > TERMINATION_ALPHA
    }
}

impl Composite for TableRgbOp<'_> {
    #[inline(always)]
    fn add(&self, st: &mut RayState, s: f32) -> bool {
        let e = self.0.lookup(s);
        let t = 1.0 - st.a;
        st.c[0] += t * e[1];
        st.c[1] += t * e[2];
        st.c[2] += t * e[3];
        st.a += t * e[0];
        st.a > TERMINATION_ALPHA
    }
    #[inline(always)]
    fn add_lit(&self, st: &mut RayState, s: f32, light: impl FnOnce() -> [f32; 2]) -> bool {
        let e = self.0.lookup(s);
        if e[0] == 0.0 {
            return false;
        }
        let [m, sp] = light();
        let t = 1.0 - st.a;
        let h = e[0] * sp;
        st.c[0] += t * (e[1] * m + h);
        st.c[1] += t * (e[2] * m + h);
        st.c[2] += t * (e[3] * m + h);
        st.a += t * e[0];
        st.a > TERMINATION_ALPHA
    }
}

impl Composite for MipOp {
    /// Done once the maximum is 1: `s ≤ 1`, so no later sample can change it.
    #[inline(always)]
    fn add(&self, st: &mut RayState, s: f32) -> bool {
        st.max = st.max.max(s);
        st.max >= 1.0
    }
    /// MIP is never shaded ([`crate::Classifier::with_shading`] refuses it).
    #[inline(always)]
    fn add_lit(&self, st: &mut RayState, s: f32, _light: impl FnOnce() -> [f32; 2]) -> bool {
        self.add(st, s)
    }
}

impl Composite for MinIpOp {
    /// Done once the minimum is 0: `s ≥ 0`, so no later sample can change it.
    #[inline(always)]
    fn add(&self, st: &mut RayState, s: f32) -> bool {
        st.min = st.min.min(s);
        st.min <= 0.0
    }
    /// Never shaded ([`crate::Classifier::with_shading`] refuses it).
    #[inline(always)]
    fn add_lit(&self, st: &mut RayState, s: f32, _light: impl FnOnce() -> [f32; 2]) -> bool {
        self.add(st, s)
    }
}

impl Composite for AverageOp {
    /// The sum in `c[0]`, the count in `a` (the pixel is their quotient).
    #[inline(always)]
    fn add(&self, st: &mut RayState, s: f32) -> bool {
        st.c[0] += s;
        st.a += 1.0;
        false
    }
    /// Never shaded ([`crate::Classifier::with_shading`] refuses it).
    #[inline(always)]
    fn add_lit(&self, st: &mut RayState, s: f32, _light: impl FnOnce() -> [f32; 2]) -> bool {
        self.add(st, s)
    }
}

impl Composite for AttenuatedMipOp {
    /// The attenuated sum in `c[0]`, the largest attenuated value in `max`.
    #[inline(always)]
    fn add(&self, st: &mut RayState, s: f32) -> bool {
        st.c[0] += s * self.step;
        let scale = exp_f32(self.neg_attenuation * (st.c[0] - 1.0));
        st.max = st.max.max(s * scale);
        false
    }
    /// Never shaded ([`crate::Classifier::with_shading`] refuses it).
    #[inline(always)]
    fn add_lit(&self, st: &mut RayState, s: f32, _light: impl FnOnce() -> [f32; 2]) -> bool {
        self.add(st, s)
    }
}

impl Composite for AdditiveGreyOp<'_> {
    /// `C += (1 − C)·α'g`, `A += (1 − A)·α'`: the screen of the premultiplied colours.
    #[inline(always)]
    fn add(&self, st: &mut RayState, s: f32) -> bool {
        let e = self.0.lookup(s);
        st.c[0] += (1.0 - st.c[0]) * e[1];
        st.a += (1.0 - st.a) * e[0];
        false
    }
    /// Never shaded ([`crate::Classifier::with_shading`] refuses it).
    #[inline(always)]
    fn add_lit(&self, st: &mut RayState, s: f32, _light: impl FnOnce() -> [f32; 2]) -> bool {
        self.add(st, s)
    }
}

impl Composite for AdditiveRgbOp<'_> {
    /// Per channel `C += (1 − C)·α'·colour`, and `A += (1 − A)·α'`.
    #[inline(always)]
    fn add(&self, st: &mut RayState, s: f32) -> bool {
        let e = self.0.lookup(s);
        st.c[0] += (1.0 - st.c[0]) * e[1];
        st.c[1] += (1.0 - st.c[1]) * e[2];
        st.c[2] += (1.0 - st.c[2]) * e[3];
        st.a += (1.0 - st.a) * e[0];
        false
    }
    /// Never shaded ([`crate::Classifier::with_shading`] refuses it).
    #[inline(always)]
    fn add_lit(&self, st: &mut RayState, s: f32, _light: impl FnOnce() -> [f32; 2]) -> bool {
        self.add(st, s)
    }
}
