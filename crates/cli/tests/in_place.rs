//! OME-Zarr images read in place at the binary: `render`, `orbit` and `info` of an image that
//! `export` wrote, against the store it came from (byte-identical PNGs with the index, with an
//! explicit range without it); `brickcast index` (where it writes, what it refuses, the index
//! found by later renders and ignored with one warning when it no longer matches); errors.

mod common;

use std::path::{Path, PathBuf};

use common::*;

fn tmp() -> (tempfile::TempDir, PathBuf) {
    let t = tempfile::tempdir().expect("tempdir");
    let p = t.path().to_path_buf();
    (t, p)
}

/// A generated store and the OME-Zarr image `export` writes of it.
fn image(dir: &Path) -> (PathBuf, PathBuf) {
    let store = dir.join("p.bcs");
    generate(&store, [70, 61, 53], 16);
    let zarr = dir.join("p.ome.zarr");
    run_ok(&["export", &s(&store), "-o", &s(&zarr)]);
    (store, zarr)
}

fn render(input: &Path, out: &Path, extra: &[&str]) -> Out {
    let mut args = vec!["render".to_string(), s(input), "-o".into(), s(out)];
    args.extend(extra.iter().map(|a| a.to_string()));
    args.extend(["--size".into(), "64x56".into()]);
    run_ok(&args)
}

fn same(a: &Path, b: &Path) -> bool {
    std::fs::read(a).unwrap() == std::fs::read(b).unwrap()
}

#[test]
fn level_0_in_place_equals_the_store_with_and_without_the_index() {
    let (_t, d) = tmp();
    let (store, zarr) = image(&d);
    let (a, b) = (d.join("a.png"), d.join("b.png"));
    let views: [&[&str]; 3] = [
        &["--view", "0,0,1"],
        &["--view", "1,0.3,-0.8", "--tf", "viridis"],
        &["--view", "-0.4,1,0.7", "--compositing", "mip"],
    ];
    // Without an index: a note on stderr, the same image with the range given.
    for v in views {
        for mode in ["conventional", "data", "program"] {
            let mut extra = v.to_vec();
            extra.extend(["--mode", mode, "--tf-range", "0,255", "--brick", "16"]);
            let out = render(&zarr, &a, &extra);
            assert!(out.stderr.contains("no brickcast index"), "{out}");
            render(&store, &b, &extra);
            assert!(
                same(&a, &b),
                "{v:?} {mode}: in place differs from the store"
            );
        }
    }
    // The index, beside the image; then the default range is level 0's, as the store's.
    let out = run_ok(&["index", &s(&zarr), "--brick", "16"]);
    let index = d.join("p.ome.zarr.bcindex");
    assert!(out.stdout.contains(&s(&index)), "{out}");
    let bytes = std::fs::metadata(&index).unwrap().len();
    assert!(bytes > 64 && bytes < 4096, "{bytes} bytes");
    for v in views {
        for memory in [None, Some("200KiB")] {
            let mut extra = v.to_vec();
            extra.extend(["--brick", "16"]);
            if let Some(m) = memory {
                extra.extend(["--memory", m]);
            }
            let out = render(&zarr, &a, &extra);
            assert!(
                !out.stderr.contains("note:"),
                "an index leaves nothing to note\n{out}"
            );
            render(&store, &b, &extra);
            assert!(
                same(&a, &b),
                "{v:?} {memory:?}: indexed image differs from the store"
            );
        }
    }
    // Another brick size: the index does not apply (one warning), the image is the same.
    let out = render(&zarr, &a, &["--brick", "8", "--tf-range", "0,255"]);
    assert!(out.stderr.contains("index ignored"), "{out}");
    render(&store, &b, &["--tf-range", "0,255"]);
    assert!(same(&a, &b));
}

