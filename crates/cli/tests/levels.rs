//! Multiresolution levels at the binary: `convert` and `generate` with `--levels`, what
//! `info` and `info --json` say about the levels, refused level counts, and version-1 stores
//! (written by an earlier build) that keep opening and rendering exactly as before.

mod common;

use std::path::{Path, PathBuf};

use common::*;

fn tmp() -> (tempfile::TempDir, PathBuf) {
    let t = tempfile::tempdir().expect("tempdir");
    let p = t.path().to_path_buf();
    (t, p)
}

fn u(v: &serde_json::Value) -> u64 {
    v.as_u64()
        .unwrap_or_else(|| panic!("not an unsigned integer: {v}"))
}

/// `info --json`'s `levels`, as (dims, spacing, bricks, bytes) per level, checked against
/// the rule (dims halve, spacing doubles, levels numbered 0..).
fn levels_of(store: &Path) -> Vec<serde_json::Value> {
    let j = info_json(store);
    let levels = j["levels"].as_array().expect("`levels` is a list").clone();
    assert_eq!(u(&j["level_count"]), levels.len() as u64, "{j:#}");
    let mut bricks = 0;
    let mut bytes = 0;
    for (l, v) in levels.iter().enumerate() {
        assert_eq!(u(&v["level"]), l as u64, "{j:#}");
        let dims: Vec<u64> = v["dims"].as_array().unwrap().iter().map(u).collect();
        let want: Vec<u64> = j["dims"]
            .as_array()
            .unwrap()
            .iter()
            .map(|d| (0..l).fold(u(d), |n, _| n.div_ceil(2)))
            .collect();
        assert_eq!(dims, want, "level {l}: {j:#}");
        let sp: Vec<f64> = v["spacing"]
            .as_array()
            .unwrap()
            .iter()
            .map(|x| x.as_f64().unwrap())
            .collect();
        let s0: Vec<f64> = j["spacing"]
            .as_array()
            .unwrap()
            .iter()
            .map(|x| x.as_f64().unwrap() * (1u64 << l) as f64)
            .collect();
        assert_eq!(sp, s0, "level {l}: {j:#}");
        bricks += u(&v["bricks"]);
        bytes += u(&v["bytes"]);
    }
    assert_eq!(u(&levels[0]["bricks"]), u(&j["brick_count"]), "{j:#}");
    assert_eq!(bricks, u(&j["total_brick_count"]), "{j:#}");
    assert_eq!(bytes, u(&j["data_bytes"]), "{j:#}");
    levels
}

#[test]
fn generate_writes_levels_by_default_and_as_asked() {
    let (_t, dir) = tmp();
    // 40×33×20 with K = 8: 20×17×10, 10×9×5, 5×5×3 fits one brick: four levels.
    let auto = dir.join("auto.bcs");
    generate(&auto, [40, 33, 20], 8);
    let l = levels_of(&auto);
    assert_eq!(l.len(), 4);
    assert_eq!(u(&l[3]["bricks"]), 1);
    let text = run_ok(&["info", &s(&auto)]);
    for want in [
        "format         brickcast v2",
        "levels         4 (",
        "  level 0      40 x 33 x 20, spacing 1, 1, 1: 75 bricks,",
        "  level 3      5 x 5 x 3, spacing 8, 8, 8: 1 brick,",
    ] {
        assert!(text.stdout.contains(want), "info lacks {want:?}\n{text}");
    }
    for (arg, count) in [("0", 1usize), ("2", 3), ("6", 7), ("auto", 4), ("AUTO", 4)] {
        let p = dir.join(format!("g{arg}.bcs"));
        run_ok(&[
            "generate",
            "-o",
            &s(&p),
            "--dims",
            "40,33,20",
            "--brick",
            "8",
            "--levels",
            arg,
        ]);
        assert_eq!(levels_of(&p).len(), count, "--levels {arg}");
    }
}

#[test]
fn convert_takes_levels_and_refuses_too_many() {
    let (_t, dir) = tmp();
    let raw = write(&dir, "v.raw", noise(20 * 9 * 3 * 2, 5));
    let conv = |out: &Path, levels: &str| {
        run(&[
            "convert",
            &s(&raw),
            "--dims",
            "20,9,3",
            "--dtype",
            "u16",
            "--spacing",
            "0.5,1,2",
            "--brick",
            "4",
            "--levels",
            levels,
            "-o",
            &s(out),
        ])
    };
    let ok = dir.join("ok.bcs");
    let out = conv(&ok, "5");
    assert!(out.status.success(), "{out}");
    assert!(
        out.stderr.contains("with 4³ bricks, 6 levels"),
        "the summary names the levels\n{out}"
    );
    let l = levels_of(&ok);
    assert_eq!(l.len(), 6);
    assert_eq!(l[5]["dims"], serde_json::json!([1, 1, 1]));
    assert_eq!(l[5]["spacing"], serde_json::json!([16.0, 32.0, 64.0]));
    // Past 1×1×1: one line naming the input and the most it can have; nothing written.
    let bad = dir.join("bad.bcs");
    let out = conv(&bad, "6");
    let line = check_failure(
        &out,
        &[
            &s(&raw),
            "6 coarser levels",
            "a 20x9x3 volume has at most 5",
        ],
    )
    .unwrap_or_else(|e| panic!("{e}"));
    assert!(line.len() < 200, "{line}");
    assert!(!bad.exists());
    // Not a number.
    for v in ["-1", "two", "", "99999999999"] {
        let out = conv(&bad, v);
        check_failure(&out, &["--levels"]).unwrap_or_else(|e| panic!("--levels {v:?}: {e}"));
        assert!(!bad.exists());
    }
}

/// A version-1 store written by an earlier build (`brickcast generate -o … --dims 11,9,7
/// --dtype u16 --brick 4`), shared with the store crate's tests.
fn v1_fixture() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../store/tests/fixtures/v1-phantom-11x9x7-u16.bcs")
}

fn crc_of_pixels(png: &Path) -> u32 {
    crc32fast::hash(&read_png(png).pixels)
}

#[test]
fn version_1_stores_render_exactly_as_before() {
    let (_t, dir) = tmp();
    let v1 = v1_fixture();
    let j = info_json(&v1);
    assert_eq!(u(&j["format_version"]), 1, "{j:#}");
    assert_eq!(levels_of(&v1).len(), 1);
    // The same phantom written by this build (version 2, with a coarser level).
    let v2 = dir.join("v2.bcs");
    run_ok(&[
        "generate",
        "-o",
        &s(&v2),
        "--dims",
        "11,9,7",
        "--dtype",
        "u16",
        "--brick",
        "4",
    ]);
    assert_eq!(levels_of(&v2).len(), 3);
    // Pixels of the earlier build's images of the fixture (CRC-32 of the decoded RGBA).
    for (view, earlier) in [("0,0,1", 0x90fa_f21cu32), ("1,1,1", 0x7fe5_4719)] {
        let mut crcs = Vec::new();
        for (name, store) in [("v1", &v1), ("v2", &v2)] {
            let png = dir.join(format!("{name}-{view}.png"));
            run_ok(&[
                "render",
                &s(store),
                "-o",
                &s(&png),
                "--size",
                "48x40",
                "--view",
                view,
                "--tf",
                "bone",
                // The default before the automatic range, which these images were made with.
                "--tf-range",
                "full",
            ]);
            crcs.push(crc_of_pixels(&png));
        }
        assert_eq!(crcs, [earlier, earlier], "view {view}: v1 and v2 renders");
    }
}
