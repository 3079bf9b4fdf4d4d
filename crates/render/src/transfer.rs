//! Transfer functions: from a normalised scalar s ∈ [0,1] to opacity and colour.
//!
//! Classification is post-interpolation: the interpolated value v becomes
//! `s = clamp((v − lo)/(hi − lo), 0, 1)`, then the transfer function gives opacity α(s) and
//! colour (or grey) g(s), and the opacity is corrected for the sample distance:
//! `α' = 1 − (1 − α)^(Δ / min spacing)`.

use std::io::Read;
use std::path::Path;

use crate::error::RenderError;

/// One control point of a piecewise-linear transfer function.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ControlPoint {
    /// Position in normalised scalar `s ∈ [0, 1]`.
    pub s: f64,
    pub opacity: f64,
    pub rgb: [f64; 3],
}

/// The closed set of transfer functions.
#[derive(Clone, Debug, PartialEq)]
pub enum TransferFunction {
    /// The paper's: α(s) = s, grey g(s) = s.
    Linear,
    /// Piecewise-linear opacity and colour through control points sorted by s (constant beyond
    /// the first and last). `grey` when every point has r = g = b, giving a grey image.
    Points {
        points: Vec<ControlPoint>,
        grey: bool,
    },
}

/// The largest transfer-function file [`TransferFunction::from_file`] reads: 1 MiB (tens of
/// thousands of control points; the kernel tabulates any function at 4097 points anyway).
pub const MAX_TF_FILE_BYTES: u64 = 1 << 20;

/// Names accepted by [`TransferFunction::named`].
pub const NAMED_MAPS: [&str; 6] = ["linear", "grey", "hot", "bone", "viridis", "coolwarm"];

fn ramp(colours: &[[f64; 3]]) -> Vec<ControlPoint> {
    let n = colours.len() - 1;
    colours
        .iter()
        .enumerate()
        .map(|(i, &rgb)| {
            let s = i as f64 / n as f64;
            ControlPoint { s, opacity: s, rgb }
        })
        .collect()
}

impl TransferFunction {
    /// The control points of the function (the linear map as its two end points).
    pub fn control_points(&self) -> Vec<ControlPoint> {
        match self {
            TransferFunction::Linear => vec![
                ControlPoint {
                    s: 0.0,
                    opacity: 0.0,
                    rgb: [0.0; 3],
                },
                ControlPoint {
                    s: 1.0,
                    opacity: 1.0,
                    rgb: [1.0; 3],
                },
            ],
            TransferFunction::Points { points, .. } => points.clone(),
        }
    }

    /// A named map: `linear` (the default), `grey` (same as linear, via the table path), and
    /// the colour maps `hot`, `bone`, `viridis`, `coolwarm`, all with opacity α(s) = s.
    pub fn named(name: &str) -> Option<TransferFunction> {
        let points = match name {
            "linear" => return Some(TransferFunction::Linear),
            "grey" | "gray" => ramp(&[[0.0; 3], [1.0; 3]]),
            "hot" => ramp(&[
                [0.0, 0.0, 0.0],
                [0.9, 0.0, 0.0],
                [1.0, 0.8, 0.0],
                [1.0, 1.0, 1.0],
            ]),
            "bone" => ramp(&[
                [0.0, 0.0, 0.0],
                [0.32, 0.32, 0.44],
                [0.65, 0.78, 0.78],
                [1.0, 1.0, 1.0],
            ]),
            "viridis" => ramp(&[
                [0.267, 0.005, 0.329],
                [0.229, 0.322, 0.546],
                [0.128, 0.567, 0.551],
                [0.369, 0.789, 0.383],
                [0.993, 0.906, 0.144],
            ]),
            "coolwarm" => ramp(&[[0.23, 0.30, 0.75], [0.87, 0.87, 0.87], [0.71, 0.02, 0.15]]),
            _ => return None,
        };
        let grey = points
            .iter()
            .all(|p| p.rgb[0] == p.rgb[1] && p.rgb[1] == p.rgb[2]);
        Some(TransferFunction::Points { points, grey })
    }

    /// Builds a point transfer function, checking the points.
    pub fn from_points(mut points: Vec<ControlPoint>) -> Result<TransferFunction, String> {
        if points.is_empty() {
            return Err("a transfer function needs at least one control point".into());
        }
        for p in &points {
            let ok = |v: f64| v.is_finite() && (0.0..=1.0).contains(&v);
            if !ok(p.s) || !ok(p.opacity) || !p.rgb.iter().all(|&c| ok(c)) {
                return Err(format!(
                    "control point {} {} {} {} {}: every number must be in [0, 1]",
                    p.s, p.opacity, p.rgb[0], p.rgb[1], p.rgb[2]
                ));
            }
        }
        if points.windows(2).any(|w| w[1].s < w[0].s) {
            return Err("control points must be sorted by position".into());
        }
        points.dedup_by(|b, a| a == b);
        let grey = points
            .iter()
            .all(|p| p.rgb[0] == p.rgb[1] && p.rgb[1] == p.rgb[2]);
        Ok(TransferFunction::Points { points, grey })
    }

