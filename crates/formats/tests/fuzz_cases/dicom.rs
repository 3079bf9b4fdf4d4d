//! The DICOM cases of `zarr_tiff_fuzz.rs`: images written with dicom-object, mutated in
//! their header and pixel data.

use super::*;

/// A valid small DICOM image: 16-bit grey, one or three frames, in one of four transfer
/// syntaxes.
pub(super) fn dicom_bytes(rng: &mut Rng) -> Vec<u8> {
    use dicom_core::value::PixelFragmentSequence;
    use dicom_core::{DataElement, PrimitiveValue, VR};
    use dicom_dictionary_std::{tags, uids};
    use dicom_object::{FileMetaTableBuilder, InMemDicomObject};

    let (rows, cols) = (rng.range(1, 9) as u16, rng.range(1, 9) as u16);
    let frames = if rng.chance(30) { 3u16 } else { 1 };
    let mut o = InMemDicomObject::new_empty();
    let mut put = |tag, vr, v: PrimitiveValue| o.put(DataElement::new(tag, vr, v));
    put(tags::SOP_CLASS_UID, VR::UI, uids::CT_IMAGE_STORAGE.into());
    put(tags::SOP_INSTANCE_UID, VR::UI, "1.2.3.4".into());
    put(tags::SERIES_INSTANCE_UID, VR::UI, "1.2.3".into());
    put(tags::SAMPLES_PER_PIXEL, VR::US, PrimitiveValue::from(1u16));
    put(
        tags::PHOTOMETRIC_INTERPRETATION,
        VR::CS,
        "MONOCHROME2".into(),
    );
    put(tags::ROWS, VR::US, PrimitiveValue::from(rows));
    put(tags::COLUMNS, VR::US, PrimitiveValue::from(cols));
    put(tags::BITS_ALLOCATED, VR::US, PrimitiveValue::from(16u16));
    put(tags::BITS_STORED, VR::US, PrimitiveValue::from(12u16));
    put(tags::HIGH_BIT, VR::US, PrimitiveValue::from(11u16));
    put(
        tags::PIXEL_REPRESENTATION,
        VR::US,
        PrimitiveValue::from(0u16),
    );
    put(tags::IMAGE_POSITION_PATIENT, VR::DS, "0\\0\\0".into());
    put(
        tags::IMAGE_ORIENTATION_PATIENT,
        VR::DS,
        "1\\0\\0\\0\\1\\0".into(),
    );
    put(tags::PIXEL_SPACING, VR::DS, "0.5\\0.5".into());
    put(tags::RESCALE_SLOPE, VR::DS, "1".into());
    put(tags::RESCALE_INTERCEPT, VR::DS, "-1024".into());
    if frames > 1 {
        put(tags::NUMBER_OF_FRAMES, VR::IS, "3".into());
        put(tags::SLICE_THICKNESS, VR::DS, "2".into());
    }
    let n = rows as usize * cols as usize;
    let px: Vec<u16> = (0..n * frames as usize)
        .map(|i| (i * 37 % 4096) as u16)
        .collect();
    let ts = match rng.below(4) {
        0 => uids::IMPLICIT_VR_LITTLE_ENDIAN,
        1 => uids::DEFLATED_EXPLICIT_VR_LITTLE_ENDIAN,
        2 => uids::RLE_LOSSLESS,
        _ => uids::EXPLICIT_VR_LITTLE_ENDIAN,
    };
    if ts == uids::RLE_LOSSLESS {
        // Two segments (high bytes, low bytes) of literal runs per frame.
        let frags = px
            .chunks(n)
            .map(|f| {
                let mut segs: Vec<Vec<u8>> = Vec::new();
                for hi in [true, false] {
                    let bytes: Vec<u8> = f
                        .iter()
                        .map(|v| if hi { (v >> 8) as u8 } else { *v as u8 })
                        .collect();
                    let mut seg = Vec::new();
                    for run in bytes.chunks(128) {
                        seg.push((run.len() - 1) as u8);
                        seg.extend_from_slice(run);
                    }
                    if seg.len() % 2 == 1 {
                        seg.push(0);
                    }
                    segs.push(seg);
                }
                let mut frame = vec![0u8; 64];
                frame[0..4].copy_from_slice(&2u32.to_le_bytes());
                frame[4..8].copy_from_slice(&64u32.to_le_bytes());
                frame[8..12].copy_from_slice(&(64 + segs[0].len() as u32).to_le_bytes());
                for s in segs {
                    frame.extend(s);
                }
                frame
            })
            .collect::<Vec<_>>();
        let seq = PixelFragmentSequence::new(Vec::<u32>::new(), frags);
        o.put(DataElement::new(tags::PIXEL_DATA, VR::OB, seq));
    } else {
        o.put(DataElement::new(
            tags::PIXEL_DATA,
            VR::OW,
            PrimitiveValue::U16(px.into()),
        ));
    }
    let f = o
        .with_meta(FileMetaTableBuilder::new().transfer_syntax(ts))
        .unwrap();
    let mut out = Vec::new();
    f.write_all(&mut out).unwrap();
    out
}

/// One mutation of a DICOM file's bytes after the preamble.
pub(super) fn mutate_dicom(rng: &mut Rng, b: &mut Vec<u8>) {
    if b.len() <= 136 {
        return;
    }
    let at = rng.range(132, b.len() as u64 - 4) as usize;
    match rng.below(4) {
        0 => {
            // A 32-bit field (a long length, an RLE offset, a count) set to an interesting value.
            let was = u32::from_le_bytes(b[at..at + 4].try_into().unwrap()) as u64;
            let v = interesting(rng, was) as u32;
            b[at..at + 4].copy_from_slice(&v.to_le_bytes());
        }
        1 => {
            // A 16-bit field (a short length, Rows, Columns, BitsAllocated).
            let was = u16::from_le_bytes(b[at..at + 2].try_into().unwrap()) as u64;
            let v = interesting(rng, was) as u16;
            b[at..at + 2].copy_from_slice(&v.to_le_bytes());
        }
        2 => {
            for _ in 0..rng.range(1, 8) {
                let i = rng.range(132, b.len() as u64 - 1) as usize;
                b[i] ^= 1 << rng.below(8);
            }
        }
        _ => b.truncate(at),
    }
}

#[test]
fn unmutated_dicom_cases_convert() {
    // The fuzzer's DICOM files are valid before mutation: every syntax, one or three frames.
    let dir = tempfile::tempdir().unwrap();
    let mut rng = Rng::new(11);
    for i in 0..24 {
        let d = dir.path().join(format!("ok_{i}"));
        std::fs::create_dir(&d).unwrap();
        std::fs::write(d.join("a.dcm"), dicom_bytes(&mut rng)).unwrap();
        convert(&d).unwrap_or_else(|e| panic!("case {i}: {e}"));
    }
}
