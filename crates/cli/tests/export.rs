//! `brickcast export`: a store exported to OME-Zarr converts back to the same store and
//! renders the same image; bad outputs fail cleanly and leave nothing behind.

mod common;

use common::*;

#[test]
fn export_then_convert_gives_the_same_store_and_image() {
    let c = Case::new();
    let vol = Volume::blob([23, 19, 14], [0.5, 0.75, 1.25]);
    let raw = write(&c.input, "vol.raw", vol.bytes_le());
    let store = c.input.join("vol.bcs");
    let raw_args = strings(&[
        "--dims",
        &vol.dims_arg(),
        "--dtype",
        "u16",
        "--spacing",
        &vol.spacing_arg(),
    ]);
    convert_to(&raw, &store, &raw_args);
    let zarr = c.out("vol.zarr");
    let out = run_ok(&["export", &s(&store), "-o", &s(&zarr)]);
    assert!(out.stdout.contains("OME-Zarr 0.5"), "{out}");
    assert!(zarr.join("zarr.json").is_file() && zarr.join("0/zarr.json").is_file());
    // Nothing but the export in the output directory (no temporary left).
    assert_eq!(
        entries(&c.output)
            .iter()
            .filter(|e| !e.starts_with("vol.zarr"))
            .count(),
        0
    );
    let back = c.out("back.bcs");
    convert_to(&zarr, &back, &[]);
    assert!(
        std::fs::read(&back).unwrap() == std::fs::read(&store).unwrap(),
        "convert → export → convert changed the store"
    );
    // The export rendered in place: with its index (level 0's value range, as the store's
    // header), the store's image byte for byte.
    run_ok(&["index", &s(&zarr)]);
    let a = render_to(&store, &c.out("a.png"), &[]);
    let b = render_to(&zarr, &c.out("b.png"), &[]);
    assert!(
        a == b,
        "rendering the export in place differs from rendering the store"
    );
    // Uncompressed, other chunks: the same store again.
    let zarr2 = c.out("raw.zarr");
    run_ok(&[
        "export",
        &s(&store),
        "-o",
        &s(&zarr2),
        "--compression",
        "none",
        "--chunk",
        "7",
    ]);
    let back2 = c.out("back2.bcs");
    convert_to(&zarr2, &back2, &[]);
    assert!(std::fs::read(&back2).unwrap() == std::fs::read(&store).unwrap());
}

#[test]
fn export_failures_are_one_line_and_leave_nothing() {
    let c = Case::new();
    let store = c.input.join("s.bcs");
    generate(&store, [20, 20, 20], 8);
    let mut f = Failures::default();
    // An existing output directory.
    let existing = c.out("exists.zarr");
    std::fs::create_dir(&existing).unwrap();
    let out = run(&["export", &s(&store), "-o", &s(&existing)]);
    f.check(
        "existing",
        check_failure(&out, &["exists.zarr", "already exists"]).map(|_| ()),
    );
    std::fs::remove_dir(&existing).unwrap();
    let cases: Vec<(&str, Vec<String>, Vec<&str>)> = vec![
        (
            "missing directory",
            strings(&["export", &s(&store), "-o", &s(&c.out("no/such/x.zarr"))]),
            vec!["does not exist"],
        ),
        (
            "not a store",
            strings(&[
                "export",
                &s(&write(&c.input, "junk.bcs", b"junk")),
                "-o",
                &s(&c.out("x.zarr")),
            ]),
            vec!["junk.bcs"],
        ),
        (
            "bad codec",
            strings(&[
                "export",
                &s(&store),
                "-o",
                &s(&c.out("x.zarr")),
                "--compression",
                "lz4",
            ]),
            vec!["--compression", "zstd"],
        ),
        (
            "bad chunk",
            strings(&[
                "export",
                &s(&store),
                "-o",
                &s(&c.out("x.zarr")),
                "--chunk",
                "0",
            ]),
            vec!["chunk size 0"],
        ),
    ];
    let n = cases.len() + 1;
    for (name, args, want) in cases {
        f.check(name, expect_clean_failure(&c, &args, &want));
    }
    f.finish(n);
}
