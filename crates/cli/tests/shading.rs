//! End-to-end tests of `brickcast render --shading`: refused with one clear line where the store
//! lacks the halo it needs or the options are bad, and the same image from a halo-2 store, from
//! a volume file and in every mode.

mod common;

use common::*;

/// `--shading` on a store with a halo of 1 fails with one line naming the store and saying how
/// to re-convert it, in every mode, and writes nothing; bad shading options fail cleanly too.
#[test]
fn shading_on_a_halo_one_store_fails_with_one_clear_line() {
    let setup = Case::new();
    let store = setup.input.join("halo1.bcs");
    generate(&store, [24, 20, 16], 8);
    let halo1 = s(&store);
    let mut failures = Failures::default();
    let cases: Vec<(&str, Vec<&str>, Vec<&str>)> = vec![
        (
            "halo 1, data mode",
            vec!["--shading"],
            vec![halo1.as_str(), "halo", "--halo 2"],
        ),
        (
            "halo 1, conventional mode",
            vec!["--shading", "--mode", "conventional"],
            vec![halo1.as_str(), "halo", "--halo 2"],
        ),
        (
            "halo 1, program mode",
            vec!["--shading", "--mode", "program"],
            vec![halo1.as_str(), "halo", "--halo 2"],
        ),
        (
            "params without --shading",
            vec!["--shading-params", "0.3,0.7,0.3,32"],
            vec!["--shading"],
        ),
    ];
    for (name, opts, want) in &cases {
        let c = Case::new();
        failures.check(
            name,
            expect_clean_failure(&c, &render_all_outputs(&c, &store, opts), want),
        );
    }
    // A store with halo 2: MIP and bad coefficients are refused too.
    let volume = setup.input.join("v.raw");
    let vol = Volume::blob([20, 17, 12], [1.0, 1.0, 1.0]);
    write(&setup.input, "v.raw", vol.bytes_le());
    let halo2 = setup.output.join("halo2.bcs");
    let raw = strings(&["--dims", &vol.dims_arg(), "--dtype", "u16", "--halo", "2"]);
    convert_to(&volume, &halo2, &raw);
    let bad: Vec<(&str, Vec<&str>, Vec<&str>)> = vec![
        (
            "MIP",
            vec!["--shading", "--compositing", "mip"],
            vec!["shading", "MIP"],
        ),
        (
            "three coefficients",
            vec!["--shading", "--shading-params", "0.3,0.7,0.3"],
            vec!["--shading-params"],
        ),
        (
            "negative coefficient",
            vec!["--shading", "--shading-params=-0.3,0.7,0.3,32"],
            vec!["--shading-params", "non-negative"],
        ),
        (
            "zero shininess",
            vec!["--shading", "--shading-params", "0.3,0.7,0.3,0"],
            vec!["--shading-params", "shininess"],
        ),
    ];
    for (name, opts, want) in &bad {
        let c = Case::new();
        failures.check(
            name,
            expect_clean_failure(&c, &render_all_outputs(&c, &halo2, opts), want),
        );
    }
    failures.finish(cases.len() + bad.len());
}

