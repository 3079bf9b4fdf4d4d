//! The typed values clap parses options into, and their parsers. Every parser's error says
//! what is wrong in brickcast's own words, without the option or the value.

use std::num::IntErrorKind;
use std::str::FromStr;
use std::time::Duration;

use brickcast_render::{BlinnPhong, Simd, ValueRange};
use brickcast_store::Levels;

/// User text as a message quotes it: at most 40 characters, so that every message stays one
/// short line whatever was typed.
pub fn clip(s: &str) -> String {
    const MAX: usize = 40;
    if s.chars().count() <= MAX {
        s.to_string()
    } else {
        let head: String = s.chars().take(MAX - 1).collect();
        format!("{head}…")
    }
}

/// Most threads a command may ask for (render threads, readers).
pub const MAX_THREADS: usize = 1024;

/// A whole number of at most `max`.
fn whole(t: &str, max: u64) -> Result<u64, String> {
    let t = t.trim();
    let v = t.parse::<u64>().map_err(|e| match e.kind() {
        IntErrorKind::Empty => "a number is missing".to_string(),
        IntErrorKind::PosOverflow => format!("`{}` is too large (at most {max})", clip(t)),
        _ if t.starts_with('-') => "must not be negative".to_string(),
        _ => format!("`{}` is not a whole number", clip(t)),
    })?;
    if v > max {
        return Err(format!("`{}` is too large (at most {max})", clip(t)));
    }
    Ok(v)
}

/// A whole number that fits a `u32`.
pub fn whole_u32(t: &str) -> Result<u32, String> {
    whole(t, u32::MAX as u64).map(|v| v as u32)
}

/// A whole number that fits a `u64`.
pub fn whole_u64(t: &str) -> Result<u64, String> {
    whole(t, u64::MAX)
}

/// `--compression`: `none`, `lz4`, `zstd` or `zstd:LEVEL`.
pub fn compression(t: &str) -> Result<brickcast_store::Compression, String> {
    t.parse()
}

/// `--levels`: `auto` or a whole number of coarser levels.
pub fn levels(t: &str) -> Result<Levels, String> {
    if t.trim().eq_ignore_ascii_case("auto") {
        return Ok(Levels::Auto);
    }
    whole_u32(t)
        .map(Levels::Count)
        .map_err(|e| format!("{e} (expected a number of coarser levels or `auto`)"))
}

/// A positive whole number of at most `max`.
fn positive(t: &str, max: u64) -> Result<u64, String> {
    match whole(t, max) {
        Ok(0) => Err(format!("`{}` is not a positive integer", clip(t.trim()))),
        Err(e) if !e.contains("too large") && !e.contains("missing") => {
            Err(format!("`{}` is not a positive integer", clip(t.trim())))
        }
        r => r,
    }
}

/// `--threads`: 0 (every core) to [`MAX_THREADS`].
pub fn threads(t: &str) -> Result<usize, String> {
    let v = whole(t, u64::MAX)?;
    if v > MAX_THREADS as u64 {
        return Err(format!("at most {MAX_THREADS} (0 uses every core)"));
    }
    Ok(v as usize)
}

/// `--readers`: 1 to [`MAX_THREADS`].
pub fn readers(t: &str) -> Result<usize, String> {
    match whole(t, u64::MAX)? {
        v if (1..=MAX_THREADS as u64).contains(&v) => Ok(v as usize),
        _ => Err(format!("must be between 1 and {MAX_THREADS}")),
    }
}

/// `--group`: at least 1.
pub fn groups(t: &str) -> Result<u32, String> {
    match whole_u32(t)? {
        0 => Err("must be at least 1 (1 renders the image as one group)".into()),
        v => Ok(v),
    }
}

/// `N` comma-separated finite numbers.
fn numbers<const N: usize>(s: &str) -> Result<[f64; N], String> {
    let parts: Vec<&str> = s.split(',').map(str::trim).collect();
    if parts.len() != N {
        return Err(format!("expected {N} comma-separated numbers"));
    }
    let mut out = [0.0; N];
    for (o, p) in out.iter_mut().zip(&parts) {
        *o = p
            .parse::<f64>()
            .ok()
            .filter(|v| v.is_finite())
            .ok_or_else(|| format!("`{}` is not a finite number", clip(p)))?;
    }
    Ok(out)
}

/// `WxH` (`x` or `X`), both positive.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Size {
    pub width: u32,
    pub height: u32,
}

