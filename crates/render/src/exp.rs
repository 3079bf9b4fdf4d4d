//! `exp` in f32 from additions, multiplications and one rounding, so that the scalar kernel
//! and every packet kernel compute the same bits (attenuated MIP's weight,
//! `docs/rendering.md` § Compositing) without a libm call per lane.
//!
//! In this order, in f32 without fused multiply-add:
//! 1. `x = min(max(x, −87), 88)` (the result stays a normal f32; `exp(−87) ≈ 1.6·10⁻³⁸`);
//! 2. `n = round_ties_even(x·log2(e))` (an integer in −126..=127);
//! 3. `r = (x − n·LN2_HI) − n·LN2_LO` (Cody–Waite: `n·LN2_HI` is exact);
//! 4. `p = ((((((C6·r + C5)·r + C4)·r + C3)·r + C2)·r + 1)·r + 1)`, Taylor's coefficients
//!    `Cj = 1/j!` (for |r| ≤ ln 2 / 2 the truncation error is below 1.3·10⁻⁷ relative);
//! 5. `exp(x) ≈ p · 2ⁿ`, the power built from its exponent bits `(n + 127) << 23`.
//!
//! Relative error against the true `exp` below 4·10⁻⁷ over the clamped range (tested below).

/// Bounds of the argument (step 1).
pub(crate) const EXP_LO: f32 = -87.0;
pub(crate) const EXP_HI: f32 = 88.0;
pub(crate) const LOG2E: f32 = std::f32::consts::LOG2_E;
/// ln 2 split in two: the high part (0.693145751953125 = 45425/2¹⁶) has 16 significant bits,
/// so `n·LN2_HI` is exact for `|n| < 2⁸`; the low part is `ln 2 − LN2_HI` rounded to f32
/// (1.4286068e-6). Given by their bits, so that the constants are exactly these values.
pub(crate) const LN2_HI: f32 = f32::from_bits(0x3f31_7200);
pub(crate) const LN2_LO: f32 = f32::from_bits(0x35bf_be8e);
/// `1/j!` for j = 2..=6.
pub(crate) const EXP_C: [f32; 5] = [
    0.5,
    0.166_666_67,
    0.041_666_668,
    0.008_333_334,
    0.001_388_888_9,
];

/// `exp(x)` by the steps of the module's overview, one lane's worth.
#[inline(always)]
pub(crate) fn exp_f32(x: f32) -> f32 {
    // max/min, not clamp: NaN becomes EXP_LO here as in the vector form (it never occurs:
    // the attenuated sum is finite).
    #[allow(clippy::manual_clamp)]
    let x = x.max(EXP_LO).min(EXP_HI);
    let n = (x * LOG2E).round_ties_even();
    let r = (x - n * LN2_HI) - n * LN2_LO;
    let mut p = EXP_C[4];
    p = p * r + EXP_C[3];
    p = p * r + EXP_C[2];
    p = p * r + EXP_C[1];
    p = p * r + EXP_C[0];
    p = p * r + 1.0;
    p = p * r + 1.0;
    p * f32::from_bits(((n as i32 + 127) as u32) << 23)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn close_to_the_true_exp_over_the_whole_range() {
        let mut worst = 0.0f64;
        let mut x = EXP_LO as f64;
        while x <= EXP_HI as f64 {
            let got = exp_f32(x as f32) as f64;
            let want = (x as f32 as f64).exp();
            worst = worst.max((got - want).abs() / want);
            x += 0.000_37;
        }
        assert!(worst < 4e-7, "relative error {worst}");
        assert_eq!(exp_f32(0.0), 1.0);
        // Outside the range: clamped, finite and positive.
        assert!(exp_f32(-1e30) > 0.0 && exp_f32(-1e30) < 1e-37);
        assert!(exp_f32(1e30).is_finite());
    }
}
