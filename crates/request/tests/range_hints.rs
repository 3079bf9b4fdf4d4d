//! `range_hints`: an OME-Zarr image's `omero` window, v3 and v2, per channel.

use brickcast_request::{range_hints, InputOptions};

#[test]
fn omero_windows_are_read_per_channel_from_v3_and_v2_metadata() {
    let dir = tempfile::tempdir().unwrap();
    let v3 = dir.path().join("a.ome.zarr");
    std::fs::create_dir(&v3).unwrap();
    std::fs::write(
        v3.join("zarr.json"),
        r#"{"zarr_format": 3, "node_type": "group", "attributes": {"ome": {"version": "0.5",
           "omero": {"channels": [{"window": {"start": 10, "end": 90, "min": 0, "max": 255}},
                                  {"window": {"start": 5.5, "end": 40}}]}}}}"#,
    )
    .unwrap();
    let opts = |c: Option<u64>| InputOptions {
        channel: c,
        ..InputOptions::default()
    };
    assert_eq!(range_hints(&v3, &opts(None)).window, Some([10.0, 90.0]));
    assert_eq!(range_hints(&v3, &opts(Some(1))).window, Some([5.5, 40.0]));
    assert_eq!(range_hints(&v3, &opts(Some(2))).window, None);
    let v2 = dir.path().join("b.zarr");
    std::fs::create_dir(&v2).unwrap();
    std::fs::write(v2.join(".zgroup"), r#"{"zarr_format": 2}"#).unwrap();
    std::fs::write(
        v2.join(".zattrs"),
        r#"{"omero": {"channels": [{"window": {"start": 100, "end": 900}}]}}"#,
    )
    .unwrap();
    assert_eq!(range_hints(&v2, &opts(None)).window, Some([100.0, 900.0]));
    // Not an image read in place: nothing.
    assert_eq!(range_hints(dir.path(), &opts(None)).window, None);
}
