//! One series' planes made a volume: checked alike, sorted along the slice normal, gaps
//! checked, geometry defaulted where a single image lacks it, and the output type chosen.

use std::path::Path;
use std::sync::Arc;

use brickcast_store::{GeometryError, InputError, VolumeMeta, MAX_DIM};
use dicom_dictionary_std::tags;

use super::frames::Plane;
use super::header::ImageFile;
use super::message::{format_err, mm, tag_name};
use super::pixels::FrameReader;
use super::values::{integer_output, Output};
use super::{GAP_TOLERANCE_MM, GAP_TOLERANCE_REL};
use crate::InputOptions;

/// One z-slice: a plane of an image file.
#[derive(Clone, Debug)]
pub(super) struct Slice {
    pub file: Arc<ImageFile>,
    pub plane: Plane,
}

impl Slice {
    pub(super) fn path(&self) -> &Path {
        &self.file.path
    }

    /// The file, and the frame when the file has several: for messages about other slices.
    pub(super) fn name(&self) -> String {
        if self.file.frames > 1 {
            format!(
                "{} (frame {} of {})",
                self.file.path.display(),
                self.plane.frame + 1,
                self.file.frames
            )
        } else {
            self.file.path.display().to_string()
        }
    }

    /// An error about this slice: its file, and its frame when the file has several.
    pub(super) fn err(&self, what: impl Into<String>) -> InputError {
        let what = what.into();
        if self.file.frames > 1 {
            format_err(
                self.path(),
                format!(
                    "frame {} of {}: {what}",
                    self.plane.frame + 1,
                    self.file.frames
                ),
            )
        } else {
            format_err(self.path(), what)
        }
    }
}

/// A series made a volume: its slices in z order, the volume's description, the output.
pub(super) struct Built {
    pub slices: Vec<Slice>,
    pub meta: VolumeMeta,
    pub output: Output,
}

