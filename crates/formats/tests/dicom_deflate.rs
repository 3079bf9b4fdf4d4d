//! Deflated data sets are walked as they inflate, so a deflate bomb — an element declaring
//! gigabytes, or data inflating past the bound — is refused before dicom-rs inflates it into
//! memory; a normal deflated file still converts.

mod dicom_common;
use std::io::Write;

use dicom_common::{open_default, read_all, u16s, Ds};
use dicom_dictionary_std::uids;

/// A DICOM file whose meta group names Deflated Explicit VR Little Endian and whose data set
/// is `dataset`, raw-deflated.
fn deflated_file(path: &std::path::Path, dataset: &[u8]) {
    let mut f = vec![0u8; 128];
    f.extend_from_slice(b"DICM");
    let ts = b"1.2.840.10008.1.2.1.99\0";
    f.extend_from_slice(&[0x02, 0x00, 0x10, 0x00, b'U', b'I']);
    f.extend_from_slice(&(ts.len() as u16).to_le_bytes());
    f.extend_from_slice(ts);
    let mut e = flate2::write::DeflateEncoder::new(Vec::new(), flate2::Compression::best());
    e.write_all(dataset).unwrap();
    f.extend_from_slice(&e.finish().unwrap());
    std::fs::write(path, f).unwrap();
}

fn refusal(dir: &std::path::Path) -> String {
    match open_default(dir) {
        Ok(mut s) => match read_all(&mut s) {
            Ok(_) => panic!("read without error"),
            Err(e) => e.to_string(),
        },
        Err(e) => e.to_string(),
    }
}

#[test]
fn an_element_declaring_gigabytes_in_a_deflated_set_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    // Rows 2, Columns 2, then Pixel Data (OB) declaring 4 GiB − 16.
    let mut ds = Vec::new();
    for (el, v) in [(0x0010u16, 2u16), (0x0011, 2)] {
        ds.extend_from_slice(&[0x28, 0x00]);
        ds.extend_from_slice(&el.to_le_bytes());
        ds.extend_from_slice(b"US");
        ds.extend_from_slice(&2u16.to_le_bytes());
        ds.extend_from_slice(&v.to_le_bytes());
    }
    ds.extend_from_slice(&[0xE0, 0x7F, 0x10, 0x00, b'O', b'B', 0, 0]);
    ds.extend_from_slice(&0xFFFF_FFF0u32.to_le_bytes());
    ds.extend_from_slice(&[0u8; 64]);
    deflated_file(&dir.path().join("bomb.dcm"), &ds);
    let e = refusal(dir.path());
    assert!(
        e.contains("bomb.dcm") && e.contains("inflates past 1024 MiB"),
        "{e}"
    );
    assert!(!e.contains('\n'));
}

#[test]
fn a_deflated_image_still_converts() {
    let dir = tempfile::tempdir().unwrap();
    Ds::image("1.2.7", 2, 2, 16, 12, false)
        .axial([0.0, 0.0, 0.0], [0.5, 0.5])
        .pixels16(&[1, 2, 3, 4])
        .write(
            &dir.path().join("d.dcm"),
            uids::DEFLATED_EXPLICIT_VR_LITTLE_ENDIAN,
        );
    let mut s = open_default(dir.path()).unwrap();
    assert_eq!(u16s(&read_all(&mut s).unwrap()), vec![1, 2, 3, 4]);
}
