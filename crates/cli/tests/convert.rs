//! End-to-end tests of `brickcast convert` from every input format: the same store and image
//! whatever the format or byte order, and rendering a volume file directly equals rendering its
//! converted store.

mod common;

use std::path::{Path, PathBuf};

use common::*;

/// Writes `vol` in every input format into `dir`; returns (label, path, extra args).
fn write_all_formats(dir: &Path, vol: &Volume) -> Vec<(&'static str, PathBuf, Vec<String>)> {
    let raw_args = |order: &str| {
        strings(&[
            "--dims",
            &vol.dims_arg(),
            "--dtype",
            "u16",
            "--spacing",
            &vol.spacing_arg(),
            "--byte-order",
            order,
        ])
    };
    vec![
        (
            "raw little",
            write(dir, "vol_le.raw", vol.bytes_le()),
            raw_args("little"),
        ),
        (
            "raw big",
            write(dir, "vol_be.raw", vol.bytes_be()),
            raw_args("big"),
        ),
        (
            "nrrd raw",
            write(dir, "vol.nrrd", vol.nrrd(Encoding::Raw, Endian::Little)),
            vec![],
        ),
        (
            "nrrd gzip big",
            write(dir, "volgz.nrrd", vol.nrrd(Encoding::Gzip, Endian::Big)),
            vec![],
        ),
        (
            "nhdr",
            write(dir, "vol.nhdr", vol.nhdr("vol_le.raw")),
            vec![],
        ),
        (
            "mhd",
            write(dir, "vol.mhd", vol.metaimage(Some("vol_le.raw"))),
            vec![],
        ),
        ("mha", write(dir, "vol.mha", vol.metaimage(None)), vec![]),
        ("nifti", write(dir, "vol.nii", vol.nifti()), vec![]),
        (
            "nifti gzip",
            write(dir, "volgz.nii.gz", gzip_bytes(&vol.nifti())),
            vec![],
        ),
    ]
}

#[test]
fn raw_in_either_byte_order_gives_the_same_store_and_image() {
    let c = Case::new();
    let vol = Volume::blob([20, 17, 12], [1.0, 1.0, 1.0]);
    let formats = write_all_formats(&c.input, &vol);
    let mut images = Vec::new();
    let mut stores = Vec::new();
    for (label, path, extra) in formats.iter().filter(|f| f.0.starts_with("raw")) {
        let store = c.out(&format!("{}.bcs", label.replace(' ', "_")));
        convert_to(path, &store, extra);
        let j = info_json(&store);
        assert_eq!(j["voxel_type"], "u16", "{label}: {j:#}");
        let max = vol.max();
        assert_eq!(json_f64(&j, "value_max"), max, "{label}: {j:#}");
        stores.push(std::fs::read(&store).unwrap());
        images.push(render_to(
            &store,
            &c.out(&format!("{}.png", label.replace(' ', "_"))),
            &[],
        ));
    }
    assert_eq!(images.len(), 2);
    assert!(
        images[0] == images[1],
        "little- and big-endian raw render differently"
    );
    assert!(
        stores[0] == stores[1],
        "little- and big-endian raw give different stores"
    );
}

#[test]
fn every_input_format_gives_the_same_store_and_image() {
    let c = Case::new();
    let vol = Volume::blob([20, 17, 12], [1.5, 1.0, 2.0]);
    let formats = write_all_formats(&c.input, &vol);
    let mut reference: Option<(&str, serde_json::Value, Vec<u8>)> = None;
    for (label, path, extra) in &formats {
        let store = c.out(&format!("{}.bcs", label.replace(' ', "_")));
        convert_to(path, &store, extra);
        let mut j = info_json(&store);
        j.as_object_mut().unwrap().remove("path");
        assert_eq!(j["dims"], serde_json::json!(vol.dims), "{label}: {j:#}");
        assert_eq!(
            j["spacing"],
            serde_json::json!(vol.spacing),
            "{label}: {j:#}"
        );
        assert_eq!(j["voxel_type"], "u16", "{label}: {j:#}");
        let png = render_to(
            &store,
            &c.out(&format!("{}.png", label.replace(' ', "_"))),
            &[],
        );
        match &reference {
            None => reference = Some((label, j, png)),
            Some((ref_label, ref_j, ref_png)) => {
                assert_eq!(&j, ref_j, "info --json of {label} vs {ref_label}");
                assert!(
                    png == *ref_png,
                    "{label} renders differently from {ref_label}"
                );
            }
        }
    }
}

#[test]
fn rendering_a_volume_file_equals_rendering_its_converted_store() {
    let c = Case::new();
    let vol = Volume::blob([20, 17, 12], [1.5, 1.0, 2.0]);
    let formats = write_all_formats(&c.input, &vol);
    for (label, path, extra) in formats
        .iter()
        .filter(|f| ["raw little", "raw big", "nrrd gzip big", "mhd"].contains(&f.0))
    {
        let tag = label.replace(' ', "_");
        let store = c.out(&format!("{tag}.bcs"));
        convert_to(path, &store, extra);
        let from_store = render_to(&store, &c.out(&format!("{tag}_store.png")), &[]);
        let mut direct_args: Vec<&str> = vec!["--brick", "8"];
        direct_args.extend(extra.iter().map(String::as_str));
        let direct = render_to(path, &c.out(&format!("{tag}_direct.png")), &direct_args);
        assert!(
            direct == from_store,
            "{label}: rendering the file directly differs from rendering its store"
        );
    }
    // The input directory holds only what the test wrote: rendering wrote no store beside it.
    let names: Vec<String> = entries(&c.input).into_iter().collect();
    assert_eq!(
        names,
        [
            "vol.mha",
            "vol.mhd",
            "vol.nhdr",
            "vol.nii",
            "vol.nrrd",
            "vol_be.raw",
            "vol_le.raw",
            "volgz.nii.gz",
            "volgz.nrrd"
        ]
    );
}