/// Shaded renders work from a halo-2 store and from a volume file bricked in memory (which gets
/// a halo of 2 by itself), give the same image both ways and in every mode, and differ from the
/// unshaded image.
#[test]
fn shaded_render_from_a_halo_two_store_and_from_a_volume_file() {
    let c = Case::new();
    let vol = Volume::blob([20, 17, 12], [1.5, 1.0, 2.0]);
    let raw_path = write(&c.input, "v.raw", vol.bytes_le());
    let raw = strings(&[
        "--dims",
        &vol.dims_arg(),
        "--dtype",
        "u16",
        "--spacing",
        &vol.spacing_arg(),
    ]);
    let store = c.out("v.bcs");
    let mut conv = raw.clone();
    conv.extend(strings(&["--halo", "2"]));
    convert_to(&raw_path, &store, &conv);
    let shaded = render_to(&store, &c.out("shaded.png"), &["--shading"]);
    for mode in ["conventional", "program"] {
        let other = render_to(
            &store,
            &c.out(&format!("shaded_{mode}.png")),
            &["--shading", "--mode", mode, "--threads", "1"],
        );
        assert!(other == shaded, "--mode {mode} changed the shaded image");
    }
    let mut direct_args: Vec<&str> = vec!["--shading", "--brick", "8"];
    direct_args.extend(raw.iter().map(String::as_str));
    let direct = render_to(&raw_path, &c.out("direct.png"), &direct_args);
    assert!(
        direct == shaded,
        "shading a volume file directly differs from shading its halo-2 store"
    );
    let plain = render_to(&store, &c.out("plain.png"), &[]);
    assert!(plain != shaded, "--shading changed nothing");
    let custom = render_to(
        &store,
        &c.out("custom.png"),
        &["--shading", "--shading-params", "0.5,0.5,0,1"],
    );
    assert!(custom != shaded, "--shading-params changed nothing");
}

/// `--compositing iso`: refused with one line on a halo-1 store and for a threshold that is
/// not a number; from a halo-2 store the same image in every mode and kernel, a surface that
/// moves with the threshold, and `--shading-params` reaches it.
#[test]
fn iso_needs_halo_two_and_renders_the_same_in_every_mode() {
    let c = Case::new();
    let vol = Volume::blob([20, 17, 12], [1.5, 1.0, 2.0]);
    let raw_path = write(&c.input, "v.raw", vol.bytes_le());
    let raw = strings(&["--dims", &vol.dims_arg(), "--dtype", "u16"]);
    let halo1 = c.out("h1.bcs");
    convert_to(&raw_path, &halo1, &raw);
    let store = c.out("v.bcs");
    let mut conv = raw.clone();
    conv.extend(strings(&["--halo", "2"]));
    convert_to(&raw_path, &store, &conv);
    let mut failures = Failures::default();
    let cases: Vec<(&str, &std::path::Path, Vec<&str>, Vec<&str>)> = vec![
        (
            "halo 1",
            &halo1,
            vec!["--compositing", "iso"],
            vec!["iso", "--halo 2"],
        ),
        (
            "threshold not a number",
            &store,
            vec!["--compositing", "iso", "--iso-threshold", "bone"],
            vec!["--iso-threshold", "not a number"],
        ),
        (
            "threshold infinite",
            &store,
            vec!["--compositing", "iso", "--iso-threshold", "inf"],
            vec!["--iso-threshold", "finite"],
        ),
    ];
    for (name, st, opts, want) in &cases {
        let cc = Case::new();
        failures.check(
            name,
            expect_clean_failure(&cc, &render_all_outputs(&cc, st, opts), want),
        );
    }
    failures.finish(cases.len());
    let iso = ["--compositing", "iso", "--iso-threshold", "1500"];
    let first = render_to(&store, &c.out("iso.png"), &iso);
    for (i, extra) in MODES
        .iter()
        .map(|m| m.to_vec())
        .chain([vec!["--kernel", "scalar"], vec!["--no-skip"]])
        .enumerate()
    {
        let mut args = iso.to_vec();
        args.extend(extra.iter().copied());
        let other = render_to(&store, &c.out(&format!("iso{i}.png")), &args);
        assert!(other == first, "{} changed the iso image", extra.join(" "));
    }
    let lower = render_to(
        &store,
        &c.out("lower.png"),
        &["--compositing", "iso", "--iso-threshold", "2500"],
    );
    assert!(lower != first, "the threshold changed nothing");
    let lit = render_to(
        &store,
        &c.out("lit.png"),
        &[&iso[..], &["--shading-params", "0.9,0.1,0,1"]].concat(),
    );
    assert!(lit != first, "--shading-params changed nothing");
}
