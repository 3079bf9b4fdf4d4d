//! The planes of a multi-frame image: per-frame geometry from the functional groups of
//! enhanced images (PS3.3 C.7.6.16), or from GridFrameOffsetVector for RT dose (C.8.8.3).

use std::path::Path;

use brickcast_store::InputError;
use dicom_dictionary_std::tags;
use dicom_object::{InMemDicomObject, Tag};

use super::element::{finite_n, first_item, floats, items, one};
use super::header::pixel_spacing;
use super::message::{format_err, tag_name};
use super::values::{linear, ValueMap};

/// One plane of an image file (a z-slice of the volume): frame `frame` (0-based) of it, with
/// its geometry where the file gives it and its value map.
#[derive(Clone, Debug)]
pub(super) struct Plane {
    pub frame: u32,
    pub position: Option<[f64; 3]>,
    pub orientation: Option<[f64; 6]>,
    pub pixel_spacing: Option<[f64; 2]>,
    pub thickness: Option<f64>,
    pub between: Option<f64>,
    pub map: ValueMap,
}

/// The functional group item holding macro `seq` for frame `per`: the frame's own item when
/// it has it, else the shared item's.
fn group<'a>(
    per: Option<&'a InMemDicomObject>,
    shared: Option<&'a InMemDicomObject>,
    seq: Tag,
) -> Option<&'a InMemDicomObject> {
    per.and_then(|p| first_item(p, seq))
        .or_else(|| shared.and_then(|s| first_item(s, seq)))
}

/// The planes of every frame of a multi-frame file (or of a single-frame enhanced one).
pub(super) fn frame_planes(
    path: &Path,
    obj: &InMemDicomObject,
    frames: u32,
    file_map: &ValueMap,
) -> Result<Vec<Plane>, InputError> {
    let e = |what: String| format_err(path, what);
    let per_frame = items(obj, tags::PER_FRAME_FUNCTIONAL_GROUPS_SEQUENCE);
    let shared = first_item(obj, tags::SHARED_FUNCTIONAL_GROUPS_SEQUENCE);
    if let Some(p) = per_frame {
        if p.len() != frames as usize {
            return Err(e(format!(
                "{} has {} items for {frames} frames",
                tag_name(tags::PER_FRAME_FUNCTIONAL_GROUPS_SEQUENCE),
                p.len()
            )));
        }
    }
    // The file's own geometry: RT dose and other multi-frame images without functional
    // groups, or a default under them.
    let file_position = finite_n(obj, tags::IMAGE_POSITION_PATIENT, 3).map_err(e)?;
    let file_orientation = finite_n(obj, tags::IMAGE_ORIENTATION_PATIENT, 6).map_err(e)?;
    let file_spacing = pixel_spacing(path, obj)?;
    let offsets = floats(obj, tags::GRID_FRAME_OFFSET_VECTOR).map_err(e)?;
    if let Some(o) = &offsets {
        if o.len() != frames as usize || o.iter().any(|v| !v.is_finite()) {
            return Err(e(format!(
                "{} has {} values for {frames} frames",
                tag_name(tags::GRID_FRAME_OFFSET_VECTOR),
                o.len()
            )));
        }
    }
    let has_lut = first_item(obj, tags::MODALITY_LUT_SEQUENCE).is_some();
    let mut planes = Vec::with_capacity(frames as usize);
    for k in 0..frames {
        let fe = |what: String| e(format!("frame {} of {frames}: {what}", k + 1));
        let per = per_frame.map(|p| &p[k as usize]);
        let pos_item = group(per, shared, tags::PLANE_POSITION_SEQUENCE);
        let ori_item = group(per, shared, tags::PLANE_ORIENTATION_SEQUENCE);
        let measures = group(per, shared, tags::PIXEL_MEASURES_SEQUENCE);
        let transform = group(per, shared, tags::PIXEL_VALUE_TRANSFORMATION_SEQUENCE);
        let orientation = match ori_item {
            Some(i) => finite_n(i, tags::IMAGE_ORIENTATION_PATIENT, 6).map_err(fe)?,
            None => file_orientation.clone(),
        }
        .map(|v| [v[0], v[1], v[2], v[3], v[4], v[5]]);
        let position = match pos_item {
            Some(i) => finite_n(i, tags::IMAGE_POSITION_PATIENT, 3)
                .map_err(fe)?
                .map(|v| [v[0], v[1], v[2]]),
            None => match (&file_position, &offsets) {
                (Some(p), Some(o)) => Some(grid_position(path, p, orientation, o, k)?),
                (Some(p), None) if frames == 1 => Some([p[0], p[1], p[2]]),
                _ => None,
            },
        };
        let pixel_spacing = match measures {
            Some(m) => pixel_spacing(path, m)?.or(file_spacing),
            None => file_spacing,
        };
        let thickness = measures
            .and_then(|m| one(m, tags::SLICE_THICKNESS).ok().flatten())
            .or_else(|| one(obj, tags::SLICE_THICKNESS).ok().flatten());
        let between = measures
            .and_then(|m| one(m, tags::SPACING_BETWEEN_SLICES).ok().flatten())
            .or_else(|| one(obj, tags::SPACING_BETWEEN_SLICES).ok().flatten());
        // The Modality LUT of the file wins; else the frame's rescale, else the file's.
        let map = match transform {
            Some(t) if !has_lut => linear(t).map_err(fe)?,
            _ => file_map.clone(),
        };
        planes.push(Plane {
            frame: k,
            position,
            orientation,
            pixel_spacing,
            thickness,
            between,
            map,
        });
    }
    Ok(planes)
}

/// The position of frame `k` of an RT dose grid: GridFrameOffsetVector gives offsets along
/// the normal from ImagePositionPatient when its first value is 0 (type a), else the frames'
/// z coordinates, which the standard allows only for axial grids (type b).
fn grid_position(
    path: &Path,
    ipp: &[f64],
    orientation: Option<[f64; 6]>,
    offsets: &[f64],
    k: u32,
) -> Result<[f64; 3], InputError> {
    let o = offsets[k as usize];
    let Some(iop) = orientation else {
        return Err(format_err(
            path,
            format!(
                "{} needs {}",
                tag_name(tags::GRID_FRAME_OFFSET_VECTOR),
                tag_name(tags::IMAGE_ORIENTATION_PATIENT)
            ),
        ));
    };
    let (r, c) = ([iop[0], iop[1], iop[2]], [iop[3], iop[4], iop[5]]);
    let n = [
        r[1] * c[2] - r[2] * c[1],
        r[2] * c[0] - r[0] * c[2],
        r[0] * c[1] - r[1] * c[0],
    ];
    if offsets[0] == 0.0 {
        return Ok([ipp[0] + o * n[0], ipp[1] + o * n[1], ipp[2] + o * n[2]]);
    }
    if (n[2].abs() - 1.0).abs() > 1e-4 {
        return Err(format_err(
            path,
            format!(
                "{} gives z coordinates (its first value is not 0), but the grid is not axial",
                tag_name(tags::GRID_FRAME_OFFSET_VECTOR)
            ),
        ));
    }
    Ok([ipp[0], ipp[1], o])
}