    /// Reads a transfer-function file (format in `docs/rendering.md`): returns the function and
    /// the range its `range` line gives, if any. The file must be a regular file (a FIFO or a
    /// device is refused before it is opened, so reading never blocks or runs on without end)
    /// of at most [`MAX_TF_FILE_BYTES`].
    pub fn from_file(path: &Path) -> Result<(TransferFunction, Option<[f64; 2]>), RenderError> {
        let text = Self::read_file(path)?;
        Self::parse(&text).map_err(|what| RenderError::TransferFile {
            path: path.to_path_buf(),
            what,
        })
    }

    /// The text of a transfer-function file, read as [`TransferFunction::from_file`] reads it
    /// (a regular file of at most [`MAX_TF_FILE_BYTES`], UTF-8), not yet parsed: what a caller
    /// keeps to build the same function again without the file ([`TransferFunction::parse`]).
    pub fn read_file(path: &Path) -> Result<String, RenderError> {
        let fail = |what: String| RenderError::TransferFile {
            path: path.to_path_buf(),
            what,
        };
        let regular = |m: &std::fs::Metadata| {
            if m.is_file() {
                Ok(())
            } else {
                Err(fail(format!(
                    "it is {}, not a regular file",
                    brickcast_store::file_kind(&m.file_type())
                )))
            }
        };
        regular(&std::fs::metadata(path).map_err(|e| fail(e.to_string()))?)?;
        let file = std::fs::File::open(path).map_err(|e| fail(e.to_string()))?;
        // It may have been replaced between the two looks; check what was opened.
        regular(&file.metadata().map_err(|e| fail(e.to_string()))?)?;
        let mut bytes = Vec::new();
        file.take(MAX_TF_FILE_BYTES + 1)
            .read_to_end(&mut bytes)
            .map_err(|e| fail(e.to_string()))?;
        if bytes.len() as u64 > MAX_TF_FILE_BYTES {
            return Err(fail(format!(
                "larger than {} KiB, the most a transfer function file may hold",
                MAX_TF_FILE_BYTES / 1024
            )));
        }
        String::from_utf8(bytes).map_err(|_| fail("not UTF-8 text".into()))
    }

    /// Parses the text of a transfer-function file.
    pub fn parse(text: &str) -> Result<(TransferFunction, Option<[f64; 2]>), String> {
        let mut points = Vec::new();
        let mut range = None;
        for (n, line) in text.lines().enumerate() {
            let line = line.split('#').next().unwrap_or("").trim();
            if line.is_empty() {
                continue;
            }
            let words: Vec<&str> = line.split_whitespace().collect();
            let nums = |w: &[&str]| -> Result<Vec<f64>, String> {
                w.iter()
                    .map(|s| {
                        s.parse::<f64>()
                            .map_err(|_| format!("line {}: `{s}` is not a number", n + 1))
                    })
                    .collect()
            };
            if words[0] == "range" {
                let v = nums(&words[1..])?;
                if v.len() != 2 || !v.iter().all(|x| x.is_finite()) || v[0] >= v[1] {
                    return Err(format!("line {}: `range LO HI` needs LO < HI", n + 1));
                }
                range = Some([v[0], v[1]]);
                continue;
            }
            let v = nums(&words)?;
            let p = match v.len() {
                2 => ControlPoint {
                    s: v[0],
                    opacity: v[1],
                    rgb: [v[0]; 3],
                },
                3 => ControlPoint {
                    s: v[0],
                    opacity: v[1],
                    rgb: [v[2]; 3],
                },
                5 => ControlPoint {
                    s: v[0],
                    opacity: v[1],
                    rgb: [v[2], v[3], v[4]],
                },
                k => {
                    return Err(format!(
                        "line {}: expected `S OPACITY [GREY | R G B]`, found {k} numbers",
                        n + 1
                    ))
                }
            };
            let ok = |x: f64| x.is_finite() && (0.0..=1.0).contains(&x);
            if !ok(p.s) || !ok(p.opacity) || !p.rgb.iter().all(|&c| ok(c)) {
                return Err(format!("line {}: every number must be in [0, 1]", n + 1));
            }
            if points.last().is_some_and(|q: &ControlPoint| p.s < q.s) {
                return Err(format!(
                    "line {}: control points must be sorted by position",
                    n + 1
                ));
            }
            points.push(p);
        }
        let tf = Self::from_points(points)?;
        Ok((tf, range))
    }

    /// Whether the image is grey (one channel) under this function.
    pub fn is_grey(&self) -> bool {
        match self {
            TransferFunction::Linear => true,
            TransferFunction::Points { grey, .. } => *grey,
        }
    }