impl FromStr for Size {
    type Err = String;
    fn from_str(s: &str) -> Result<Size, String> {
        let (w, h) = s
            .split_once(['x', 'X'])
            .ok_or("expected WxH, e.g. 512x512")?;
        let side = |v: &str| positive(v, u32::MAX as u64).map(|v| v as u32);
        Ok(Size {
            width: side(w)?,
            height: side(h)?,
        })
    }
}

/// `X,Y,Z` of finite numbers (a direction).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Vector(pub [f64; 3]);

impl FromStr for Vector {
    type Err = String;
    fn from_str(s: &str) -> Result<Vector, String> {
        numbers::<3>(s).map(Vector)
    }
}

/// `SX,SY,SZ` voxel spacing: finite and positive.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Spacing(pub [f64; 3]);

impl FromStr for Spacing {
    type Err = String;
    fn from_str(s: &str) -> Result<Spacing, String> {
        let v = numbers::<3>(s)?;
        if v.iter().any(|x| *x <= 0.0) {
            return Err("every spacing must be positive".into());
        }
        Ok(Spacing(v))
    }
}

/// `X,Y,Z` volume dimensions: positive integers.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Dims(pub [u64; 3]);

impl FromStr for Dims {
    type Err = String;
    fn from_str(s: &str) -> Result<Dims, String> {
        let parts: Vec<&str> = s.split(',').collect();
        if parts.len() != 3 {
            return Err("expected X,Y,Z, e.g. 256,256,113".into());
        }
        let mut out = [0u64; 3];
        for (o, p) in out.iter_mut().zip(&parts) {
            *o = positive(p, u64::MAX)?;
        }
        Ok(Dims(out))
    }
}

/// `LO,HI`: finite, LO below HI.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TfRange(pub ValueRange);

impl FromStr for TfRange {
    type Err = String;
    fn from_str(s: &str) -> Result<TfRange, String> {
        let [lo, hi] = numbers::<2>(s)?;
        if hi <= lo {
            return Err("LO must be below HI".into());
        }
        Ok(TfRange(ValueRange { lo, hi }))
    }
}

/// `SIZE` bytes per second, or `none`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Throttle(pub Option<u64>);

impl FromStr for Throttle {
    type Err = String;
    fn from_str(s: &str) -> Result<Throttle, String> {
        if s.trim() == "none" {
            return Ok(Throttle(None));
        }
        s.parse::<Bytes>().map(|b| Throttle(Some(b.0)))
    }
}

/// `auto` or `auto:BIAS` (BIAS finite and positive).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Lod(pub f64);

impl FromStr for Lod {
    type Err = String;
    fn from_str(s: &str) -> Result<Lod, String> {
        let bias = match s.trim().split_once(':') {
            None if s.trim() == "auto" => 1.0,
            Some(("auto", b)) => {
                let [b] = numbers::<1>(b)?;
                if b <= 0.0 {
                    return Err("the bias must be positive".into());
                }
                b
            }
            _ => return Err("expected auto or auto:BIAS, e.g. auto:2".into()),
        };
        Ok(Lod(bias))
    }
}

/// `--frames`: a positive whole number.
pub fn frames(t: &str) -> Result<u32, String> {
    positive(t, u32::MAX as u64).map(|v| v as u32)
}

/// `--fps`: frames per second, from [`brickcast_render::MIN_FPS`] to
/// [`brickcast_render::MAX_FPS`].
pub fn fps(t: &str) -> Result<f64, String> {
    let [f] = numbers::<1>(t)?;
    if !(brickcast_render::MIN_FPS..=brickcast_render::MAX_FPS).contains(&f) {
        return Err(format!(
            "must be between {} and {} frames per second",
            brickcast_render::MIN_FPS,
            brickcast_render::MAX_FPS
        ));
    }
    Ok(f)
}

/// `--axis`: `up` or a non-zero world direction `X,Y,Z`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Axis {
    Up,
    World([f64; 3]),
}

impl FromStr for Axis {
    type Err = String;
    fn from_str(s: &str) -> Result<Axis, String> {
        if s.trim().eq_ignore_ascii_case("up") {
            return Ok(Axis::Up);
        }
        let v = numbers::<3>(s).map_err(|e| format!("{e} (or `up`)"))?;
        if v.iter().all(|c| *c == 0.0) {
            return Err("the axis must not be the zero vector".into());
        }
        Ok(Axis::World(v))
    }
}

/// `--zoom`: finite and positive.
pub fn zoom(t: &str) -> Result<f64, String> {
    let [z] = numbers::<1>(t)?;
    brickcast_request::check_zoom(z)
}

