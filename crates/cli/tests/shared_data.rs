//! End-to-end tests on the shared data set (`../shared/data`): skipped with a printed reason
//! where it is absent, except under CI.

mod common;

use brickcast_testkit::shared_files_or_skip;
use common::*;

#[test]
fn shared_headmr_from_metaimage_and_raw_render_identically() {
    let Some(data) = shared_files_or_skip(
        "shared_headmr_from_metaimage_and_raw_render_identically",
        &[
            "formats/HeadMRVolume.mhd",
            "formats/HeadMRVolume.raw",
            "raw/headmr_48x62x42_uint8.raw",
        ],
    ) else {
        return;
    };
    let mhd = data.join("formats/HeadMRVolume.mhd");
    let raw = data.join("raw/headmr_48x62x42_uint8.raw");
    let c = Case::new();
    let (a, b) = (c.out("mhd.bcs"), c.out("raw.bcs"));
    convert_to(&mhd, &a, &[]);
    convert_to(
        &raw,
        &b,
        &strings(&["--dims", "48,62,42", "--dtype", "u8", "--spacing", "4,4,4"]),
    );
    let (mut ja, mut jb) = (info_json(&a), info_json(&b));
    ja.as_object_mut().unwrap().remove("path");
    jb.as_object_mut().unwrap().remove("path");
    assert_eq!(ja, jb, "info --json of the MetaImage and raw conversions");
    assert_eq!(ja["dims"], serde_json::json!([48, 62, 42]));
    assert_eq!(ja["spacing"], serde_json::json!([4.0, 4.0, 4.0]));
    let pa = render_to(&a, &c.out("mhd.png"), &[]);
    let pb = render_to(&b, &c.out("raw.png"), &[]);
    assert!(
        pa == pb,
        "HeadMR from MetaImage and from raw render differently"
    );
    let png = read_png(&c.out("mhd.png"));
    assert!(
        png.pixels.iter().any(|&p| p > 0),
        "the HeadMR image is blank"
    );
}
