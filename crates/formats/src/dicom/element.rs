//! Reading attribute values from a data set (the file's, or an item of a functional group
//! sequence), each failure a message naming the tag.

use dicom_core::header::HasLength;
use dicom_core::VR;
use dicom_object::{InMemDicomObject, Tag};

use super::message::tag_name;

/// A string attribute, trimmed; `None` when absent or empty.
pub(super) fn text(obj: &InMemDicomObject, tag: Tag) -> Option<String> {
    obj.element_opt(tag)
        .ok()
        .flatten()
        .and_then(|e| e.to_str().ok())
        .map(|s| s.trim_end_matches(['\0', ' ']).trim().to_string())
        .filter(|s| !s.is_empty())
}

/// The values of an element its writer left as UN (unknown VR) and dicom-rs as bytes, read as
/// the text of a decimal or integer string: `None` unless the element is UN.
fn un_numbers(e: &dicom_object::mem::InMemElement) -> Option<Result<Vec<f64>, String>> {
    if e.vr() != VR::UN {
        return None;
    }
    let bytes = e.to_bytes().ok()?;
    let text = String::from_utf8_lossy(&bytes);
    Some(
        text.trim_end_matches(['\0', ' '])
            .split('\\')
            .map(|v| {
                v.trim()
                    .parse::<f64>()
                    .map_err(|_| format!("{v:?} is not a number"))
            })
            .collect(),
    )
}

/// A numeric attribute with any number of values; `None` when absent or empty.
pub(super) fn floats(obj: &InMemDicomObject, tag: Tag) -> Result<Option<Vec<f64>>, String> {
    match obj.element_opt(tag) {
        Ok(Some(e)) if e.is_empty() => Ok(None),
        Ok(Some(e)) if e.vr() == VR::UN => un_numbers(e)
            .unwrap_or_else(|| Err("unreadable".into()))
            .map(Some)
            .map_err(|err| format!("{} is not a number: {err}", tag_name(tag))),
        Ok(Some(e)) => e
            .to_multi_float64()
            .map(Some)
            .map_err(|err| format!("{} is not a number: {err}", tag_name(tag))),
        _ => Ok(None),
    }
}

/// A numeric attribute of exactly `n` finite values; `None` when absent or empty.
pub(super) fn finite_n(
    obj: &InMemDicomObject,
    tag: Tag,
    n: usize,
) -> Result<Option<Vec<f64>>, String> {
    let Some(v) = floats(obj, tag)? else {
        return Ok(None);
    };
    if v.len() != n || v.iter().any(|x| !x.is_finite()) {
        return Err(format!(
            "{} has {} values{}, not {n} finite numbers",
            tag_name(tag),
            v.len(),
            if v.len() == n {
                " (not all finite)"
            } else {
                ""
            }
        ));
    }
    Ok(Some(v))
}

/// A numeric attribute of one finite value; `None` when absent or empty.
pub(super) fn one(obj: &InMemDicomObject, tag: Tag) -> Result<Option<f64>, String> {
    match floats(obj, tag)? {
        None => Ok(None),
        Some(v) if v.len() == 1 && v[0].is_finite() => Ok(Some(v[0])),
        Some(_) => Err(format!("{} is not one finite number", tag_name(tag))),
    }
}

/// An unsigned 16-bit attribute (US); `None` when absent or empty.
pub(super) fn u16_of(obj: &InMemDicomObject, tag: Tag) -> Result<Option<u16>, String> {
    match obj.element_opt(tag) {
        Ok(Some(e)) if e.is_empty() => Ok(None),
        Ok(Some(e)) => e
            .to_int::<u16>()
            .map(Some)
            .map_err(|err| format!("{} is not a 16-bit integer: {err}", tag_name(tag))),
        _ => Ok(None),
    }
}

/// Integer values of an attribute (US, SS, IS, OW…); `None` when absent or empty.
pub(super) fn ints(obj: &InMemDicomObject, tag: Tag) -> Result<Option<Vec<i64>>, String> {
    match obj.element_opt(tag) {
        Ok(Some(e)) if e.is_empty() => Ok(None),
        Ok(Some(e)) => e
            .to_multi_int::<i64>()
            .map(Some)
            .map_err(|err| format!("{} is not a list of integers: {err}", tag_name(tag))),
        _ => Ok(None),
    }
}

/// The items of a sequence attribute; `None` when absent, empty or not a sequence.
pub(super) fn items(obj: &InMemDicomObject, tag: Tag) -> Option<&[InMemDicomObject]> {
    obj.element_opt(tag)
        .ok()
        .flatten()
        .and_then(|e| e.items())
        .filter(|i| !i.is_empty())
}

/// The first item of a sequence attribute, if any.
pub(super) fn first_item(obj: &InMemDicomObject, tag: Tag) -> Option<&InMemDicomObject> {
    items(obj, tag).and_then(|i| i.first())
}
