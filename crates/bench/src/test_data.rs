//! Test fixtures shared by the modules' tests.

/// A data directory with tiny stand-ins for the embryo (8³ u8) and the CThead (8×8×4 u16).
pub(crate) fn tiny_data() -> tempfile::TempDir {
    let d = tempfile::tempdir().unwrap();
    std::fs::write(
        d.path().join("volumes.json"),
        r#"[{"file": "raw/embryo_8x8x8_uint8.raw", "dims": [8, 8, 8], "dtype": "uint8", "spacing": [1, 1, 1]},
            {"file": "raw/cthead_8x8x4_uint16.raw", "dims": [8, 8, 4], "dtype": "uint16", "spacing": [1, 1, 2]}]"#,
    )
    .unwrap();
    std::fs::create_dir(d.path().join("raw")).unwrap();
    let ramp: Vec<u8> = (0..512).map(|i| (i % 251) as u8).collect();
    std::fs::write(d.path().join("raw/embryo_8x8x8_uint8.raw"), &ramp).unwrap();
    std::fs::write(d.path().join("raw/cthead_8x8x4_uint16.raw"), &ramp).unwrap();
    d
}