    /// Opacity α(s) and colour at s, in f64 (the definition the kernel's table approximates).
    pub fn eval(&self, s: f64) -> (f64, [f64; 3]) {
        match self {
            TransferFunction::Linear => (s, [s; 3]),
            TransferFunction::Points { points, .. } => {
                let first = points[0];
                let last = points[points.len() - 1];
                if s <= first.s {
                    return (first.opacity, first.rgb);
                }
                if s >= last.s {
                    return (last.opacity, last.rgb);
                }
                let i = points.partition_point(|p| p.s <= s);
                let (a, b) = (points[i - 1], points[i]);
                let t = if b.s > a.s {
                    (s - a.s) / (b.s - a.s)
                } else {
                    1.0
                };
                let l = |x: f64, y: f64| x + (y - x) * t;
                (
                    l(a.opacity, b.opacity),
                    [
                        l(a.rgb[0], b.rgb[0]),
                        l(a.rgb[1], b.rgb[1]),
                        l(a.rgb[2], b.rgb[2]),
                    ],
                )
            }
        }
    }
}

/// How samples along a ray combine.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum Compositing {
    /// Front-to-back emission–absorption with early termination.
    #[default]
    EmissionAbsorption,
    /// Maximum intensity projection of s.
    Mip,
    /// Minimum intensity projection of s (0 for a ray without samples).
    MinIp,
    /// Mean of s over the ray's samples (0 for a ray without samples).
    Average,
    /// napari's attenuated MIP: the largest `s·exp(−attenuation·(Σ s·step − 1))`, the sum
    /// over the samples so far (see [`crate::Classifier::with_attenuation`]).
    AttenuatedMip,
    /// Additive: colours accumulate as `1 − (1 − C)(1 − c)`, no early termination.
    Additive,
    /// Isosurface: the first crossing of a threshold along the ray (located between the two
    /// samples that bracket it), opaque and shaded by Blinn–Phong from the gradient there;
    /// rays that never cross are background (see [`crate::Classifier::with_iso_threshold`]).
    Iso,
}

/// The attenuation of [`Compositing::AttenuatedMip`] unless one is given (napari's default).
pub const DEFAULT_ATTENUATION: f64 = 0.05;
/// The largest attenuation accepted: `exp(attenuation)` stays finite in f32.
pub const MAX_ATTENUATION: f64 = 64.0;

impl Compositing {
    /// Whether rays stop before the end of their samples (emission–absorption once opaque,
    /// an isosurface at its hit): only then can bricks behind them be occluded.
    pub fn terminates_early(self) -> bool {
        matches!(self, Compositing::EmissionAbsorption | Compositing::Iso)
    }

    /// Whether the image is grey whatever the transfer function (the projections of `s`).
    pub fn always_grey(self) -> bool {
        matches!(
            self,
            Compositing::Mip
                | Compositing::MinIp
                | Compositing::Average
                | Compositing::AttenuatedMip
        )
    }
}

/// The value-to-s mapping: `s = clamp((v − lo)/(hi − lo), 0, 1)`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ValueRange {
    pub lo: f64,
    pub hi: f64,
}

impl ValueRange {
    /// The default range for data spanning `[vmin, vmax]`: `[min(0, vmin), vmax]`.
    pub fn default_for(vmin: f64, vmax: f64) -> ValueRange {
        ValueRange {
            lo: vmin.min(0.0),
            hi: vmax,
        }
    }

    /// s for value v, in f64. A degenerate range (hi ≤ lo) maps everything to 0.
    pub fn normalise(&self, v: f64) -> f64 {
        if self.hi <= self.lo {
            return 0.0;
        }
        ((v - self.lo) / (self.hi - self.lo)).clamp(0.0, 1.0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn file_error(path: &Path) -> String {
        match TransferFunction::from_file(path) {
            Err(e @ RenderError::TransferFile { .. }) => e.to_string(),
            other => panic!(
                "{}: expected a transfer-file error, got {other:?}",
                path.display()
            ),
        }
    }

    #[test]
    fn a_file_at_the_cap_is_read_and_one_byte_more_is_refused() {
        let d = tempfile::tempdir().unwrap();
        let p = d.path().join("big.tf");
        let mut text = String::from("0 0\n1 1\n");
        text.push_str(&"#".repeat(MAX_TF_FILE_BYTES as usize - text.len()));
        std::fs::write(&p, &text).unwrap();
        let (tf, range) = TransferFunction::from_file(&p).unwrap();
        assert!(tf.is_grey() && range.is_none());
        text.push('#');
        std::fs::write(&p, &text).unwrap();
        let e = file_error(&p);
        assert!(e.contains("larger than 1024 KiB"), "{e}");
    }

    #[test]
    fn devices_and_directories_are_refused_without_reading() {
        for (p, kind) in [("/dev/zero", "a character device"), ("/", "a directory")] {
            let e = file_error(Path::new(p));
            assert!(e.contains(kind) && e.contains("not a regular file"), "{e}");
        }
    }

    #[cfg(unix)]
    #[test]
    fn a_fifo_is_refused_without_blocking() {
        let d = tempfile::tempdir().unwrap();
        let p = d.path().join("map.tf");
        let st = std::process::Command::new("mkfifo")
            .arg(&p)
            .status()
            .unwrap();
        assert!(st.success(), "mkfifo failed");
        // Opening a FIFO without a writer would block: the check must come first.
        let e = file_error(&p);
        assert!(e.contains("a FIFO"), "{e}");
    }
}
