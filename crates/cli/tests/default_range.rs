//! The default transfer-function range (docs/rendering.md § The default range): `render`
//! without `--tf-range` uses the store's automatic range (`auto`), `full` the old default, and
//! explicit ranges render as the engine renders them.

mod common;

use std::path::Path;

use brickcast_exec::{CancelToken, FrameRequest, Renderer, SessionOptions};
use brickcast_render::ValueRange;
use brickcast_testkit::shared_files_or_skip;
use common::*;

/// A CT-like int16 volume: −2000 outside a cylinder (the scanned field), air (−1000) inside
/// it, and a sphere of 200..3000 (rising towards its centre).
fn ct_volume(dir: &Path) -> std::path::PathBuf {
    let (nx, ny, nz) = (40i64, 40i64, 32i64);
    let mut bytes = Vec::new();
    for z in 0..nz {
        for y in 0..ny {
            for x in 0..nx {
                let (dx, dy, dz) = ((x - 20) as f64, (y - 20) as f64, (z - 16) as f64);
                let rc = (dx * dx + dy * dy).sqrt();
                let r = (rc * rc + dz * dz).sqrt();
                let v: i16 = if rc > 19.0 {
                    -2000
                } else if r < 12.0 {
                    (3000.0 - 2800.0 * r / 12.0) as i16
                } else {
                    -1000 + ((x * 7 + y * 3 + z) % 9) as i16 - 4
                };
                bytes.extend_from_slice(&v.to_le_bytes());
            }
        }
    }
    let raw = dir.join("ct.raw");
    std::fs::write(&raw, bytes).unwrap();
    let store = dir.join("ct.bcs");
    convert_to(
        &raw,
        &store,
        &strings(&["--dims", "40,40,32", "--dtype", "i16"]),
    );
    store
}

/// The engine's image of `store` with `range` (none: its own default), other options as
/// `render --size 48x40 --view 1,0.3,-0.8` gives them, written as `render` writes PNGs.
fn engine_png(store: &Path, range: Option<ValueRange>, out: &Path) -> Vec<u8> {
    let mut frame = brickcast_request::FrameSpec {
        size: [48, 40],
        view: [1.0, 0.3, -0.8],
        ..Default::default()
    }
    .build()
    .unwrap();
    assert_eq!(frame.range, None);
    frame.range = range;
    let renderer = Renderer::new(
        brickcast_store::Store::open(store).unwrap(),
        SessionOptions::default(),
    )
    .unwrap();
    let (image, _) = renderer
        .render(&FrameRequest { ..frame }, &CancelToken::new())
        .unwrap();
    image.write_png(out).unwrap();
    std::fs::read(out).unwrap()
}

fn render(store: &Path, out: &Path, extra: &[&str]) -> Vec<u8> {
    let mut args = strings(&[
        "render",
        &s(store),
        "-o",
        &s(out),
        "--size",
        "48x40",
        "--view",
        "1,0.3,-0.8",
    ]);
    args.extend(strings(extra));
    run_ok(&args);
    std::fs::read(out).unwrap()
}

#[test]
fn no_range_is_auto_not_full_and_explicit_ranges_are_the_engines() {
    let c = Case::new();
    let store = ct_volume(&c.input);
    let none = render(&store, &c.out("none.png"), &[]);
    let auto = render(&store, &c.out("auto.png"), &["--tf-range", "auto"]);
    let full = render(&store, &c.out("full.png"), &["--tf-range", "full"]);
    assert!(none == auto, "no --tf-range must be --tf-range auto");
    assert!(
        none != full,
        "the automatic range must differ from the full one"
    );
    // `full` is the engine's default, bit for bit.
    assert!(full == engine_png(&store, None, &c.out("engine-full.png")));
    // Explicit ranges: exactly the engine's image with that range.
    for (arg, lo, hi) in [("200,3000", 200.0, 3000.0), ("-2000,3000", -2000.0, 3000.0)] {
        let cli = render(&store, &c.out("given.png"), &["--tf-range", arg]);
        let eng = engine_png(&store, Some(ValueRange { lo, hi }), &c.out("engine.png"));
        assert!(
            cli == eng,
            "--tf-range {arg} differs from the engine's image"
        );
    }
    // The range used is reported, and the automatic one lies inside the object.
    let stats = c.out("s.json");
    render(&store, &c.out("s.png"), &["--stats-json", &s(&stats)]);
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&stats).unwrap()).unwrap();
    let r = json["tf_range"].as_array().expect("tf_range in the stats");
    let (lo, hi) = (r[0].as_f64().unwrap(), r[1].as_f64().unwrap());
    assert!(
        (150.0..=3000.0).contains(&lo) && lo < hi && hi <= 3000.0,
        "{lo}, {hi}"
    );
    let info = run_ok(&["info", &s(&store)]).stdout;
    assert!(info.contains("tf range auto"), "{info}");
    assert!(info.contains("padding -2000"), "{info}");
    // `full` reports the header's [min(0, vmin), vmax].
    render(
        &store,
        &c.out("f.png"),
        &["--tf-range", "full", "--stats-json", &s(&stats)],
    );
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&stats).unwrap()).unwrap();
    assert_eq!(json["tf_range"], serde_json::json!([-2000.0, 3000.0]));
}