/// An angle in degrees: finite, at most ±1e6.
pub fn angle(t: &str) -> Result<f64, String> {
    let [a] = numbers::<1>(t)?;
    brickcast_request::check_angle(a)
}

/// `R,G,B`: each in [0, 1].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Rgb(pub [f64; 3]);

impl FromStr for Rgb {
    type Err = String;
    fn from_str(s: &str) -> Result<Rgb, String> {
        brickcast_request::check_background(numbers::<3>(s)?).map(Rgb)
    }
}

/// `X0,X1,Y0,Y1,Z0,Z1`: finite, each low bound at most its high bound.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Crop(pub [f64; 6]);

impl FromStr for Crop {
    type Err = String;
    fn from_str(s: &str) -> Result<Crop, String> {
        let v = numbers::<6>(s)?;
        for (a, name) in ["X", "Y", "Z"].iter().enumerate() {
            if v[2 * a] > v[2 * a + 1] {
                return Err(format!("{name}0 must not be above {name}1"));
            }
        }
        Ok(Crop(v))
    }
}

/// `KA,KD,KS,SHININESS`: coefficients finite and non-negative, shininess positive.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ShadingParams(pub BlinnPhong);

impl FromStr for ShadingParams {
    type Err = String;
    fn from_str(s: &str) -> Result<ShadingParams, String> {
        brickcast_request::check_shading_params(numbers::<4>(s)?).map(ShadingParams)
    }
}

/// A byte count: `4096`, `64KiB`, `1.5GiB`, `100MB` (units B, K/KB, KiB, M/MB, MiB, G/GB, GiB,
/// T/TB, TiB, case-insensitive); at least one byte and at most `u64::MAX`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Bytes(pub u64);

impl FromStr for Bytes {
    type Err = String;
    fn from_str(s: &str) -> Result<Bytes, String> {
        brickcast_exec::parse_byte_size(s).map(Bytes)
    }
}

/// A duration with its unit, as humantime and most tools spell it: `2ms`, `500us` (or `µs`),
/// `100ns`, `0.01s`; non-negative and representable as a `Duration`. A bare number is refused
/// (is `1` a second or a millisecond?).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Latency(pub Duration);

impl FromStr for Latency {
    type Err = String;
    fn from_str(s: &str) -> Result<Latency, String> {
        let t = s.trim();
        if t.starts_with('-') {
            return Err("must not be negative".into());
        }
        let split = t
            .find(|c: char| !(c.is_ascii_digit() || c == '.'))
            .unwrap_or(t.len());
        let (num, unit) = t.split_at(split);
        let v: f64 = num
            .parse()
            .map_err(|_| "expected a duration such as 2ms, 500us or 0.01s".to_string())?;
        let secs = match unit.trim() {
            "" => return Err(format!("needs a unit: {num}s, {num}ms, {num}us or {num}ns")),
            "s" => v,
            "ms" => v * 1e-3,
            "us" | "µs" => v * 1e-6,
            "ns" => v * 1e-9,
            u => return Err(format!("unknown unit `{}` (use s, ms, us, ns)", clip(u))),
        };
        Duration::try_from_secs_f64(secs)
            .map(Latency)
            .map_err(|_| format!("too long (at most {} s)", u64::MAX))
    }
}

/// `--iso-threshold`: a finite number in data units.
pub fn iso_threshold(t: &str) -> Result<f64, String> {
    let v: f64 = t
        .trim()
        .parse()
        .map_err(|_| format!("`{t}` is not a number"))?;
    if !v.is_finite() {
        return Err("expected a finite value".into());
    }
    Ok(v)
}

/// `--attenuation`: in [0, 64].
pub fn attenuation(t: &str) -> Result<f64, String> {
    let v = t.trim().parse::<f64>().map_err(|_| "must be a number")?;
    brickcast_request::check_attenuation(v)
}

/// `--step`: positive and finite, and at least 2^-25: below that every ray of every volume
/// would take more than the 2^24 samples the renderer supports.
pub fn step(t: &str) -> Result<f64, String> {
    let v = t
        .trim()
        .parse::<f64>()
        .map_err(|_| "must be a positive number")?;
    brickcast_request::check_step(v)
}

/// `--perspective`: a field of view in (0, 180) degrees.
pub fn field_of_view(t: &str) -> Result<f64, String> {
    let v = t.trim().parse::<f64>().unwrap_or(f64::NAN);
    brickcast_request::check_field_of_view(v)
}

/// `--kernel`: a kernel this CPU can run.
pub fn kernel(t: &str) -> Result<Simd, String> {
    brickcast_request::check_kernel(t)
}
