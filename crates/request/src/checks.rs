//! The checks of single parameters, shared by [`crate::FrameSpec::build`] and the CLI's
//! argument parsers, so that a value is refused with the same words wherever it is given.
//! Each returns what is wrong, without naming the parameter (the caller does).

use brickcast_render::{BlinnPhong, Simd};

/// The largest azimuth or elevation, in degrees.
pub const MAX_ANGLE: f64 = 1e6;
/// The largest opacity factor ([`crate::FrameSpec::opacity`]).
pub const MAX_OPACITY_SCALE: f64 = 64.0;

/// A sample distance (in units of the smallest spacing): positive, and not so small that a
/// ray would take more than 2^24 samples.
pub fn check_step(v: f64) -> Result<f64, String> {
    if !(v.is_finite() && v > 0.0) {
        return Err("must be a positive number".into());
    }
    if v < 1.0 / (1u64 << 25) as f64 {
        return Err(
            "below 3e-8 (2^-25): a ray would take more than 2^24 samples, the most supported"
                .into(),
        );
    }
    Ok(v)
}

/// A magnification: positive and finite.
pub fn check_zoom(v: f64) -> Result<f64, String> {
    if !(v.is_finite() && v > 0.0) {
        return Err("must be positive".into());
    }
    Ok(v)
}

/// An azimuth or elevation in degrees: finite, within ±[`MAX_ANGLE`].
pub fn check_angle(v: f64) -> Result<f64, String> {
    if !(v.is_finite() && v.abs() <= MAX_ANGLE) {
        return Err("must be within ±1e6 degrees".into());
    }
    Ok(v)
}

/// A perspective field of view in degrees: in (0, 180).
pub fn check_field_of_view(v: f64) -> Result<f64, String> {
    if !(v > 0.0 && v < 180.0) {
        return Err("the field of view must be between 0 and 180 degrees (exclusive)".into());
    }
    Ok(v)
}

/// A value range: finite with `lo < hi`.
pub fn check_range(lo: f64, hi: f64) -> Result<[f64; 2], String> {
    if !(lo.is_finite() && hi.is_finite()) {
        return Err("expected finite numbers LO,HI".into());
    }
    if lo >= hi {
        return Err("LO must be below HI".into());
    }
    Ok([lo, hi])
}

/// A background colour: each component in [0, 1].
pub fn check_background(v: [f64; 3]) -> Result<[f64; 3], String> {
    if v.iter().any(|c| !(0.0..=1.0).contains(c)) {
        return Err("each component must be in [0, 1]".into());
    }
    Ok(v)
}

/// An opacity factor: in [0, [`MAX_OPACITY_SCALE`]].
pub fn check_opacity(v: f64) -> Result<f64, String> {
    if !(v.is_finite() && (0.0..=MAX_OPACITY_SCALE).contains(&v)) {
        return Err(format!("must be in [0, {MAX_OPACITY_SCALE}]"));
    }
    Ok(v)
}

/// The attenuation of attenuated MIP: finite, in `[0, MAX_ATTENUATION]`.
pub fn check_attenuation(v: f64) -> Result<f64, String> {
    let max = brickcast_render::MAX_ATTENUATION;
    if !(v.is_finite() && (0.0..=max).contains(&v)) {
        return Err(format!("must be in [0, {max}]"));
    }
    Ok(v)
}

/// A level-of-detail bias (pixels per voxel): positive and finite.
pub fn check_lod_bias(v: f64) -> Result<f64, String> {
    if !(v.is_finite() && v > 0.0) {
        return Err("the bias must be positive".into());
    }
    Ok(v)
}

/// A kernel by name that this CPU can run.
pub fn check_kernel(name: &str) -> Result<Simd, String> {
    let k = name.trim().parse::<Simd>().map_err(|_| {
        "unknown kernel (expected auto, scalar, avx2, avx2-loads or avx512)".to_string()
    })?;
    if !k.available() {
        return Err("this CPU does not support it (try auto or scalar)".into());
    }
    Ok(k)
}

/// Shading coefficients `[ka, kd, ks, shininess]`: non-negative coefficients, a positive
/// shininess, and whatever else [`BlinnPhong::validate`] requires.
pub fn check_shading_params([ka, kd, ks, shininess]: [f64; 4]) -> Result<BlinnPhong, String> {
    if [ka, kd, ks].iter().any(|k| k.is_nan() || *k < 0.0) {
        return Err("the coefficients KA, KD and KS must be non-negative".into());
    }
    if shininess.is_nan() || shininess <= 0.0 {
        return Err("the shininess must be positive".into());
    }
    let p = BlinnPhong {
        ka,
        kd,
        ks,
        shininess,
    };
    p.validate().map_err(|e| e.to_string())?;
    Ok(p)
}