#[test]
fn a_transfer_files_range_still_counts_as_explicit() {
    let c = Case::new();
    let store = ct_volume(&c.input);
    let tf = c.input.join("ramp.tf");
    std::fs::write(&tf, "range -1500 2500\n0 0\n1 1\n").unwrap();
    let file = render(&store, &c.out("file.png"), &["--tf", &s(&tf)]);
    let given = render(&store, &c.out("given.png"), &["--tf-range", "-1500,2500"]);
    assert!(file == given);
    // `--tf-range auto` overrides the file's range.
    let auto = render(
        &store,
        &c.out("auto.png"),
        &["--tf", &s(&tf), "--tf-range", "auto"],
    );
    assert!(auto != file);
}

#[test]
fn shared_cthead_default_differs_from_full_and_equals_auto() {
    let Some(data) = shared_files_or_skip(
        "shared_cthead_default_differs_from_full_and_equals_auto",
        &["raw/cthead_256x256x113_uint16.raw"],
    ) else {
        return;
    };
    let c = Case::new();
    let store = c.out("cthead.bcs");
    convert_to(
        &data.join("raw/cthead_256x256x113_uint16.raw"),
        &store,
        &strings(&[
            "--dims",
            "256,256,113",
            "--dtype",
            "u16",
            "--spacing",
            "1,1,2",
        ]),
    );
    let none = render(&store, &c.out("none.png"), &[]);
    let auto = render(&store, &c.out("auto.png"), &["--tf-range", "auto"]);
    let full = render(&store, &c.out("full.png"), &["--tf-range", "full"]);
    assert!(none == auto && none != full);
    assert!(full == engine_png(&store, None, &c.out("engine.png")));
    let info = run_ok(&["info", &s(&store)]).stdout;
    assert!(
        info.contains("tf range auto  [") && info.contains("preset percentiles"),
        "{info}"
    );
}

#[test]
fn shared_cthead_in_hounsfield_units_with_padding_gets_the_bone_window() {
    let Some(data) = shared_files_or_skip(
        "shared_cthead_in_hounsfield_units_with_padding_gets_the_bone_window",
        &["raw/cthead_256x256x113_uint16.raw"],
    ) else {
        return;
    };
    // As docs/examples/cthead_hu.py makes it: v − 1024 inside a circle, −2000 outside.
    let raw = std::fs::read(data.join("raw/cthead_256x256x113_uint16.raw")).unwrap();
    let mut hu = Vec::with_capacity(raw.len());
    for (i, v) in raw.chunks_exact(2).enumerate() {
        let (x, y) = ((i % 256) as f64 - 127.5, ((i / 256) % 256) as f64 - 127.5);
        let v = u16::from_le_bytes([v[0], v[1]]) as i32 - 1024;
        let v = if x * x + y * y <= 120.0 * 120.0 {
            v
        } else {
            -2000
        };
        hu.extend_from_slice(&(v as i16).to_le_bytes());
    }
    let c = Case::new();
    let src = c.input.join("ct-hu.raw");
    std::fs::write(&src, hu).unwrap();
    let store = c.out("ct-hu.bcs");
    convert_to(
        &src,
        &store,
        &strings(&[
            "--dims",
            "256,256,113",
            "--dtype",
            "i16",
            "--spacing",
            "1,1,2",
        ]),
    );
    let info = run_ok(&["info", &s(&store)]).stdout;
    assert!(
        info.contains("tf range auto  [152.19, 952] (preset ct-bone"),
        "{info}"
    );
    assert!(info.contains("padding -2000"), "{info}");
    let none = render(&store, &c.out("none.png"), &[]);
    let bone = render(&store, &c.out("bone.png"), &["--tf-range", "ct-bone"]);
    assert!(none == bone);
}