#[test]
fn a_changed_image_makes_its_index_ignored() {
    let (_t, d) = tmp();
    let (store, zarr) = image(&d);
    run_ok(&["index", &s(&zarr)]);
    // Rewrite one chunk of level 0 with other bytes (the same data decoded, so the image is
    // still exact; the stamp — sizes, times — no longer matches).
    let chunk = first_chunk(&zarr.join("0"));
    let bytes = std::fs::read(&chunk).unwrap();
    std::fs::write(&chunk, &bytes).unwrap();
    let f = std::fs::File::options().append(true).open(&chunk).unwrap();
    f.set_modified(std::time::SystemTime::now() + std::time::Duration::from_secs(5))
        .unwrap();
    let (a, b) = (d.join("a.png"), d.join("b.png"));
    let out = render(&zarr, &a, &["--tf-range", "0,255"]);
    assert!(
        out.stderr.contains("index ignored") && out.stderr.contains("changed"),
        "{out}"
    );
    render(&store, &b, &["--tf-range", "0,255"]);
    assert!(same(&a, &b));
}

fn first_chunk(dir: &Path) -> PathBuf {
    let mut stack = vec![dir.to_path_buf()];
    while let Some(p) = stack.pop() {
        for e in std::fs::read_dir(&p).unwrap() {
            let e = e.unwrap().path();
            if e.is_dir() {
                stack.push(e);
            } else if !e.file_name().unwrap().to_string_lossy().ends_with(".json") {
                return e;
            }
        }
    }
    panic!("no chunk file under {}", dir.display());
}

#[test]
fn info_orbit_and_levels_of_an_image_in_place() {
    let (_t, d) = tmp();
    let (store, zarr) = image(&d);
    let out = run_ok(&["info", &s(&zarr)]);
    assert!(out.stdout.contains("read in place"), "{out}");
    assert!(out.stdout.contains("level 1"), "{out}");
    let j = info_json(&zarr);
    let js = info_json(&store);
    assert_eq!(j["dims"], js["dims"]);
    assert_eq!(j["level_count"], js["level_count"]);
    // A coarser level and the automatic level render; the progressive passes end exactly.
    let (a, b) = (d.join("a.png"), d.join("b.png"));
    render(&zarr, &a, &["--level", "1"]);
    render(&zarr, &a, &["--lod", "auto"]);
    run_ok(&["index", &s(&zarr)]);
    render(&zarr, &a, &["--progressive"]);
    render(&store, &b, &[]);
    assert!(same(&a, &b));
    let frames = d.join("frames");
    run_ok(&[
        "orbit",
        &s(&zarr),
        "-o",
        &s(&frames),
        "--frames",
        "3",
        "--size",
        "32x32",
    ]);
    assert_eq!(entries(&frames).len(), 3);
}

#[test]
fn index_and_in_place_errors_are_one_line() {
    let (_t, d) = tmp();
    let (store, zarr) = image(&d);
    let out = run(&["index", &s(&store)]);
    check_failure(&out, &["p.bcs", "not an OME-Zarr"]).unwrap();
    let out = run(&["index", &s(&zarr), "-o", &s(&d)]);
    assert!(check_failure(&out, &[]).is_ok(), "{out}");
    let out = run(&["render", &s(&zarr), "-o", &s(&d.join("x.png")), "--cold"]);
    check_failure(&out, &["p.ome.zarr", "--cold"]).unwrap();
    // A chunk that does not decode is named.
    let chunk = first_chunk(&zarr.join("0"));
    std::fs::write(&chunk, b"not zstd at all").unwrap();
    let out = run(&[
        "render",
        &s(&zarr),
        "-o",
        &s(&d.join("x.png")),
        "--tf-range",
        "0,9",
    ]);
    let line = check_failure(&out, &["p.ome.zarr"]).unwrap();
    let key = chunk
        .strip_prefix(&zarr)
        .unwrap()
        .to_string_lossy()
        .to_string();
    let tail = key.rsplit('/').next().unwrap().to_string();
    assert!(
        line.contains(&tail),
        "the error names the chunk ({key}): {line}"
    );
    assert!(!d.join("x.png").exists(), "nothing half-written");
}
