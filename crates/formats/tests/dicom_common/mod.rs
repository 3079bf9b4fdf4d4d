//! What the DICOM tests beyond `dicom_input.rs` share: images built with dicom-object's
//! in-memory API, written under a transfer syntax, and checks of one-line errors.

#![allow(dead_code)]

use std::path::Path;

use brickcast_formats::dicom::{open_dicom, DicomSource};
use brickcast_formats::{InputError, InputOptions, VolumeSource};
#[allow(unused_imports)] // not every test binary that includes this module uses it
pub use brickcast_testkit::one_line_error;
use dicom_core::value::{DataSetSequence, PixelFragmentSequence};
use dicom_core::{DataElement, PrimitiveValue, Tag, VR};
use dicom_dictionary_std::{tags, uids};
use dicom_object::{FileMetaTableBuilder, InMemDicomObject};

/// A data set being built.
pub struct Ds(pub InMemDicomObject);

pub fn ds_text(v: &[f64]) -> String {
    v.iter()
        .map(|x| format!("{x}"))
        .collect::<Vec<_>>()
        .join("\\")
}

impl Ds {
    pub fn new() -> Ds {
        Ds(InMemDicomObject::new_empty())
    }

    pub fn str(mut self, tag: Tag, vr: VR, v: &str) -> Ds {
        self.0
            .put(DataElement::new(tag, vr, PrimitiveValue::from(v)));
        self
    }

    pub fn ds(self, tag: Tag, v: &[f64]) -> Ds {
        let t = ds_text(v);
        self.str(tag, VR::DS, &t)
    }

    pub fn us(mut self, tag: Tag, v: u16) -> Ds {
        self.0
            .put(DataElement::new(tag, VR::US, PrimitiveValue::from(v)));
        self
    }

    pub fn us_multi(mut self, tag: Tag, v: &[u16]) -> Ds {
        self.0
            .put(DataElement::new(tag, VR::US, PrimitiveValue::U16(v.into())));
        self
    }

    pub fn seq(mut self, tag: Tag, items: Vec<Ds>) -> Ds {
        let items: Vec<InMemDicomObject> = items.into_iter().map(|d| d.0).collect();
        self.0
            .put(DataElement::new(tag, VR::SQ, DataSetSequence::from(items)));
        self
    }

    pub fn without(mut self, tag: Tag) -> Ds {
        self.0.remove_element(tag);
        self
    }

    /// A grey image: `rows` × `cols` of `bits` allocated, `stored` stored.
    pub fn image(series: &str, rows: u16, cols: u16, bits: u16, stored: u16, signed: bool) -> Ds {
        Ds::new()
            .str(tags::SOP_CLASS_UID, VR::UI, uids::CT_IMAGE_STORAGE)
            .str(tags::SOP_INSTANCE_UID, VR::UI, &format!("{series}.1"))
            .str(tags::MODALITY, VR::CS, "CT")
            .str(tags::SERIES_INSTANCE_UID, VR::UI, series)
            .us(tags::SAMPLES_PER_PIXEL, 1)
            .str(tags::PHOTOMETRIC_INTERPRETATION, VR::CS, "MONOCHROME2")
            .us(tags::ROWS, rows)
            .us(tags::COLUMNS, cols)
            .us(tags::BITS_ALLOCATED, bits)
            .us(tags::BITS_STORED, stored)
            .us(tags::HIGH_BIT, stored - 1)
            .us(tags::PIXEL_REPRESENTATION, signed as u16)
    }

    /// Axial geometry: position, orientation, pixel spacing.
    pub fn axial(self, pos: [f64; 3], ps: [f64; 2]) -> Ds {
        self.ds(tags::IMAGE_POSITION_PATIENT, &pos)
            .ds(
                tags::IMAGE_ORIENTATION_PATIENT,
                &[1.0, 0.0, 0.0, 0.0, 1.0, 0.0],
            )
            .ds(tags::PIXEL_SPACING, &ps)
    }

    /// Native 16-bit pixel data (every frame, one after another).
    pub fn pixels16(mut self, v: &[u16]) -> Ds {
        self.0.put(DataElement::new(
            tags::PIXEL_DATA,
            VR::OW,
            PrimitiveValue::U16(v.into()),
        ));
        self
    }

    /// Native 8-bit (or any byte) pixel data.
    pub fn pixel_bytes(mut self, v: &[u8]) -> Ds {
        self.0.put(DataElement::new(
            tags::PIXEL_DATA,
            VR::OB,
            PrimitiveValue::U8(v.into()),
        ));
        self
    }

    /// Encapsulated pixel data: one fragment each.
    pub fn fragments(mut self, frags: Vec<Vec<u8>>) -> Ds {
        let seq = PixelFragmentSequence::new(Vec::<u32>::new(), frags);
        self.0.put(DataElement::new(tags::PIXEL_DATA, VR::OB, seq));
        self
    }

    pub fn write(self, path: &Path, ts: &str) {
        let f = self
            .0
            .with_meta(FileMetaTableBuilder::new().transfer_syntax(ts))
            .unwrap();
        f.write_to_file(path).unwrap();
    }
}

/// RLE Lossless of one frame of 16-bit samples: two segments (high bytes, low bytes), each as
/// literal runs of up to 128 bytes.
pub fn rle16(px: &[u16]) -> Vec<u8> {
    let segs: Vec<Vec<u8>> = [8u32, 0]
        .iter()
        .map(|&shift| {
            let bytes: Vec<u8> = px.iter().map(|&v| (v >> shift) as u8).collect();
            let mut out = Vec::new();
            for run in bytes.chunks(128) {
                out.push((run.len() - 1) as u8);
                out.extend_from_slice(run);
            }
            if out.len() % 2 == 1 {
                out.push(0x80);
            }
            out
        })
        .collect();
    let mut frame = vec![0u8; 64];
    frame[..4].copy_from_slice(&2u32.to_le_bytes());
    frame[4..8].copy_from_slice(&64u32.to_le_bytes());
    frame[8..12].copy_from_slice(&(64 + segs[0].len() as u32).to_le_bytes());
    for s in segs {
        frame.extend(s);
    }
    frame
}

pub fn open_default(p: &Path) -> Result<DicomSource, InputError> {
    open_dicom(p, &InputOptions::default())
}

/// Every slice of a source, concatenated.
pub fn read_all(src: &mut dyn VolumeSource) -> Result<Vec<u8>, InputError> {
    let n = src.meta().slice_bytes();
    let mut out = vec![0u8; n * src.meta().dims[2] as usize];
    for s in out.chunks_exact_mut(n) {
        src.read_slice(s)?;
    }
    Ok(out)
}

/// Little-endian i16 voxels.
pub fn i16s(b: &[u8]) -> Vec<i16> {
    b.chunks_exact(2)
        .map(|c| i16::from_le_bytes([c[0], c[1]]))
        .collect()
}

/// Little-endian u16 voxels.
pub fn u16s(b: &[u8]) -> Vec<u16> {
    b.chunks_exact(2)
        .map(|c| u16::from_le_bytes([c[0], c[1]]))
        .collect()
}

/// Little-endian f32 voxels.
pub fn f32s(b: &[u8]) -> Vec<f32> {
    b.chunks_exact(4)
        .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]))
        .collect()
}