pub(super) fn dot(a: [f64; 3], b: [f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

fn cross(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

fn sub(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

fn unit(s: &Slice, v: [f64; 3], what: &str) -> Result<[f64; 3], InputError> {
    let n = dot(v, v).sqrt();
    if n.is_nan() || n <= 1e-6 {
        return Err(s.err(format!(
            "ImageOrientationPatient's {what} is not a direction"
        )));
    }
    Ok([v[0] / n, v[1] / n, v[2] / n])
}

/// Axial orientation: rows along +x, columns along +y.
const AXIAL: [f64; 6] = [1.0, 0.0, 0.0, 0.0, 1.0, 0.0];

/// Geometry for what the standard lets go without it, each default noted: a single image
/// (secondary captures, scanned films) gets the origin at 0, axial orientation and 1 mm
/// pixels (or the raw options' spacing); the frames of one multi-frame file without
/// positions are stacked in file order at its slice spacing (SpacingBetweenSlices, else
/// SliceThickness), from the origin.
fn default_geometry(slices: &mut [Slice], opts: &InputOptions, notes: &mut Vec<String>) {
    let one_file = slices.iter().all(|s| Arc::ptr_eq(&s.file, &slices[0].file));
    let stack = slices.len() > 1 && one_file && slices.iter().all(|s| s.plane.position.is_none());
    if slices.len() != 1 && !stack {
        return;
    }
    let name = slices[0].path().display().to_string();
    let sp = opts.raw.spacing.unwrap_or([1.0; 3]);
    let usable = |p: &Option<[f64; 2]>| p.is_some_and(|v| v.iter().all(|&x| x > 0.0));
    let first = &slices[0].plane;
    if !usable(&first.pixel_spacing) {
        let had = match first.pixel_spacing {
            Some(v) => format!(
                "{} {}\\{} is not positive",
                tag_name(tags::PIXEL_SPACING),
                mm(v[0]),
                mm(v[1])
            ),
            None => format!("no {}", tag_name(tags::PIXEL_SPACING)),
        };
        notes.push(format!(
            "{name}: {had}: spacing {}x{}",
            mm(sp[0]),
            mm(sp[1])
        ));
    }
    if first.position.is_none() && !stack {
        notes.push(format!(
            "{name}: no {}: origin 0,0,0",
            tag_name(tags::IMAGE_POSITION_PATIENT)
        ));
    }
    let dz = first_spacing(&slices[0], opts);
    if stack {
        notes.push(format!(
            "{name}: no {} for its {} frames: stacked in file order, {} mm apart",
            tag_name(tags::IMAGE_POSITION_PATIENT),
            slices.len(),
            mm(dz)
        ));
    }
    for s in slices.iter_mut() {
        let p = &mut s.plane;
        if !usable(&p.pixel_spacing) {
            p.pixel_spacing = Some([sp[1], sp[0]]);
        }
        let o = *p.orientation.get_or_insert(AXIAL);
        if p.position.is_none() {
            let n = cross([o[0], o[1], o[2]], [o[3], o[4], o[5]]);
            let k = if stack { p.frame as f64 * dz } else { 0.0 };
            p.position = Some([k * n[0], k * n[1], k * n[2]]);
        }
    }
}

/// Position, orientation and pixel spacing of a slice.
type Geometry = ([f64; 3], [f64; 6], [f64; 2]);

/// The geometry every slice of a series of several must have.
fn require_geometry(s: &Slice, n: usize) -> Result<Geometry, InputError> {
    let missing = |tag| {
        s.err(format!(
            "missing {}: {n} images need it to make a volume",
            tag_name(tag)
        ))
    };
    let p = &s.plane;
    Ok((
        p.position
            .ok_or_else(|| missing(tags::IMAGE_POSITION_PATIENT))?,
        p.orientation
            .ok_or_else(|| missing(tags::IMAGE_ORIENTATION_PATIENT))?,
        p.pixel_spacing
            .ok_or_else(|| missing(tags::PIXEL_SPACING))?,
    ))
}

/// Sorts and checks the slices of one series, and chooses the output type.
pub(super) fn build(
    mut slices: Vec<Slice>,
    opts: &InputOptions,
    notes: &mut Vec<String>,
    reader: &mut FrameReader,
) -> Result<Built, InputError> {
    let n = slices.len();
    if n as u64 > MAX_DIM {
        return Err(InputError::Geometry {
            path: slices[0].path().to_path_buf(),
            source: GeometryError::TooLarge(n as u64),
        });
    }
    default_geometry(&mut slices, opts, notes);
    let f = slices[0].clone();
    let (_, fo, fs) = require_geometry(&f, n)?;
    if fs.iter().any(|&v| v <= 0.0) {
        return Err(f.err(format!(
            "PixelSpacing {}\\{} is not positive",
            mm(fs[0]),
            mm(fs[1])
        )));
    }
    for s in &slices[1..] {
        let (_, so, ss) = require_geometry(s, n)?;
        if s.file.layout != f.file.layout {
            return Err(s.err(format!(
                "{}, but {} has {}: every slice must have the same size and type",
                s.file.layout.describe(),
                f.name(),
                f.file.layout.describe()
            )));
        }
        if so.iter().zip(&fo).any(|(a, b)| (a - b).abs() > 1e-4) {
            return Err(s.err(format!(
                "ImageOrientationPatient differs from {}'s: the slices are not parallel",
                f.name()
            )));
        }
        let d = (ss[0] - fs[0]).abs().max((ss[1] - fs[1]).abs());
        if d > 1e-4 * fs[0].max(fs[1]) {
            return Err(s.err(format!(
                "PixelSpacing {}\\{} differs from {}'s {}\\{}",
                mm(ss[0]),
                mm(ss[1]),
                f.name(),
                mm(fs[0]),
                mm(fs[1])
            )));
        }
    }
    let row = unit(&f, [fo[0], fo[1], fo[2]], "row direction")?;
    let col = unit(&f, [fo[3], fo[4], fo[5]], "column direction")?;
    let normal = unit(&f, cross(row, col), "normal (row × column)")?;
    // Oblique slices are converted in their own index frame, as every input is: said once.
    notes.extend(brickcast_store::input::rotation_note(
        "ImageOrientationPatient",
        &[row, col, normal],
    ));
    let pos = |s: &Slice| s.plane.position.unwrap_or_default();
    slices.sort_by(|a, b| {
        dot(pos(a), normal)
            .total_cmp(&dot(pos(b), normal))
            .then_with(|| a.path().cmp(b.path()))
            .then_with(|| a.plane.frame.cmp(&b.plane.frame))
    });
    let first = &slices[0];
    let origin = pos(first);
    // In-plane shifts (a tilted gantry) would shear the volume: refuse them.
    let shift_tol = GAP_TOLERANCE_MM.max(0.01 * fs[0].min(fs[1]));
    for s in &slices[1..] {
        let d = sub(pos(s), origin);
        let (u, v) = (dot(d, row), dot(d, col));
        if u.abs() > shift_tol || v.abs() > shift_tol {
            return Err(s.err(format!(
                "ImagePositionPatient is shifted {} mm along the rows and {} mm along the \
                 columns from {}: the slices do not stack (tilted gantry?)",
                mm(u),
                mm(v),
                first.name()
            )));
        }
    }
    let dz = if n == 1 {
        first_spacing(first, opts)
    } else {
        even_spacing(&slices, normal)?
    };
    let spacing = [fs[1], fs[0], dz];
    if spacing.iter().any(|v| !v.is_finite() || *v <= 0.0) {
        return Err(InputError::Geometry {
            path: first.path().to_path_buf(),
            source: GeometryError::Spacing(spacing[0], spacing[1], spacing[2]),
        });
    }
    let output = choose_output(&slices, reader)?;
    let layout = first.file.layout;
    let meta = VolumeMeta {
        dims: [layout.cols as u64, layout.rows as u64, n as u64],
        voxel_type: output.voxel_type(),
        spacing,
        origin,
    };
    Ok(Built {
        slices,
        meta,
        output,
    })
}

/// The slice spacing of a single image: SpacingBetweenSlices, else SliceThickness, else the
/// raw options' z spacing, else 1.
fn first_spacing(s: &Slice, opts: &InputOptions) -> f64 {
    s.plane
        .between
        .or(s.plane.thickness)
        .filter(|v| v.is_finite() && *v > 0.0)
        .or(opts.raw.spacing.map(|s| s[2]))
        .unwrap_or(1.0)
}

/// The mean gap between sorted slices, refusing slices at one position and uneven gaps.
fn even_spacing(slices: &[Slice], normal: [f64; 3]) -> Result<f64, InputError> {
    let n = slices.len();
    let d: Vec<f64> = slices
        .iter()
        .map(|s| dot(s.plane.position.unwrap_or_default(), normal))
        .collect();
    let gaps: Vec<f64> = d.windows(2).map(|w| w[1] - w[0]).collect();
    for (i, &gap) in gaps.iter().enumerate() {
        if gap <= GAP_TOLERANCE_MM {
            return Err(slices[i + 1].err(format!(
                "at the same position as {} ({} mm along the normal): one series holds one \
                 slice per position",
                slices[i].name(),
                mm(d[i + 1])
            )));
        }
    }
    // Gaps are checked against the median gap, so the message names the odd one out.
    let mut sorted = gaps.clone();
    sorted.sort_by(f64::total_cmp);
    let median = sorted[sorted.len() / 2];
    let tol = GAP_TOLERANCE_MM.max(GAP_TOLERANCE_REL * median);
    for (i, &gap) in gaps.iter().enumerate() {
        if (gap - median).abs() > tol {
            return Err(slices[i + 1].err(format!(
                "uneven slice spacing: gap of {} mm from {}, but the median gap is {} mm \
                 (tolerance {} mm); brickcast needs evenly spaced slices",
                mm(gap),
                slices[i].name(),
                mm(median),
                mm(tol)
            )));
        }
    }
    // Every gap is within the tolerance: the spacing is their mean.
    Ok((d[n - 1] - d[0]) / (n - 1) as f64)
}

/// The output type: the first of i16, u16 holding every output value when all are integers —
/// from the declared ranges (BitsStored through each slice's map) first, from a pass over the
/// pixels only when those do not fit — else f32, refused when a value would overflow it.
fn choose_output(slices: &[Slice], reader: &mut FrameReader) -> Result<Output, InputError> {
    let range = |s: &Slice, lo: f64, hi: f64| s.plane.map.range(lo, hi);
    let fold = |acc: (f64, f64), r: (f64, f64)| (acc.0.min(r.0), acc.1.max(r.1));
    let empty = (f64::INFINITY, f64::NEG_INFINITY);
    let declared = slices.iter().fold(empty, |acc, s| {
        let (lo, hi) = s.file.layout.stored_range();
        fold(acc, range(s, lo, hi))
    });
    if !slices.iter().all(|s| s.plane.map.integer()) {
        for s in slices {
            let (lo, hi) = s.file.layout.stored_range();
            let (a, b) = range(s, lo, hi);
            if !Output::F32.holds(a, b) {
                return Err(s.err(overflow(s, (lo, hi))));
            }
        }
        return Ok(Output::F32);
    }
    if let Some(o) = integer_output(declared.0, declared.1) {
        return Ok(o);
    }
    let mut actual = empty;
    let mut stored = Vec::new();
    for s in slices {
        reader.stored_values(s, &mut stored)?;
        let lo = stored.iter().copied().min().unwrap_or(0) as f64;
        let hi = stored.iter().copied().max().unwrap_or(0) as f64;
        let r = range(s, lo, hi);
        if !Output::F32.holds(r.0, r.1) {
            return Err(s.err(overflow(s, (lo, hi))));
        }
        actual = fold(actual, r);
    }
    Ok(integer_output(actual.0, actual.1).unwrap_or(Output::F32))
}

/// The message for output values past f32.
fn overflow(s: &Slice, (lo, hi): (f64, f64)) -> String {
    let (a, b) = s.plane.map.range(lo, hi);
    format!(
        "{} map stored values {}..{} to {}..{}, past the range of f32 (±3.4e38): refused \
         rather than written as infinity",
        s.plane.map.describe(),
        mm(lo),
        mm(hi),
        mm(a),
        mm(b)
    )
}
